"""The medium's compiled paths against their references: the receivers' checks
(compiled = NumPy, reasons and counts included) and the pair search over several
send ticks in one call (= one call per send tick)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from cosim import config
from cosim.model.beacon import ORIGIN, WIDTH
from cosim.net.medium import Medium
from cosim.sim.kernel import Simulation


@pytest.fixture(scope="module")
def medium() -> Medium:
    return Simulation(config.resolve({}, ["sim.duration=0.01"])).medium


def _rows(rng: np.random.Generator, k: int, width: int = WIDTH) -> np.ndarray:
    """Delivered rows, most valid, many broken in one or several ways (NaN, inf, out of range)."""
    prow = rng.normal(size=(k, width)) * rng.choice([1e-3, 1.0, 1e3, 1e6], size=(k, width))
    prow[:, 0] = rng.choice([0, 1, 2.5, -1, 10, 11, np.nan, 3], size=k)
    if width > 10:
        prow[:, 10] = np.where(rng.random(k) < 0.8, prow[:, 0], 4)
    prow[:, 2] = rng.integers(0, 100, size=k)
    prow[:, 3] = prow[:, 2] * 1e-3 + rng.choice([0, 1e-4, 2e-3, -5e-3, np.nan, np.inf], size=k)
    prow[:, 1] = rng.choice([0, 5, 40, 200, -1, 2**32 + 3, 2**33 + 500, np.inf, -np.inf, np.nan], size=k)
    for c in (4, 5, 6, 7):
        prow[rng.random(k) < 0.05, c] = rng.choice([np.nan, np.inf, -np.inf])
    return prow


def _check_numpy(medium: Medium, rec: np.ndarray, ticks: np.ndarray, prow: np.ndarray) -> np.ndarray:
    """``Medium._check`` in NumPy: the reference the compiled one is tested against (counted
    into ``medium.counters.rejected`` the same way)."""
    d = medium.defence
    bad = np.zeros(rec.size, dtype=bool)
    rej = medium.counters.rejected

    def check(fail: Any, reason: str) -> None:
        new = np.asarray(fail, dtype=bool) & ~bad
        k = int(new.sum())
        if k:
            rej[reason] = rej.get(reason, 0) + k
            bad[new] = True

    with np.errstate(invalid="ignore"):
        check(~np.isfinite(prow[:, 3:8]).all(axis=1), "nonfinite")
        check((np.abs(prow[:, 4:6]) > d.arena).any(axis=1), "arena")
        n = medium.radio.n_agents
        check((prow[:, 0] < 0) | (prow[:, 0] >= n) | (prow[:, 0] != np.floor(prow[:, 0])), "sender")
        check(prow[:, 0] != prow[:, ORIGIN], "sender")
        age = ticks * medium.dt - prow[:, 3]
        check((age < -d.tolerance) | (age > d.max_delay + medium.dt + d.tolerance)
              | (np.abs(prow[:, 3] - prow[:, 2] * medium.dt) > d.tolerance), "time")
        seq = np.mod(prow[:, 1], 2.0**32)
        check((prow[:, 1] < 0) | (seq > ticks / d.beacon_ticks + 2), "seq")
    return ~bad


@pytest.mark.parametrize("seed", [10, 11])
def test_compiled_checks_equal_numpy(medium: Medium, seed: int) -> None:
    """Every row is as wide as a beacon row (its origin column included)."""
    rng = np.random.default_rng(seed)
    seen: dict[str, int] = {}
    for _ in range(200):
        k = int(rng.integers(1, 40))
        prow = _rows(rng, k)
        ticks = (prow[:, 2] + rng.integers(0, 30, size=k)).astype(np.int64)
        rec = np.zeros(k, dtype=np.int64)
        medium.counters.rejected = {}
        ok = medium._check(rec, ticks, prow)
        got = dict(medium.counters.rejected)
        medium.counters.rejected = {}
        want = _check_numpy(medium, rec, ticks, prow)
        assert (np.ones(k, dtype=bool) if ok is None else ok).tolist() == want.tolist()
        assert got == medium.counters.rejected
        for r, n in got.items():
            seen[r] = seen.get(r, 0) + n
    assert set(seen) == {"nonfinite", "arena", "sender", "time", "seq"}


def test_pairs_over_send_ticks_equal_one_call_per_tick(medium: Medium) -> None:
    rng = np.random.default_rng(3)
    cand = np.array([1, 4, 6, 9], dtype=np.int64)
    pos = rng.uniform(-400, 400, size=(5, cand.size, 2))  # positions at 5 send ticks
    at = np.sort(rng.integers(0, 5, size=30))
    rows = np.zeros((30, 11))
    rows[:, 0] = rng.integers(0, 10, size=30)
    rows[:, 8:10] = rng.uniform(-400, 400, size=(30, 2))
    b, r, d = medium.pairs(rows, cand, pos, at)
    parts = [medium.pairs(rows[at == t], cand, pos[t]) for t in range(5)]
    offs = np.concatenate([[0], np.cumsum([(at == t).sum() for t in range(5)])])
    assert b.tolist() == np.concatenate([p[0] + offs[t] for t, p in enumerate(parts)]).tolist()
    assert r.tolist() == np.concatenate([p[1] for p in parts]).tolist()
    assert d.tolist() == np.concatenate([p[2] for p in parts]).tolist()


def test_indexed_pairs_over_send_ticks_equal_all_pairs(medium: Medium, monkeypatch: pytest.MonkeyPatch) -> None:
    from cosim.net import medium as M

    rng = np.random.default_rng(4)
    cand = np.arange(10, dtype=np.int64)
    pos = rng.uniform(-600, 600, size=(3, cand.size, 2))
    at = np.sort(rng.integers(0, 3, size=25))
    rows = np.zeros((25, 11))
    rows[:, 0] = rng.integers(0, 10, size=25)
    rows[:, 8:10] = rng.uniform(-600, 600, size=(25, 2))
    want = medium.pairs(rows, cand, pos, at)
    monkeypatch.setattr(M, "GRID_MIN", 0)
    got = medium.pairs(rows, cand, pos, at)
    for g, w in zip(got, want, strict=True):
        assert g.tolist() == w.tolist()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_grid_pairs_equal_all_pairs(seed: int) -> None:
    """The cell grid finds every pair all_pairs finds, in the same order, the same
    distances: candidates clustered and spread (up to more cells than candidates), pairs
    at exactly the cutoff along an axis, beacons far outside and at NaN positions."""
    from cosim.net import _pairs_kernel as PK

    rng = np.random.default_rng(seed)
    cutoff = 100.0
    for spread in (50.0, 400.0, 1e5):
        cand = np.sort(rng.choice(5000, size=300, replace=False)).astype(np.int64)
        pos = rng.uniform(-spread, spread, size=(cand.size, 2))
        pos[:20] = np.round(pos[:20] / cutoff) * cutoff  # on cell edges, at the cutoff of each other
        rows = np.zeros((120, 11))
        rows[:, 0] = rng.choice(cand, size=120)
        rows[:, 8:10] = pos[rng.integers(0, cand.size, size=120)] + rng.normal(0.0, 30.0, size=(120, 2))
        rows[:10, 8:10] = pos[:10] + np.array([cutoff, 0.0])  # exactly at the cutoff of a candidate
        rows[10:12, 8] = [np.nan, 1e9]
        m = rows.shape[0] * cand.size
        want_b, want_r, want_d = (np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64), np.empty(m))
        q = PK.all_pairs(rows, cand, pos.reshape(1, -1, 2), np.zeros(rows.shape[0], dtype=np.int64), cutoff,
                         want_b, want_r, want_d)
        b, r, d = PK.grid_pairs(rows, cand, pos, cutoff)
        assert q > 100 or spread > 1e4
        assert b.tolist() == want_b[:q].tolist()
        assert r.tolist() == want_r[:q].tolist()
        assert d.tolist() == want_d[:q].tolist()


def test_the_distance_test_of_a_pair() -> None:
    """:func:`PK.pair_distance`: the sender is no receiver of its own beacon, a candidate at
    the cutoff is within it, one beyond or at a position that is not a number is not, and
    two at one place are 1e-9 m apart (what the radio decides at)."""
    from cosim.net import _pairs_kernel as PK

    assert PK.pair_distance(3.0, 0.0, 0.0, 3, 1.0, 0.0, 10.0) == -1.0
    assert PK.pair_distance(3.0, 0.0, 0.0, 4, 6.0, 8.0, 10.0) == 10.0
    assert PK.pair_distance(3.0, 0.0, 0.0, 4, 6.0, 8.0 + 1e-9, 10.0) == -1.0
    assert PK.pair_distance(3.0, 2.0, 2.0, 4, 2.0, 2.0, 10.0) == 1e-9
    assert PK.pair_distance(3.0, 0.0, 0.0, 4, np.nan, 0.0, 10.0) == -1.0
    assert PK.pair_distance(3.0, np.inf, 0.0, 4, 0.0, 0.0, 1e300) == -1.0


#: radios for the one-pass test: memoryless ones, and each loss model with memory
ONE_PASS: dict[str, tuple[dict[str, Any], list[str]]] = {
    "paper": ({}, []),
    "wifi-adhoc": ({}, ['radio.preset="wifi-adhoc"']),
    "bursts and blackouts": ({"faults": [{"kind": "blackout", "agent": 3, "start": 0.0, "end": 0.2},
                                         {"kind": "blackout", "link": [0, 7], "start": 0.1, "end": 0.3}]},
                             ["radio.burst_p_gb=0.2", "radio.burst_p_bg=0.3", "radio.extra_loss=0.05"]),
    "clarke fading": ({}, ['radio.outage="correlated"', "radio.doppler_hz=20.0"]),
    "shadowing": ({}, ["radio.shadowing.sigma_db=8", "radio.shadowing.d_corr=40"]),
    "shadowing and snr": ({}, ["radio.shadowing.sigma_db=8", 'estimator.kind="snr"', "radio.extra_loss=0.05"]),
}


@pytest.mark.parametrize("name", list(ONE_PASS))
def test_one_pass_fates_equal_staged(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The one-pass decision (the radio's loss models with memory included) = pairs,
    then the radio, then visibility, over a run of windows (FIFO and burst state and
    counters included)."""
    from radios import Radio

    table, sets = ONE_PASS[name]
    sets = ["sim.duration=0.01", *sets]
    a = Simulation(config.resolve(table, sets)).medium
    b = Simulation(config.resolve(table, sets)).medium
    assert a.radio.one_pass and a.radio.stateless == (name in ("paper", "wifi-adhoc") or "shadowing" in name)
    monkeypatch.setattr(Radio, "one_pass", property(lambda self: self is not b.radio and self._chain is None))
    assert a._one_pass() and not b._one_pass()  # shadowing too is decided in the one compiled pass
    rng = np.random.default_rng(5)
    cand = np.array([0, 3, 7], dtype=np.int64)
    for w in range(40):
        m = int(rng.integers(0, 12))
        rows = np.zeros((m, 11))
        rows[:, 0] = rng.integers(0, 10, size=m)
        rows[:, 1] = w
        rows[:, 2] = 10 * w + np.sort(rng.integers(0, 10, size=m))
        rows[:, 3] = rows[:, 2] * 1e-3
        rows[:, 8:10] = rng.uniform(-300, 300, size=(m, 2))
        pos = rng.uniform(-300, 300, size=(10, cand.size, 2))
        at = rows[:, 2].astype(np.int64) - 10 * w
        for x, y in zip(a._fates(rows, cand, pos, at), b._fates(rows, cand, pos, at), strict=True):
            assert (x is None and y is None) or x.tolist() == y.tolist()  # the reported SNR too
    assert a.counters == b.counters and a.counters.sent > 0 and sum(a.counters.lost.values()) > 0
    assert a.decided == b.decided
    for cause in ("burst", "blackout") if "bursts" in name else ():
        assert a.counters.lost[cause] > 0, cause


