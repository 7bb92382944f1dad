"""``cosim deploy`` and ``cosim coordinator`` interrupted (SIGINT, SIGTERM): the run stops
at the current window, the agent processes report what they computed, and the merged
outputs are written (``complete: false`` and why) within ``deploy.timeout_s + 3 s``;
every process is gone within ``deploy.timeout_s + 5 s``; a second signal leaves at once
with the partial outputs last written. Exit code 130 (SIGINT) or 143 (SIGTERM)."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cosim.net import zsession
from cosim.outputs.run_folder import load_timeseries
from tests.zenoh import procs
from tests.zenoh.zhelpers import secret_file

TIMEOUT_S = 2.0  #: deploy.timeout_s of these runs, s (the bounds are formulas of it)
SAMPLE_S = 0.01  #: sim.sample_interval (the agents' recordings); statuses come every 0.1 s


def _check_outputs(out: Path, snapshot: dict[str, Any], sig: int) -> dict[str, Any]:
    """The merged outputs of a run stopped by ``sig``: the agents' recordings, not the snapshot."""
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and "partial" not in s, s
    assert f"interrupted ({signal.Signals(sig).name})" in s["incomplete_reason"], s["incomplete_reason"]
    assert s["sim_time_s"] >= snapshot["sim_time_s"] > 0
    assert s["deploy"]["lost_agents"] == []
    assert s["packets"]["sent"] > 0
    ts = load_timeseries(out / "timeseries.npz")
    t = ts["t"]
    assert t.size >= s["sim_time_s"] / SAMPLE_S - 1  # every sample of the recordings up to the stop
    assert np.allclose(np.diff(t[:-1]), SAMPLE_S) and t[-1] == pytest.approx(s["sim_time_s"])  # and the last tick
    assert np.isfinite(ts["positions"]).all()  # every process reported its agents
    assert ts["link_i"].size > 0
    return s


def _deploy(tmp_path: Path, act: Any, *flags: str, timeout_s: float = TIMEOUT_S) -> tuple[procs.Ended, Path]:
    out = tmp_path / "out"
    return procs.act_on(["deploy", "--set", "sim.duration=60", "--set", f"deploy.timeout_s={timeout_s}",
                         "--out", str(out), "--no-figures", *flags], out, tmp_path / "deploy.log", act), out


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_deploy_gathers_the_agent_processes(tmp_path: Path, sig: int) -> None:
    def interrupt(dep: Any, agents: dict[str, int]) -> None:
        assert len(agents) == 3, agents
        if sig == signal.SIGINT:
            os.killpg(dep.pid, sig)  # as Ctrl-C at a terminal: the whole foreground process group
        else:
            os.kill(dep.pid, sig)

    e, out = _deploy(tmp_path, interrupt, "-P", "3", "--quiet")
    assert e.code == 128 + sig, e.log
    s = _check_outputs(out, e.snapshot, sig)
    assert s["deploy"]["reported"] == [0, 4, 7]
    assert set(s["deploy"]["exit_codes"].values()) == {1}, s["deploy"]["exit_codes"]  # each stopped early
    assert e.written(out) <= TIMEOUT_S + procs.slack(3.0), e.written(out)
    assert e.ended - e.acted <= TIMEOUT_S + procs.slack(5.0), e.ended - e.acted
    assert e.left == [], e.left


def test_an_agent_process_that_does_not_report_is_lost_after_the_timeout(tmp_path: Path) -> None:
    """SIGSTOP one of three agent processes, then SIGTERM ``cosim deploy``: the stopped one
    cannot report and is lost ``deploy.timeout_s`` after the stop; the others' recordings
    are written, within the same bound as without it."""
    def stop_one_then_all(dep: Any, agents: dict[str, int]) -> None:
        os.kill(agents["4,5,6"], signal.SIGSTOP)
        os.kill(dep.pid, signal.SIGTERM)

    e, out = _deploy(tmp_path, stop_one_then_all, "-P", "3", "--quiet")
    assert e.code == 143, e.log
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and "interrupted (SIGTERM)" in s["incomplete_reason"]
    lost = s["deploy"]["lost_agents"]
    assert [x["proc"] for x in lost] == [4] and "no results within 2 s" in lost[0]["reason"], lost
    assert s["deploy"]["reported"] == [0, 7] and s["deploy"]["exit_codes"]["4"] == -signal.SIGKILL
    ts = load_timeseries(out / "timeseries.npz")
    assert np.isnan(ts["positions"][:, [4, 5, 6]]).all() and np.isfinite(ts["positions"][:, [0, 1, 2, 3, 7, 8, 9]]).all()
    assert TIMEOUT_S - 0.5 <= e.written(out) <= TIMEOUT_S + procs.slack(3.0), e.written(out)
    assert e.ended - e.acted <= TIMEOUT_S + procs.slack(5.0), e.ended - e.acted
    assert e.left == [], e.left


