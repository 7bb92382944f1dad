"""The medium through a csma MAC in one compiled call (:func:`cosim.net._csma_kernel.csma_deliver`)
against the staged path it replaces (:meth:`cosim.net.medium.Medium._mac_fates`, the receivers'
checks): the same delivered pairs, rows as received and counters, bit for bit, and a run calls
it once per tick with something to do and nothing else of the MAC."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim import config
from cosim.model.beacon import WIDTH, Col
from cosim.net import _csma_kernel as CK
from cosim.net.medium import Medium
from cosim.sim.kernel import Simulation


def _ring(n: int, radius: float) -> list[list[float]]:
    return [[radius * math.cos(2 * math.pi * i / n), radius * math.sin(2 * math.pi * i / n)] for i in range(n)]


def _media(n: int, radius: float, sets: list[str], monkeypatch: pytest.MonkeyPatch) -> tuple[Medium, Medium]:
    """Two media of one configuration: ``a`` in one compiled call, ``b`` staged (the MAC's step
    in Python, and its radio's decision in stages, ``Radio.decide_rows``, rather than the
    compiled loop both would share otherwise)."""
    from radios import Radio

    cfg = config.resolve({"scenario": {"name": "custom", "positions": _ring(n, radius)}},
                         ["sim.duration=0.01", 'radio.mac.kind="csma"', *sets])
    a, b = Simulation(cfg).medium, Simulation(cfg).medium
    one_pass = Medium._mac_one_pass
    monkeypatch.setattr(Medium, "_mac_one_pass", lambda self: self is not b and one_pass(self))
    monkeypatch.setattr(Radio, "one_pass", property(lambda self: self is not b.radio and self._chain is None))
    assert a._mac_one_pass() and not b._mac_one_pass() and not b.radio.one_pass
    return a, b


def _beacons(rng: np.random.Generator, n: int, ticks: range, seq: np.ndarray, dt: float,
             pos: np.ndarray) -> np.ndarray:
    """Beacon rows sent at ``ticks`` by random agents at their positions ``pos`` ((T, n, 2));
    a few are no beacon a real agent sends (a sequence number not above its last, a send
    tick outside the span, a NaN position) or claim another sender."""
    rows = []
    for j, t in enumerate(ticks):
        for i in np.flatnonzero(rng.random(n) < 0.6):
            r = np.zeros(WIDTH)
            seq[i] += 1
            r[Col.SENDER] = r[Col.ORIGIN] = i
            r[[Col.SEQ, Col.TICK, Col.T_SEND]] = seq[i], t, t * dt
            r[[Col.X, Col.Y]] = r[[Col.TX, Col.TY]] = pos[j, i]
            u = rng.random()
            if u < 0.03:
                r[Col.SEQ] = seq[i] - 1  # not above its origin's last
            elif u < 0.05:
                r[Col.TICK] = t + 5
            elif u < 0.06:
                r[Col.TX] = np.nan
            elif u < 0.09:
                r[Col.SENDER] = (i + 1) % n  # spoofed: another sender in the rows, refused by the receivers
            rows.append(r)
    return np.array(rows).reshape(-1, WIDTH)


CASES = {
    "saturated": (8, 5.0, ["radio.mac.queue_len=3"], 1),
    "windows": (12, 60.0, ["radio.mac.sensing_range=80", "radio.mac.interference_range=120", "radio.jitter_ms=2",
                           "radio.fifo=true", "radio.burst_p_gb=0.05"], 3),
    "capture_shadowing_snr": (10, 40.0, ["radio.mac.capture=true", "radio.shadowing.sigma_db=6",
                                         'estimator.kind="snr"', "radio.mac.lifetime_ms=1.5"], 2),
    "grid_of_cells": (90, 200.0, ["radio.mac.queue_len=2", "radio.cutoff=150"], 1),
    "ns3_profile_send_jitter": (10, 20.0, ['radio.mac.profile="802.11g-adhoc"', "radio.mac.send_jitter_us=700"], 2),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_csma_deliver_in_one_call_equals_the_staged_path(case: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Random beacons over windows of ``w`` ticks (a deployment's: positions at each tick of
    the window), to all agents or to a subset (a process's), with some rows refused as frames
    and some spoofed: the same (receiver, tick, row) triples, counters, MAC summary."""
    n, radius, sets, w = CASES[case]
    a, b = _media(n, radius, sets, monkeypatch)
    rng = np.random.default_rng(len(case))
    seq = np.full(n, -1)
    dt = a.dt
    hosted = [np.arange(n), np.sort(rng.choice(n, size=n // 2, replace=False))][case == "windows"]
    home = np.array(_ring(n, radius))
    delivered = 0
    for start in range(0, 120, w):
        end = start + w
        pos = home + np.cumsum(rng.normal(0.0, 0.2, size=(w, n, 2)), axis=0)
        rows = _beacons(rng, n, range(start, end), seq, dt, pos) if start < 100 else np.zeros((0, WIDTH))
        cand = hosted.astype(np.int64)
        positions = pos[:, cand] if w > 1 else pos[0, cand]
        got = a.deliver(rows, cand, positions, span=(start, end))
        want = b.deliver(rows, cand, positions, span=(start, end))
        for x, y in zip(got, want, strict=True):
            assert x.shape == y.shape and np.array_equal(x, y, equal_nan=True)
        delivered += got[0].size
    assert a.counters == b.counters and a.decided == b.decided
    assert a.access is not None and b.access is not None and a.access.summary() == b.access.summary()
    c = a.counters
    assert delivered > 100 and c.rejected["frame"] > 0 and c.rejected["sender"] > 0
    assert c.lost["collided"] + c.lost["queue_dropped"] > 0
    if case == "capture_shadowing_snr":
        assert c.lost["expired"] > 0
    assert a.access.mac.idle()  # everything offered became final by the end


def test_a_csma_run_calls_the_mac_once_per_tick_with_something_to_do(monkeypatch: pytest.MonkeyPatch) -> None:
    """The paper's agents at 100 Hz over 802.11g: each tick with a beacon or a frame still
    queued is one compiled call, the staged path is never taken, and the ticks in between
    (the MAC idle, nothing sent) call nothing."""
    calls = {"fused": 0, "staged": 0}
    fused, staged = CK.csma_deliver, Medium._mac_fates

    def count_fused(*args: object) -> object:
        calls["fused"] += 1
        return fused(*args)

    def count_staged(self: Medium, *args: object) -> object:
        calls["staged"] += 1
        return staged(self, *args)

    monkeypatch.setattr(CK, "csma_deliver", count_fused)
    monkeypatch.setattr(Medium, "_mac_fates", count_staged)
    sim = Simulation(config.resolve({}, ["sim.duration=0.5", 'radio.mac.preset="wifi-adhoc"', "radio.beacon_hz=100"]))
    r = sim.run()
    ticks = sim.total_ticks
    beacon_ticks = ticks // 10
    assert calls["staged"] == 0
    assert beacon_ticks <= calls["fused"] < ticks // 2  # ten beacons at once keep the air busy ~3 ms
    assert r.summary["medium"]["frames_sent"] > 0
