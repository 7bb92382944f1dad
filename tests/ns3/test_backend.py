"""``radio.backend = "ns3"``: ns-3 in lock step with the kernel (cosim/docs/radio.md).

Skipped without the PyPI ns3 wheel (``pip install -e ".[ns3]"``). ns-3's import takes
seconds: it is made once, by the module's first test."""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cosim import config
from cosim.net import ns3

if not ns3.available():
    pytest.skip('no ns3 wheel here (pip install -e ".[ns3]")', allow_module_level=True)

from cosim.cli import main
from cosim.model.beacon import SNR, WIDTH, Col
from cosim.net.ns3 import Ns3Params
from cosim.net.ns3.backend import NOT_RECEIVED, Ns3Medium
from cosim.sim.kernel import Simulation
from radios import Radio, RadioParams, SnrReport

DT = 1e-3  #: s
#: 0 and 1 within range of each other (10 m), 2 beyond ns-3's ~51 m detection range of both
LINE = np.array([[0.0, 0.0], [10.0, 0.0], [100.0, 0.0]])
NOISE_DBM = -174.0 + 10.0 * math.log10(20e6) + 7.0  #: thermal noise in 20 MHz plus the noise figure, dBm
SHORT = ["sim.duration=0.3", 'radio.backend="ns3"', "radio.beacon_hz=100", 'radio.beacon_phase="random"',
         "radio.mac.send_jitter_us=999", 'esc.j_source="packets"']


def _rows(tick: int, senders: list[int], pos: np.ndarray, per: int = 1) -> np.ndarray:
    """``per`` beacons of each of ``senders`` at ``tick`` (seq ``tick * per + k``), from ``pos``."""
    rows = np.zeros((len(senders) * per, WIDTH))
    for j, (i, k) in enumerate((i, k) for i in senders for k in range(per)):
        r = rows[j]
        r[Col.SENDER] = r[Col.ORIGIN] = i
        r[[Col.SEQ, Col.TICK, Col.T_SEND]] = tick * per + k, tick, tick * DT
        r[[Col.X, Col.Y]] = r[[Col.TX, Col.TY]] = pos[i]
    return rows


def _steps(medium: Ns3Medium, pos: np.ndarray, ticks: int, per: int = 1) -> list[tuple[Any, ...]]:
    """Every agent sends ``per`` beacons at each of ``ticks`` ticks, in lock step; per step
    (end tick, receivers, visible ticks, rows as received, reception times in s)."""
    n = pos.shape[0]
    out = []
    for s in range(ticks):
        rec, vis, prow = medium.deliver(_rows(s, list(range(n)), pos, per), np.arange(n), pos, span=(s, s + 1))
        out.append((s + 1, rec, vis, prow, medium.last_times.copy()))
    return out


@pytest.fixture(scope="module")
def line() -> Iterator[tuple[Ns3Medium, list[tuple[Any, ...]]]]:
    """Three agents on a line, 20 ticks of a beacon each per tick, the SNR measured."""
    medium = Ns3Medium(Radio(RadioParams(), 1, 3), DT, jitter_s=900e-6, snr=SnrReport(step_db=0.5, min_db=0.0, max_db=60.0))
    yield medium, _steps(medium, LINE, 20)
    medium.close()


def test_the_backend_delivers_the_rows_sent_with_their_snr(line: tuple[Ns3Medium, list[Any]]) -> None:
    medium, steps = line
    got = [(int(prow[k, Col.SENDER]), int(r)) for _, rec, _, prow, _ in steps for k, r in enumerate(rec)]
    assert got.count((0, 1)) >= 15 and got.count((1, 0)) >= 15  # most of 20 beacons each way
    # ns-3's RSSI less its noise: log-distance at 10 m, to the report's 0.5 dB; less where agent 2's
    # frame overlapped (ns-3's noise is noise plus interference: the SNR column is its SINR)
    want = Ns3Params().propagation.rx_power_dbm(10.0) - NOISE_DBM
    snr = []
    for _, rec, _, prow, _ in steps:
        for k in range(rec.size):
            sender, seq = int(prow[k, Col.SENDER]), int(prow[k, Col.SEQ])
            assert np.array_equal(prow[k, :WIDTH], _rows(seq, [sender], LINE)[0])  # the row it sent
            snr.append(prow[k, SNR])
    assert max(snr) <= want + 0.3 and np.mean(np.abs(np.array(snr) - want) <= 0.3) > 0.5, (want, snr)
    c = medium.counters
    assert c.sent == 20 * 3 * 2 and medium.receptions == len(got)
    assert c.lost[NOT_RECEIVED] == c.sent - medium.receptions
    # every beacon went on the air, 198 us each (124-byte MPDU at 6 Mbit/s, the 6 us signal extension)
    air = medium.airtime_s()
    tx, busy = medium.air()
    assert abs(air - 198e-6) < 1e-9
    assert tx == 60 and medium.transmissions_by_agent() == [20, 20, 20]
    assert 40 * air - 1e-12 <= busy <= 60 * air + 1e-12  # 0 and 1 sense each other: never together


