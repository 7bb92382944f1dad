"""Multi-process deployments: identical to in process, and bounded waits everywhere."""

from __future__ import annotations

import copy
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cosim import config, testing
from cosim.config import ConfigError
from cosim.deploy.coordinator import Coordinator
from cosim.deploy.launch import TERM_GRACE_S, Deployment, agents_spec, deploy
from cosim.deploy.placement import blocks
from cosim.deploy.protocol import DeployError
from cosim.net import zsession
from cosim.sim.kernel import Simulation
from tests.zenoh import procs
from tests.zenoh.zhelpers import FAULTS, assert_identical


def _inproc(cfg: dict[str, Any]) -> Any:
    return Simulation(cfg).run()


def test_blocks_are_contiguous_and_even() -> None:
    assert blocks(10, 1) == [list(range(10))]
    assert blocks(10, 3) == [[0, 1, 2, 3], [4, 5, 6], [7, 8, 9]]
    assert [len(b) for b in blocks(10, 10)] == [1] * 10
    with pytest.raises(ConfigError, match="between 1 and"):
        blocks(10, 11)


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


def test_ten_tick_windows_with_correlated_fading_and_the_received_snr(tmp_path: Path) -> None:
    """Each process measures the SNR of what its agents receive, from the fading state at
    each packet, although a window's ten send ticks are decided in one call."""
    cfg = config.resolve({}, ["sim.duration=0.3", "radio.latency_ms=10", 'radio.outage="correlated"',
                              'esc.j_source="packets"', 'estimator.kind="snr"', "estimator.tau=0.05"])
    b = deploy(cfg, 3, log_dir=tmp_path)
    assert b.summary["deploy"]["window_ticks"] == 10
    assert_identical(_inproc(cfg), b)


def test_a_dither_from_the_measured_coherence_equals_inproc(tmp_path: Path) -> None:
    """``esc.dither = "measured"``: each process's agents set their links' amplitudes from the
    coherence times they measure, as in process (0.5 Hz Doppler: a second of packets reads some
    0.4 s, so the links run wider than auto's 3 m); the summary's amplitudes are the merge's."""
    cfg = config.resolve({}, ["sim.duration=1.0", 'radio.outage="correlated"', "radio.doppler_hz=0.5",
                              'esc.j_source="packets"', 'estimator.kind="snr"', 'esc.dither="measured"'])
    b = deploy(cfg, 3, log_dir=tmp_path)
    assert b.summary["tuning"]["dither"]["a_links_m"]["max"] > 3.0, b.summary["tuning"]["dither"]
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


def test_agents_reach_the_endpoint_the_coordinator_listens_on() -> None:
    assert agents_spec(zsession.SessionSpec(mode="router", listen=("tcp/0.0.0.0:7447",))).connect == (
        "tcp/127.0.0.1:7447",)
    assert agents_spec(zsession.SessionSpec(listen=("tcp/[::]:7000", "udp/10.0.0.1:7001#iface=eth0"))).connect == (
        "tcp/[::1]:7000", "udp/10.0.0.1:7001")
    assert agents_spec(zsession.SessionSpec(mode="client", connect=("tcp/127.0.0.1:9",))).connect == (
        "tcp/127.0.0.1:9",)
    for bad in ("tcp/127.0.0.1:0", "127.0.0.1:7447", "tcp/127.0.0.1"):
        with pytest.raises(DeployError, match="need an endpoint with a host and a port"):
            agents_spec(zsession.SessionSpec(listen=(bad,)))
    with pytest.raises(DeployError, match="neither listens"):
        agents_spec(zsession.SessionSpec())


