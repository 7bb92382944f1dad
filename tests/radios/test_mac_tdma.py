"""The TDMA MAC (WirelessHART-like superframe): carried rate, queueing delay, shared
slots, the ideal MAC, and the lookahead rule of both MACs in a windowed run."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from radios.mac import (
    COLLIDED,
    DELIVERED,
    HALF_DUPLEX,
    Csma,
    Ideal,
    Reception,
    Tdma,
    Transmissions,
    make_mac,
)

TDMA = Tdma()  # 802.15.4, 10 ms slots, 2.12 ms tx offset, one slot per agent
AIR = TDMA.airtime
OFF = TDMA.tx_offset_s
FAR = np.array([[0.0, 0.0], [1000.0, 0.0], [2000.0, 0.0], [3000.0, 0.0]])  # out of range


def _offer_periodic(mac: object, n: int, hz: float, seconds: float, phase: float = 0.0) -> int:
    k = np.arange(math.ceil(seconds * hz - 1e-9))
    t = np.tile(k / hz + phase, n)
    snd = np.repeat(np.arange(n), k.size)
    mac.offer(snd, np.tile(k, n), t, FAR[snd, 0], FAR[snd, 1])  # type: ignore[attr-defined]
    return int(k.size)


def test_airtime_fits_the_slot() -> None:
    assert AIR == pytest.approx(3.36e-3)
    assert OFF + AIR < TDMA.slot_s


@pytest.mark.parametrize("hz", [5.0, 25.0, 100.0, 1000.0])
def test_delivered_rate_is_min_of_offered_and_slots(hz: float) -> None:
    """Four agents, a 40 ms superframe: 25 slots/s each. Over 4 s each agent gets
    exactly min(offered, slots from its first offer on) transmissions; the rest is
    dropped or still queued (at most queue_len)."""
    n, seconds = 4, 4.0
    mac = make_mac(TDMA, 1, n)
    offered = _offer_periodic(mac, n, hz, seconds)
    tx = mac.advance(seconds)
    superframe = 4 * TDMA.slot_s
    for i in range(n):
        mine = tx.sender == i
        sent = int((mine & ~tx.dropped).sum())
        slots = math.ceil((seconds - i * TDMA.slot_s) / superframe - 1e-9)  # slot starts in [0, 4 s)
        assert sent == min(offered, slots), (i, sent, offered, slots)
        waiting = offered - int(mine.sum())
        assert 0 <= waiting <= TDMA.queue_len
        if hz <= 25.0:
            assert waiting == 0 and not tx.dropped[mine].any()
    # no collisions: every agent has its own slot
    assert not tx.collided_anywhere.any()


def _slotted_queue(u: np.ndarray, first_slot: float, superframe: float) -> np.ndarray:
    """Slot starts of a FIFO served once per superframe at ``first_slot + m F``:
    S_k = max(first slot at or after u_k, S_{k-1} + F) (unbounded queue)."""
    s = np.empty_like(u)
    prev = -math.inf
    for k, uk in enumerate(u):
        nxt = first_slot + math.ceil((uk - first_slot) / superframe - 1e-12) * superframe
        s[k] = max(nxt, prev + superframe)
        prev = s[k]
    return s


def test_queueing_delay_matches_the_schedule() -> None:
    """Offers at random phases, about one per superframe (so a frame sometimes waits
    behind the previous one): every frame starts at the slot the schedule's closed
    form gives, tx offset and airtime later it ends."""
    n = 3
    mac = make_mac(Tdma(queue_len=50), 2, n)
    superframe = n * TDMA.slot_s
    g = np.random.default_rng(4)
    frames = 400
    t = {i: np.round(np.sort(np.arange(frames) * superframe + g.uniform(0, superframe, frames)), 6)
         for i in range(n)}
    for i in range(n):
        mac.offer(np.full(frames, i), np.arange(frames), t[i], np.full(frames, 1000.0 * i),
                  np.zeros(frames))
    tx = mac.advance(frames * superframe + 1.0)
    for i in range(n):
        mine = tx.sender == i
        o = np.argsort(tx.seq[mine])
        want = _slotted_queue(t[i], i * TDMA.slot_s, superframe)
        np.testing.assert_allclose(tx.start[mine][o], want + OFF, atol=1e-9)
        np.testing.assert_allclose(tx.end[mine][o], want + OFF + AIR, atol=1e-9)
    waited = tx.start - OFF - tx.t_offer
    assert (waited > superframe).any()  # some frames queued behind the previous one


def test_mean_wait_for_the_next_slot() -> None:
    """Frames offered at uniform phases with an empty queue wait (j slot - u) mod F
    for their slot: mean F/2. Confidence: within 5 standard errors (F/sqrt(12 N))."""
    n, frames = 4, 4000
    superframe = n * TDMA.slot_s
    mac = make_mac(TDMA, 3, n)
    g = np.random.default_rng(5)
    u = np.round(2 * superframe * np.arange(frames) + g.uniform(0, superframe, frames), 6)
    mac.offer(np.zeros(frames, dtype=np.int64), np.arange(frames), u, np.zeros(frames), np.zeros(frames))
    tx = mac.advance(3 * frames * superframe)
    wait = tx.start - OFF - tx.t_offer
    np.testing.assert_allclose(wait, np.mod(-tx.t_offer, superframe), atol=1e-9)
    se = superframe / math.sqrt(12 * frames)
    assert abs(wait.mean() - superframe / 2) < 5 * se


def test_agents_sharing_a_slot_always_collide() -> None:
    """Agents 0 and 1 share slot 0: at agent 2 (within interference range of both)
    every frame of both is lost; at agent 3 (in range of 0 only) 0's frames arrive;
    0 and 1 cannot hear each other (both transmitting). Agent 2's own slot is clean."""
    pos = np.array([[0.0, 0.0], [200.0, 0.0], [100.0, 0.0], [-250.0, 0.0]])
    p = Tdma(schedule=((0, 1), (2,), (3,)), reception=Reception(interference_range=300.0))
    mac = make_mac(p, 1, 4)
    k = np.arange(300)
    t = k * 0.03
    for i in range(4):
        mac.offer(np.full(k.size, i), k, t, np.full(k.size, pos[i, 0]), np.full(k.size, pos[i, 1]))
    tx = mac.advance(10.0)
    f, r, out = mac.receive_all(tx, pos)
    s = tx.sender[f]
    assert np.all(out.cause[((s == 0) | (s == 1)) & (r == 2)] == COLLIDED)
    assert np.all(out.cause[(s == 0) & (r == 1)] == HALF_DUPLEX)
    assert np.all(out.cause[(s == 1) & (r == 0)] == HALF_DUPLEX)
    assert np.all(out.cause[(s == 0) & (r == 3)] == DELIVERED)  # 1 is 450 m away
    assert np.all(out.cause[(s == 1) & (r == 3)] == COLLIDED)  # 0 is 250 m away
    assert np.all(out.cause[s >= 2] == DELIVERED)
    assert ((s == 0) & (r == 2)).sum() == k.size