def test_lock_step_receptions_fall_inside_their_tick_and_are_visible_at_its_end(
        line: tuple[Ns3Medium, list[Any]]) -> None:
    _, steps = line
    for end, rec, vis, _, times in steps:
        assert times.size == rec.size
        assert np.all(vis == end)
        assert np.all(times > (end - 1) * DT) and np.all(times <= end * DT + 1e-12), (end, times)


def test_a_link_out_of_range_gets_nothing(line: tuple[Ns3Medium, list[Any]]) -> None:
    _, steps = line
    for _, rec, _, prow, _ in steps:
        assert not np.any(rec == 2) and not np.any(prow[:, Col.SENDER] == 2)


def _crowd(seed: int) -> list[tuple[int, int, int]]:
    """(visible tick, receiver, seq) of what five agents 2 m apart hear when each offers four
    beacons per tick at once (no send jitter: only ns-3's own draws differ with the seed)."""
    pos = np.array([[2.0 * i, 0.0] for i in range(5)])
    medium = Ns3Medium(Radio(RadioParams(), seed, 5), DT)
    steps = _steps(medium, pos, 12, per=4)
    medium.close()
    return [(end, int(r), int(prow[k, Col.SEQ])) for end, rec, _, prow, _ in steps for k, r in enumerate(rec)]


def test_ns3_is_deterministic_per_seed_and_the_seed_matters() -> None:
    a = _crowd(1)
    assert len(a) > 50
    assert a == _crowd(1)
    assert a != _crowd(2)


def _run(seed: int) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    sim = Simulation(config.resolve({}, [*SHORT, f"run.seed={seed}"]))
    try:
        res = sim.run()
    finally:
        sim.close()
    return res.summary, res.timeseries


def test_a_run_over_ns3_is_the_same_for_a_seed_and_differs_with_another() -> None:
    s1, ts1 = _run(1)
    s1b, ts1b = _run(1)
    s2, ts2 = _run(2)
    assert s1["packets"]["delivered"] > 0 and s1["medium"]["mac"] == "ns3"
    assert s1["packets"] == s1b["packets"]
    assert all(np.array_equal(ts1[k], ts1b[k], equal_nan=True) for k in ts1)
    assert s1["packets"] != s2["packets"] or not np.array_equal(ts1["rhat"], ts2["rhat"], equal_nan=True)


def test_the_transport_steps_ns3_at_every_tick_with_beacons_or_not() -> None:
    """Beacons at 100 Hz in phase: nine ticks in ten have none, and ns-3 is still stepped
    through each, so that what it receives in a tick reaches the inboxes at that tick."""
    sim = Simulation(config.resolve({}, [*SHORT, 'radio.beacon_phase="aligned"', "sim.duration=0.05"]))
    spans: list[tuple[int, int]] = []
    deliver = sim.medium.deliver

    def spy(*args: Any, span: tuple[int, int] | None = None, **kw: Any) -> Any:
        assert span is not None
        spans.append(span)
        return deliver(*args, span=span, **kw)

    sim.medium.deliver = spy  # type: ignore[method-assign]
    try:
        sim.run()
    finally:
        sim.close()
    assert len(spans) >= 50
    assert all(b == (a[1], a[1] + 1) for a, b in itertools.pairwise(spans)), spans


def test_cosim_run_over_ns3(tmp_path: Path) -> None:
    """The command end to end: a short co-simulation of the paper's team over ns-3."""
    out = tmp_path / "run"
    assert main(["run", *(a for s in SHORT for a in ("--set", s)), "--out", str(out), "--quiet", "--no-figures"]) == 0
    s = json.loads((out / "summary.json").read_text())
    pk = s["packets"]
    assert s["medium"]["mac"] == "ns3" and pk["delivered"] > 0
    assert pk["sent"] + pk["duplicated"] == pk["delivered"] + pk["lost"] + pk["rejected"] + pk["in_flight"]
    # every frame ns-3 passed up reached an inbox at the tick it was received in (the transport steps
    # ns-3 at every tick, beacons or not), but those of the last tick
    assert pk["delivered"] + pk["rejected"] + pk["in_flight"] == s["medium"]["ns3_receptions"]
    assert pk["in_flight"] <= 9 * 10  # at most every agent's beacon of the last tick heard by the nine others


def test_through_the_backend_ns3_gives_the_standalone_programs_figures() -> None:
    """experiments/mac/ns3_backend.py (the saturated circle, in lock step through the backend)
    counts what experiments/mac/ns3_reference.py (the same ns-3 scenario as one program)
    counts, transmission for transmission: the lock step changes nothing in ns-3."""
    from ns import ns as bindings

    from tests.radios.experiment_module import load

    ref = load("experiments/mac/ns3_reference.py", "ns3_reference")
    back = load("experiments/mac/ns3_backend.py", "mac_ns3_backend")
    bindings.cppyy.cppdef(ref._CPP)
    want = ref.run(bindings, 5, 0.2, 0.05, 1)
    got = back.run(5, 0.2, 0.05, 1)
    assert want["transmissions"] > 500
    for k in ("transmissions", "receptions", "frames_per_s", "pairs_lost", "pdr_in_range"):
        assert got[k] == want[k], k
    assert got["busy"] == pytest.approx(want["busy"], rel=1e-9)
