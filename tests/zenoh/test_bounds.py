"""The waits of a deployment's pieces end within the bounds the README states
(section "How the processes stay in step"), measured on real processes."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from cosim.net import zsession
from tests.zenoh import procs
from tests.zenoh.zhelpers import secret_file

START_S = 10.0  #: what a ``python -m cosim`` command may take beyond its bound: the interpreter's start
#: and imports, s (seconds on a loaded 2-core machine; the bounds it guards against were 30 s)


def _timed(args: list[str], timeout: float = 120.0) -> tuple[subprocess.CompletedProcess[str], float]:
    t = time.monotonic()
    p = subprocess.run([*procs.COSIM, *args], capture_output=True, text=True, timeout=timeout)
    return p, time.monotonic() - t


def test_a_coordinator_without_agent_processes_gives_up_after_the_startup_timeout(tmp_path: Path) -> None:
    p, took = _timed(["coordinator", "--run-id", "alone", "--listen", zsession.loopback(zsession.free_port()),
                      "--set", "deploy.startup_timeout_s=2", "--out", str(tmp_path / "out"), "--quiet"])
    assert p.returncode == 3, p.stderr
    assert "did not join within 2 s (deploy.startup_timeout_s)" in procs.words(p.stderr), p.stderr
    assert 2.0 <= took <= 2.0 + START_S, took


@pytest.mark.parametrize("router", [False, True])
def test_an_agent_process_without_a_coordinator_gives_up_after_its_startup_timeout(router: bool,
                                                                                    tmp_path: Path) -> None:
    """Reaching the coordinator counts against ``--startup-timeout`` (it used to take
    zenoh's 30 s connect timeout first); with a router but no coordinator, no start comes."""
    endpoint = zsession.loopback(zsession.free_port())
    args = ["agent", "--run-id", "nobody", "--agents", "0", "--connect", endpoint, "--startup-timeout", "3",
            "--secret-file", str(secret_file(tmp_path))]
    if router:
        with zsession.open_session(zsession.SessionSpec(mode="router", listen=(endpoint,))):
            p, took = _timed(args)
        assert "no start from a coordinator of run 'nobody' within 3 s" in procs.words(p.stderr), p.stderr
    else:
        p, took = _timed(args)
        assert "cannot open a zenoh session" in p.stderr, p.stderr
    assert p.returncode == 3, p.stderr
    assert took <= 3.0 + START_S, took


def test_the_agent_processes_of_a_stopped_coordinator_give_up_after_its_silence(tmp_path: Path) -> None:
    """SIGSTOP the coordinator: its liveliness token stays (zenoh's lease is 10 s) and its
    statuses stop; the agent processes need nothing of it window by window, but each
    ends (exit 3, saying why) ``2 * deploy.timeout_s + 5 s`` after its last status."""
    timeout_s = 1.5
    wait_s = 2 * timeout_s + 5.0
    out = tmp_path / "out"
    endpoint = zsession.loopback(zsession.free_port())
    secret = str(secret_file(tmp_path))
    coord = procs.start(["coordinator", "--run-id", "frozen", "--listen", endpoint, "--set", "sim.duration=600",
                         "--set", f"deploy.timeout_s={timeout_s}", "--out", str(out), "--quiet",
                         "--secret-file", secret], tmp_path / "coordinator.log")
    logs = [tmp_path / f"agent-{ids}.log" for ids in ("0-4", "5-9")]
    agents = [procs.start(["agent", "--run-id", "frozen", "--agents", ids, "--connect", endpoint,
                           "--secret-file", secret], log)
              for ids, log in zip(("0-4", "5-9"), logs, strict=True)]
    try:
        procs.wait_partial(out, coord, lambda s: s["sim_time_s"] >= 0.3)
        os.kill(coord.pid, signal.SIGSTOP)
        stopped = time.monotonic()
        codes = [a.wait(timeout=120) for a in agents]
        took = time.monotonic() - stopped
    finally:
        procs.kill_started([coord, *agents])
    said = [procs.words(log.read_text()) for log in logs]
    assert codes == [3, 3], said
    assert all("no word from the coordinator" in s and f"within {wait_s:g} s" in s for s in said), said
    assert wait_s - 1.0 <= took <= wait_s + 3.0, took