def test_ideal_is_no_mac() -> None:
    """The ideal MAC hands every frame back at its offer time, alone on the air."""
    mac = make_mac(Ideal(), 1, 3)
    mac.offer([0, 1, 2], [0, 0, 0], [0.0, 0.0, 0.001], [0, 1, 2], [0, 0, 0])
    tx = mac.advance(0.001)
    assert len(tx) == 2 and np.array_equal(tx.start, tx.t_offer) and np.array_equal(tx.end, tx.t_offer)
    assert not tx.collided_anywhere.any()
    assert len(mac.advance(1.0)) == 1


# -- the lookahead rule, in a windowed run --------------------------------------------

def _windowed(mac: object, w: int, dt: float, snd: np.ndarray, seq: np.ndarray, tick: np.ndarray,
              pos: np.ndarray) -> tuple[int, Transmissions]:
    """Windows of ``w`` ticks: at each boundary B the frames offered in the window
    are handed over and the MAC advanced to B dt. Returns the number of frames whose
    first visible tick ceil(end / dt) (ns arithmetic) is before the boundary at which
    they became final (causality broken), and everything."""
    dt_ns = round(dt * 1e9)
    late = 0
    parts = []
    last = int(tick.max()) + 100
    for b in range(w, last + w, w):
        m = (tick >= b - w) & (tick < b)
        mac.offer(snd[m], seq[m], tick[m] * dt, pos[snd[m], 0], pos[snd[m], 1])  # type: ignore[attr-defined]
        tx = mac.advance(b * dt)  # type: ignore[attr-defined]
        ok = ~tx.dropped
        end_ns = np.round(tx.end[ok] * 1e9).astype(np.int64)
        visible = np.maximum(-(-end_ns // dt_ns), np.round(tx.t_offer[ok] / dt).astype(np.int64) + 1)
        late += int((visible < b).sum())
        parts.append(tx)
    parts.append(mac.advance((last + 2 * w + 200) * dt))  # type: ignore[attr-defined]
    return late, Transmissions.concat(parts)


@pytest.mark.parametrize("kind", ["csma", "tdma"])
def test_lookahead_windows_are_exact_and_one_more_tick_is_not(kind: str) -> None:
    """With windows of ``lookahead_ticks`` no frame becomes final after the tick it is
    visible at, and the results equal a run advanced tick by tick; one tick more
    breaks causality for some frame."""
    n, dt = 6, 1e-3
    g = np.random.default_rng(8)
    pos = g.uniform(0, 300, (n, 2))
    ticks = np.arange(0, 2000, 10 if kind == "tdma" else 1)
    snd = np.repeat(np.arange(n), ticks.size)
    tick = np.tile(ticks, n)
    keep = g.uniform(size=tick.size) < (0.5 if kind == "tdma" else 0.3)
    snd, tick = snd[keep], tick[keep]
    seq = np.zeros(snd.size, dtype=np.int64)
    for i in range(n):
        seq[snd == i] = np.arange((snd == i).sum())
    params = Tdma(queue_len=4) if kind == "tdma" else Csma(queue_len=4)
    w = make_mac(params, 1, n).lookahead_ticks(dt)
    assert w == (6 if kind == "tdma" else 1)  # 2.12 ms + 3.36 ms = 5.48 ms; csma: one tick
    late, got = _windowed(make_mac(params, 1, n), w, dt, snd, seq, tick, pos)
    assert late == 0
    _, ref = _windowed(make_mac(params, 1, n), 1, dt, snd, seq, tick, pos)
    for name in ("sender", "seq", "start", "end", "dropped", "ov_ptr", "ov_sender"):
        a, b = getattr(got, name), getattr(ref, name)
        o1 = np.lexsort((got.seq, got.sender)) if name not in ("ov_ptr", "ov_sender") else slice(None)
        o2 = np.lexsort((ref.seq, ref.sender)) if name not in ("ov_ptr", "ov_sender") else slice(None)
        np.testing.assert_array_equal(a[o1], b[o2], err_msg=name)
    late, _ = _windowed(make_mac(params, 1, n), w + 1, dt, snd, seq, tick, pos)
    assert late > 0


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31), cuts=st.lists(st.integers(0, 400), max_size=10))
def test_tdma_chunk_invariance(seed: int, cuts: list[int]) -> None:
    """TDMA results do not depend on how the horizon is chunked."""
    n = 5
    g = np.random.default_rng(seed)
    pos = g.uniform(0, 400, (n, 2))
    frames = 400
    snd = g.integers(0, n, frames)
    t = np.sort(g.integers(0, 400, frames)) * 1e-3
    seq = np.zeros(frames, dtype=np.int64)
    for i in range(n):
        seq[snd == i] = np.arange((snd == i).sum())
    p = Tdma(n_slots=3, queue_len=3)  # agents share slots: collisions
    results = []
    for chunks in ([], sorted(set(cuts))):
        mac = make_mac(p, seed, n)
        mac.offer(snd, seq, t, pos[snd, 0], pos[snd, 1])
        results.append(Transmissions.concat([mac.advance(c * 1e-3) for c in chunks] + [mac.advance(10.0)]))
    for name in Transmissions.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(results[0], name), getattr(results[1], name), err_msg=name)
