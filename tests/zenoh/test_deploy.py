"""Multi-process deployments: identical to in process, and bounded waits everywhere."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from zhelpers import FAULTS, assert_identical

from cosim import config, testing, zsession
from cosim.config import ConfigError
from cosim.deploy.coordinator import Coordinator
from cosim.deploy.launch import deploy, split
from cosim.kernel import Simulation


def _inproc(cfg: dict[str, Any]) -> Any:
    return Simulation(cfg).run()


def test_split_is_contiguous_and_even() -> None:
    assert split(10, 1) == [list(range(10))]
    assert split(10, 3) == [[0, 1, 2, 3], [4, 5, 6], [7, 8, 9]]
    assert [len(b) for b in split(10, 10)] == [1] * 10
    with pytest.raises(ConfigError, match="between 1 and"):
        split(10, 11)


def test_two_processes_equal_inproc(tmp_path: Path) -> None:
    cfg = config.resolve({}, ["sim.duration=0.3"])
    b = deploy(cfg, 2, log_dir=tmp_path / "logs")
    assert b.summary["complete"] and b.summary["transport"] == "zenoh-deploy"
    d = b.summary["deploy"]
    assert d["processes"] == 2 and d["lost_agents"] == [] and d["window_ticks"] == 1
    assert d["exit_codes"] == {"0": 0, "5": 0}
    assert_identical(_inproc(cfg), b)


def test_ten_processes_through_the_cli_equal_cosim_run(tmp_path: Path) -> None:
    """``cosim deploy -P 10`` writes the files of ``cosim run``, with the same contents."""
    sets = ["--set", "sim.duration=0.3", "--seed", "7", "--no-figures", "--quiet"]
    for cmd, out in ((["run"], "run"), (["deploy", "--processes", "10"], "deploy")):
        subprocess.run([sys.executable, "-m", "cosim", *cmd, *sets, "--out", str(tmp_path / out)],
                       check=True, timeout=600)
    a, b = tmp_path / "run", tmp_path / "deploy"
    assert (a / "config.toml").read_text() == (b / "config.toml").read_text()
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    assert sb["deploy"]["processes"] == 10 and sb["complete"]
    for k in set(sa) | set(sb):
        if k not in testing.WALL_KEYS:
            assert sa.get(k) == sb.get(k), k
    with np.load(a / "timeseries.npz") as za, np.load(b / "timeseries.npz") as zb:
        assert set(za.files) == set(zb.files)
        for k in za.files:
            assert np.array_equal(za[k], zb[k], equal_nan=True), k


def test_a_window_of_ten_ticks_with_a_10_ms_latency(tmp_path: Path) -> None:
    cfg = config.resolve({}, ["sim.duration=0.3", "radio.latency_ms=10", "radio.jitter_ms=5",
                              "radio.delay_kind=\"uniform\"", "esc.j_source=\"packets\""])
    b = deploy(cfg, 3, log_dir=tmp_path)
    assert b.summary["deploy"]["window_ticks"] == 10 and b.summary["deploy"]["windows"] == 30
    assert_identical(_inproc(cfg), b)


def test_three_processes_equal_inproc_under_faults(tmp_path: Path) -> None:
    cfg = config.resolve(FAULTS)
    b = deploy(cfg, 3, log_dir=tmp_path)
    a = _inproc(cfg)
    assert a.summary["faults"]["events"] and a.summary["packets"]["rejected"] > 0
    assert_identical(a, b)


def test_ten_tick_windows_decided_at_once_equal_inproc_under_faults(tmp_path: Path) -> None:
    """A whole window's beacons decided in one call (each with its send tick's positions),
    jitter, J from packets and every fault: still the in-process run."""
    t = copy.deepcopy(FAULTS)
    t["radio"] = {"latency_ms": 10.0, "jitter_ms": 6.0, "delay_kind": "uniform"}
    t["esc"] = {"j_source": "packets"}
    cfg = config.resolve(t)
    b = deploy(cfg, 3, log_dir=tmp_path)
    assert b.summary["deploy"]["window_ticks"] == 10
    a = _inproc(cfg)
    assert a.summary["packets"]["duplicated"] > 0 and a.summary["faults"]["events"]
    assert_identical(a, b)


def test_a_lookahead_beyond_the_smallest_delay_is_refused() -> None:
    cfg = config.resolve({}, ["sim.duration=0.1", "radio.latency_ms=5"])
    spec = zsession.SessionSpec(mode="router", listen=(zsession.loopback(zsession.free_port()),))
    with pytest.raises(ConfigError, match="causality"):
        Coordinator(cfg, "x", spec, lookahead_ms=10)
    with pytest.raises(ConfigError, match="whole number"):
        Coordinator(cfg, "x", spec, lookahead_ms=2.5)
    assert Coordinator(cfg, "x", spec).window_ticks == 5
    assert Coordinator(cfg, "x", spec, lookahead_ms=2).window_ticks == 2


def test_cli_refuses_a_bad_lookahead(tmp_path: Path) -> None:
    p = subprocess.run([sys.executable, "-m", "cosim", "deploy", "--lookahead-ms", "10", "--set",
                        "sim.duration=0.1", "--out", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "causality" in p.stderr and p.stderr.count("\n") == 1
    assert not any(tmp_path.iterdir())  # refused before anything was started or written


def _same_except_lateness(a: Any, b: Any) -> None:
    for k in a.timeseries:
        assert np.array_equal(a.timeseries[k], b.timeseries[k], equal_nan=True), k
    for k in set(a.summary) - testing.WALL_KEYS - {"packets"}:
        assert a.summary[k] == b.summary[k], k
    pa, pb = dict(a.summary["packets"]), dict(b.summary["packets"])
    pa.pop("late"), pb.pop("late")
    assert pa == pb


def test_realtime_paces_to_the_wall_clock(tmp_path: Path) -> None:
    cfg = config.resolve({}, ["sim.duration=0.3"])
    b = deploy(cfg, 2, log_dir=tmp_path, realtime=0.5)
    rt = b.summary["realtime"]
    assert rt["factor"] == 0.5 and {"late_packets", "missed_ticks", "ticks", "max_lag_s"} <= set(rt)
    assert b.summary["wall_time_s"] >= 0.3 / 0.5 - 0.02  # half speed: 0.6 s of wall clock
    assert b.summary["packets"]["late"] == rt["late_packets"]
    _same_except_lateness(_inproc(cfg), b)  # conservative synchronization: the same run


def test_realtime_too_fast_counts_missed_ticks_and_late_packets(tmp_path: Path) -> None:
    cfg = config.resolve({}, ["sim.duration=0.2"])
    b = deploy(cfg, 2, log_dir=tmp_path, realtime=1000.0)  # 1 us of wall clock per tick: hopeless
    rt = b.summary["realtime"]
    assert rt["missed_ticks"] > 0 and rt["late_packets"] > 0 and rt["max_lag_s"] > 0
    assert b.summary["packets"]["late"] == rt["late_packets"]
    _same_except_lateness(_inproc(cfg), b)
