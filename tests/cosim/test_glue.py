"""The kernel's glue made cheap, against what it replaced: a re-armed Tick keeps SimPy's
order of events as new event objects would; the recorder's columns computed for all
samples at once equal those computed sample by sample (:func:`snapshot`); the delivery
ring filed and opened in one step equals add, then open; its grouping by receiver (a
counting sort) is NumPy's stable argsort; a window's rows put in order, an outbox's order
checked, the ring's open count and the team's beacons due, each compiled, are the NumPy
they replaced."""

from __future__ import annotations

import numpy as np
import pytest
import simpy
from hypothesis import given
from hypothesis import strategies as st
from simpy.core import NORMAL, URGENT

from cosim import config
from cosim.net import _medium_kernel as MK
from cosim.net.transport import DeliveryRing
from cosim.sim.events import Tick
from cosim.sim.kernel import Simulation
from cosim.sim.recorder import snapshot


def _order(reuse: bool) -> list[tuple[int, str]]:
    """Who ran when: processes of both priorities, periods 1 to 3, in one environment."""
    env = simpy.Environment()
    seen: list[tuple[int, str]] = []

    def proc(name: str, priority: int, period: int, first: int):
        ev = Tick(env, priority)
        yield (ev.again(first) if reuse else (env.timeout(first) if priority == NORMAL else _fresh(env, first)))
        for _ in range(12):
            seen.append((int(env.now), name))
            yield (ev.again(period) if reuse else
                   (env.timeout(period) if priority == NORMAL else _fresh(env, period)))

    for k, (prio, period, first) in enumerate([(URGENT, 1, 0), (NORMAL, 2, 0), (NORMAL, 1, 1), (URGENT, 3, 2),
                                               (NORMAL, 3, 0), (URGENT, 1, 0)]):
        env.process(proc(f"p{k}", prio, period, first))
    env.run(until=30)
    return seen


def _fresh(env: simpy.Environment, delay: int) -> simpy.events.Event:
    """A new URGENT timeout, as the kernel built one every tick before."""
    ev = simpy.events.Event(env)
    ev._ok = True
    ev._value = None
    env.schedule(ev, URGENT, delay)
    return ev


def test_rearmed_tick_keeps_simpy_order() -> None:
    want = _order(reuse=False)
    got = _order(reuse=True)
    assert len(want) > 50 and got == want
    assert want != sorted(want, key=lambda x: (x[0], x[1]))  # the order is SimPy's, not by name


def test_tick_armed_twice_is_refused() -> None:
    env = simpy.Environment()
    ev = Tick(env)
    ev.again(1)
    with pytest.raises(RuntimeError, match="before it fired"):
        ev.again(1)


@pytest.mark.parametrize("sets", [[], ['scenario.name="grid"', "scenario.n=30", "sim.sample_interval=0.01"]])
def test_batched_recorder_equals_snapshot(sets: list[str]) -> None:
    """The last sample (taken at the end of the run) equals :func:`snapshot` of the agents
    as they stand then, bit for bit, NaNs included."""
    sim = Simulation(config.resolve({}, ["sim.duration=0.3", 'esc.j_source="packets"', *sets]))
    ts = sim.run().timeseries
    pos, alive, rows = snapshot(sim.agents, sim.n, sim.params.channel)
    last = ts["link_sample"] == ts["t"].size - 1
    assert rows.shape[0] > 5 and last.sum() == rows.shape[0]
    assert np.array_equal(ts["positions"][-1], pos) and np.array_equal(ts["alive"][-1], alive)
    for k, key in enumerate(("link_i", "link_j", "r_hat", "spacing", "outage_est", "outage_true")):
        assert np.array_equal(ts[key][last], rows[:, k], equal_nan=True), key
    assert np.array_equal(sim.recorder.last_rows(), rows, equal_nan=True)  # what the live view publishes


def test_file_and_open_equals_add_then_open() -> None:
    """Pairs all visible at the tick (one step), some later (the fallback), and a tick that
    already had pairs filed: the same rows for every receiver, the same counts."""
    rng = np.random.default_rng(3)
    a, b = DeliveryRing(), DeliveryRing()
    for tick in range(1, 40):
        k = int(rng.integers(0, 30))
        rec = rng.integers(0, 8, size=k).astype(np.int64)
        rows = np.zeros((k, 12))
        rows[:, 0] = np.sort(rng.integers(0, 8, size=k))
        rows[:, 1] = np.arange(k)
        ticks = np.full(k, tick, dtype=np.int64) + (rng.integers(0, 3, size=k) if tick % 3 == 0 else 0)
        a.file_and_open(rec, ticks, rows, tick)
        b.add(rec, ticks, rows)
        b.open(tick)
        for r in range(8):
            if r != tick % 8:  # leave one receiver's beacons untaken
                assert np.array_equal(a.take(r), b.take(r))
        assert (a.untaken, len(a), a.open_count()) == (b.untaken, len(b), b.open_count())
    assert a.untaken > 0