def test_deploy_listens_where_told_and_says_so(tmp_path: Path) -> None:
    """``cosim deploy --listen``: the coordinator (in the ``cosim deploy`` process) listens
    there and says so; the agent processes connect there (the only endpoint they are given)."""
    endpoint = zsession.loopback(zsession.free_port())
    p = subprocess.run([sys.executable, "-m", "cosim", "deploy", "-P", "2", "--listen", endpoint, "--run-id",
                        "here", "--set", "sim.duration=0.2", "--no-figures", "--out", str(tmp_path / "out")],
                       capture_output=True, text=True, timeout=600, env={**os.environ, "COLUMNS": "300"})
    assert p.returncode == 0, p.stderr
    assert f"coordinator (in this process) listening on {endpoint}" in p.stderr, p.stderr
    # how to watch it, and (the secret kept in memory) how to have the secret file that checks what it shows
    assert f"watch it with: cosim watch here --connect {endpoint}  (it shows the run unverified" in p.stderr
    assert "start cosim deploy with --secret-out PATH" in p.stderr
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["complete"] is True


def test_deploy_connects_to_a_router_of_yours(tmp_path: Path) -> None:
    endpoint = zsession.loopback(zsession.free_port())
    with zsession.open_session(zsession.SessionSpec(mode="router", listen=(endpoint,))):
        p = subprocess.run([sys.executable, "-m", "cosim", "deploy", "-P", "2", "--connect", endpoint, "--set",
                            "sim.duration=0.2", "--no-figures", "--out", str(tmp_path / "out")],
                           capture_output=True, text=True, timeout=600, env={**os.environ, "COLUMNS": "300"})
    assert p.returncode == 0, p.stderr
    assert f"coordinator (in this process) connected to {endpoint}" in p.stderr, p.stderr
    assert re.search(rf"watch it with: cosim watch \S+ --connect {re.escape(endpoint)}  ", p.stderr), p.stderr
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["complete"] is True


def test_deploy_refuses_endpoints_its_agents_cannot_use(tmp_path: Path) -> None:
    for flags, says in ((["--listen", "tcp/127.0.0.1:0"], "--listen 'tcp/127.0.0.1:0': the agent processes need"),
                        (["--config", str(tmp_path / "z.json5")], "give --listen or --connect too")):
        p = subprocess.run([sys.executable, "-m", "cosim", "deploy", *flags, "--out", str(tmp_path / "out")],
                           capture_output=True, text=True, timeout=120, env={**os.environ, "COLUMNS": "300"})
        assert p.returncode == 2 and says in p.stderr, p.stderr
    assert not (tmp_path / "out").exists()  # nothing started


def _sleeper(ignore_term: bool = False) -> subprocess.Popen[str]:
    """A child that sleeps a minute (ignoring SIGTERM if asked), once it says it is ready."""
    code = ("import signal, sys, time\n"
            + ("signal.signal(signal.SIGTERM, signal.SIG_IGN)\n" if ignore_term else "")
            + "print('ready', flush=True)\ntime.sleep(60)\n")
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout is not None and p.stdout.readline() == "ready\n"
    return p


def test_wait_kills_a_lost_process_at_once_and_the_others_after_the_timeout(tmp_path: Path) -> None:
    dep = Deployment(config.resolve({}, ["sim.duration=0.1"]), 2, log_dir=tmp_path)  # not started
    dep.children = {0: _sleeper(), 5: _sleeper()}
    t = time.monotonic()
    codes = dep.wait(timeout=1.0, lost={5})
    took = time.monotonic() - t
    assert codes == {"0": None, "5": -signal.SIGKILL}  # None: did not exit within the timeout, killed
    assert 1.0 <= took < 1.0 + procs.slack(2.0), took
    assert all(c.poll() is not None for c in dep.children.values())


def test_close_ends_a_stopped_process_and_kills_one_that_ignores_sigterm(tmp_path: Path) -> None:
    dep = Deployment(config.resolve({}, ["sim.duration=0.1"]), 2, log_dir=tmp_path)  # not started
    stopped, stubborn = _sleeper(), _sleeper(ignore_term=True)
    os.kill(stopped.pid, signal.SIGSTOP)
    dep.children = {0: stopped, 5: stubborn}
    t = time.monotonic()
    dep.close()
    took = time.monotonic() - t
    assert stopped.returncode == -signal.SIGTERM  # continued, so it could act on SIGTERM
    assert stubborn.returncode == -signal.SIGKILL
    assert TERM_GRACE_S <= took < TERM_GRACE_S + procs.slack(2.0), took
