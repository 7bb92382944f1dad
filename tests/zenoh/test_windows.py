"""Deployments with windows as long as causality allows (the beacon schedule's and the
smallest delay's, cosim.deploy.schedule): identical to in process at every beacon rate,
crash faults whose restarts are off the beacon grid included."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim import config
from cosim.deploy.launch import deploy
from cosim.deploy.schedule import WindowSchedule
from cosim.sim.kernel import Simulation
from tests.zenoh.zhelpers import assert_identical


@pytest.mark.parametrize(("hz", "duration", "longest"), [(1000, 0.3, 1), (100, 0.5, 10), (10, 2.0, 100)])
def test_windows_of_the_beacon_schedule_equal_inproc(tmp_path: Path, hz: int, duration: float, longest: int) -> None:
    """The paper's radio (no latency, one tick from send to visible): windows of 1, 10
    and 100 ticks at 1000, 100 and 10 Hz beacons."""
    cfg = config.resolve({}, [f"sim.duration={duration}", f"radio.beacon_hz={hz}", "radio.extra_loss=0.1",
                              "radio.jitter_ms=0.5", 'radio.delay_kind="uniform"'])
    b = deploy(cfg, 3, log_dir=tmp_path)
    d = b.summary["deploy"]
    total = round(duration * 1000)
    assert d["window_ticks"] == longest and d["lookahead_ticks"] == 1
    assert d["windows"] == len(WindowSchedule.build(total, 1, beacon_ticks=1000 // hz))
    assert_identical(Simulation(cfg).run(), b)


def test_a_latency_and_a_restart_off_the_beacon_grid(tmp_path: Path) -> None:
    """100 Hz beacons, a 5 ms smallest delay (windows up to 10 ticks), J from packets, and
    an agent crashing at 0.1 s and restarting at 0.155 s: its new life beacons at 155,
    165, ... ms, which the windows around them follow."""
    cfg = config.resolve({"faults": [{"kind": "crash", "agent": 4, "start": 0.1, "restart": 0.155}]},
                         ["sim.duration=0.4", "radio.beacon_hz=100", "radio.latency_ms=5", "radio.jitter_ms=3",
                          'radio.delay_kind="uniform"', 'esc.j_source="packets"', "esc.omega0=50",
                          "deploy.timeout_s=20"])
    b = deploy(cfg, 3, log_dir=tmp_path)
    d = b.summary["deploy"]
    assert d["window_ticks"] == 10 and d["lookahead_ticks"] == 5
    assert d["windows"] == len(WindowSchedule.build(400, 5, beacon_ticks=10, phases=[155]))
    assert [e["event"] for e in d["crashes"]] == ["crash", "died", "restart"]
    a = Simulation(cfg).run()
    assert a.summary["faults"]["events"]
    assert_identical(a, b)