@pytest.mark.parametrize("sets", [[], ['estimator.kind="snr"'], ["radio.shadowing.sigma_db=8", 'estimator.kind="snr"']])
def test_one_pass_deliver_of_many_candidates_equals_staged(sets: list[str], monkeypatch: pytest.MonkeyPatch) -> None:
    """Over 64 candidate receivers (the grid of cells, then one compiled pass): the same
    delivered pairs, rows as received (SNR included) and counters as the staged path."""
    from radios import Radio

    cfg = config.resolve({}, ['scenario.name="grid"', "scenario.n=120", "sim.duration=0.01", *sets])
    a = Simulation(cfg).medium
    b = Simulation(cfg).medium
    monkeypatch.setattr(Radio, "one_pass", property(lambda self: self is not b.radio and self._chain is None))
    rng = np.random.default_rng(8)
    cand = np.sort(rng.choice(120, size=100, replace=False)).astype(np.int64)
    delivered = 0
    for w in range(6):
        rows = np.zeros((30, 11))
        rows[:, 0] = np.sort(rng.choice(120, size=30, replace=False))
        rows[:, 10] = rows[:, 0]
        rows[:, 1] = w
        rows[:, 2] = w
        rows[:, 3] = w * 1e-3
        rows[:, 4:6] = rows[:, 8:10] = rng.uniform(0.0, 700.0, size=(30, 2))
        pos = rng.uniform(0.0, 700.0, size=(cand.size, 2))
        got, want = a.deliver(rows, cand, pos, span=(w, w + 1)), b.deliver(rows, cand, pos, span=(w, w + 1))
        for x, y in zip(got, want, strict=True):
            assert np.array_equal(x, y, equal_nan=True)
        delivered += got[0].size
    assert delivered > 100 and a.counters == b.counters and sum(a.counters.lost.values()) > 0
    assert a.decided == b.decided