def test_a_second_interrupt_leaves_at_once_with_the_partial_outputs(tmp_path: Path) -> None:
    """One agent process stopped (SIGSTOP) keeps the gathering of the first SIGINT waiting
    (deploy.timeout_s = 60); the second SIGINT leaves at once, and the stopped process goes too."""
    def interrupt_twice(dep: Any, agents: dict[str, int]) -> None:
        os.kill(agents["5,6,7,8,9"], signal.SIGSTOP)
        os.kill(dep.pid, signal.SIGINT)
        procs.wait_line(tmp_path / "deploy.log", "stopping at window", dep)
        os.kill(dep.pid, signal.SIGINT)

    e, out = _deploy(tmp_path, interrupt_twice, "-P", "2", timeout_s=60.0)
    assert e.code == 130, e.log
    assert e.ended - e.acted <= procs.slack(5.0), e.ended - e.acted  # the close's 2 s of grace, and the interpreter's exit
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and s["partial"] is True  # the snapshot
    assert e.left == [], e.left


def test_an_interrupted_coordinator_gathers_its_agent_processes(tmp_path: Path) -> None:
    out = tmp_path / "out"
    endpoint = zsession.loopback(zsession.free_port())
    secret = str(secret_file(tmp_path))
    coord = procs.start(["coordinator", "--run-id", "stopme", "--listen", endpoint, "--set", "sim.duration=60",
                         "--set", f"deploy.timeout_s={TIMEOUT_S}", "--out", str(out), "--quiet", "--no-figures",
                         "--secret-file", secret], tmp_path / "coordinator.log")
    agents = [procs.start(["agent", "--run-id", "stopme", "--agents", ids, "--connect", endpoint, "--quiet",
                           "--secret-file", secret],
                          tmp_path / f"agent-{ids}.log") for ids in ("0-4", "5-9")]
    try:
        snapshot = procs.wait_partial(out, coord, lambda s: s["sim_time_s"] >= 0.3)
        os.kill(coord.pid, signal.SIGINT)
        sent = time.time()
        code = coord.wait(timeout=120)
        codes = [a.wait(timeout=120) for a in agents]
        ended = time.time()
    finally:
        procs.kill_started([coord, *agents])
    assert code == 130, (tmp_path / "coordinator.log").read_text()
    assert codes == [1, 1], codes  # each reported and stopped early
    s = _check_outputs(out, snapshot, signal.SIGINT)
    assert s["deploy"]["reported"] == [0, 5]
    assert (out / "summary.json").stat().st_mtime - sent <= TIMEOUT_S + procs.slack(3.0)
    assert ended - sent <= TIMEOUT_S + procs.slack(5.0), ended - sent


def test_an_interrupt_before_the_run_starts_leaves_no_process(tmp_path: Path) -> None:
    """SIGTERM while the coordinator waits for its agent processes: nothing to gather."""
    out = tmp_path / "out"
    log = tmp_path / "deploy.log"
    dep = procs.start(["deploy", "-P", "2", "--set", "sim.duration=60", "--out", str(out), "--no-figures"], log)
    kids: list[int] = []
    try:
        procs.wait_line(log, "waiting for agent processes", dep)
        kids = procs.descendants(dep.pid)
        os.kill(dep.pid, signal.SIGTERM)
        code = dep.wait(timeout=60)
        left = [k for k in kids if procs.alive(k)]
    finally:
        procs.kill_all([dep.pid, *kids])
    text = log.read_text()
    assert code == 143, text
    assert "interrupted (SIGTERM) before the run started" in procs.words(text)
    assert left == [], left