@given(st.lists(st.integers(-3, 40), max_size=60))
def test_grouping_by_receiver_is_the_stable_argsort(receivers: list[int]) -> None:
    rec = np.array(receivers, dtype=np.int64)
    order, ids, lo, hi = np.full((4, rec.size), -1, dtype=np.int64)
    m = MK.by_receiver(rec, order, ids, lo, hi)
    want = np.argsort(rec, kind="stable")
    groups = np.unique(rec)
    assert np.array_equal(order, want) and m == groups.size and np.array_equal(ids[:m], groups)
    assert np.array_equal(lo[:m], np.searchsorted(rec[want], groups, "left"))
    assert np.array_equal(hi[:m], np.searchsorted(rec[want], groups, "right"))


_key = st.integers(0, 3)


@given(st.lists(st.tuples(_key, _key, _key, st.integers(0, 9)), max_size=12),
       st.lists(st.tuples(_key, _key, _key, st.integers(0, 9)), min_size=1, max_size=12))
def test_window_rows_is_lexsort_of_the_concatenation(local: list[tuple[int, ...]],
                                                     remote: list[tuple[int, ...]]) -> None:
    """A window's own beacons and the others' in (tick, origin, seq) order, ties kept in the
    order of the concatenation (many ties: few values of each key, another column apart)."""
    def rows(spec: list[tuple[int, ...]]) -> np.ndarray:
        r = np.zeros((len(spec), 11))
        for k, (tick, origin, seq, other) in enumerate(spec):
            r[k, 2], r[k, 10], r[k, 1], r[k, 4] = tick, origin, seq, other
        return r

    a, b = rows(local), rows(remote)
    cat = np.concatenate((a, b))
    want = cat[np.lexsort((cat[:, 1], cat[:, 10], cat[:, 2]))]
    out, at = np.empty_like(cat), np.empty(cat.shape[0], dtype=np.int64)
    MK.window_rows(a, b, 10, 1, out, at)
    assert np.array_equal(out, want) and np.array_equal(at, want[:, 2].astype(np.int64) - 1)


@given(st.lists(st.tuples(st.integers(0, 3), st.integers(0, 3)), max_size=10))
def test_ordered_is_the_numpy_check(keys: list[tuple[int, int]]) -> None:
    """Whether an outbox's rows are in (send tick, origin) order: as NumPy said it."""
    rows = np.zeros((len(keys), 11))
    for k, (tick, origin) in enumerate(keys):
        rows[k, 2], rows[k, 10] = tick, origin
    t, o = rows[:, 2], rows[:, 10]
    unordered = bool(np.any((t[1:] < t[:-1]) | ((t[1:] == t[:-1]) & (o[1:] < o[:-1]))))
    assert MK.ordered(rows, 2, 10) is not unordered


@given(st.lists(st.tuples(st.booleans(), st.integers(0, 5), st.integers(0, 5)), max_size=10))
def test_open_count_is_the_numpy_sum(spans: list[tuple[bool, int, int]]) -> None:
    taken = np.array([s[0] for s in spans], dtype=bool)
    lo = np.array([min(s[1], s[2]) for s in spans], dtype=np.int64)
    hi = np.array([max(s[1], s[2]) for s in spans], dtype=np.int64)
    assert MK.open_count(taken, lo, hi) == int((hi[~taken] - lo[~taken]).sum())


@given(st.lists(st.tuples(st.integers(0, 3), st.integers(-1, 3)), min_size=1, max_size=8), st.integers(0, 3))
def test_team_due_is_the_numpy_mask(members: list[tuple[int, int]], now: int) -> None:
    """The members that send at a tick (their beacon due, no crash at it), their next beacon
    advanced by the period: as the NumPy masks chose them."""
    from cosim.model import tick as K

    nxt = np.array([m[0] for m in members], dtype=np.int64)
    crash = np.array([m[1] for m in members], dtype=np.int64)
    due = np.arange(0, len(members), 2, dtype=np.int64)  # every other row is a member
    want = due[(nxt[due] == now) & (crash[due] != now)]
    want_next = nxt.copy()
    want_next[want] += 5
    out = np.empty(len(members), dtype=np.int64)
    m = K.team_due(due, nxt, crash, now, 5, out)
    assert np.array_equal(out[:m], want) and np.array_equal(nxt, want_next)
