"""``crash`` faults in a deployment kill the real agent process (SIGKILL) and start a
new one for the restart; the merged results are those of the in-process run."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest

from cosim import config
from cosim.config import ConfigError
from cosim.deploy import crashes, placement
from cosim.deploy.coordinator import Coordinator, ProcInfo
from cosim.deploy.launch import Deployment, deploy
from cosim.deploy.protocol import DeployError
from cosim.net import zsession
from cosim.sim.kernel import Simulation
from tests.zenoh.zhelpers import assert_identical, secret_file


def _events(s: dict) -> list[tuple[str, int]]:
    return [(e["event"], e["life"]) for e in s["deploy"]["crashes"]]


def test_crash_kills_the_process_and_a_new_one_restarts_it(tmp_path: Path) -> None:
    """Two crashes whose downtimes overlap, under extra loss, J from packets."""
    cfg = config.resolve({"faults": [{"kind": "crash", "agent": 8, "start": 0.1, "restart": 0.2},
                                     {"kind": "crash", "agent": 3, "start": 0.15, "restart": 0.25}]},
                         ["sim.duration=0.3", "deploy.timeout_s=20", "radio.extra_loss=0.2",
                          'esc.j_source="packets"'])
    b = deploy(cfg, 4, log_dir=tmp_path)
    d = b.summary["deploy"]
    assert d["assignment"]["8"] == [8] and d["assignment"]["3"] == [3]  # each crashing agent alone
    assert d["former_exit_codes"] == {"8": [-signal.SIGKILL], "3": [-signal.SIGKILL]}  # really died
    assert d["exit_codes"] == {"0": 0, "5": 0, "3": 0, "8": 0} and d["lost_agents"] == []
    assert sorted((e["proc"], e["event"], e["life"]) for e in d["crashes"]) == [
        (3, "crash", 0), (3, "died", 0), (3, "restart", 1), (8, "crash", 0), (8, "died", 0), (8, "restart", 1)]
    assert (tmp_path / "proc-8.1.log").exists()
    a = Simulation(cfg).run()
    assert [e["event"] for e in a.summary["faults"]["events"]] == ["crash", "crash", "restart", "restart"]
    assert a.summary["packets"]["lost_by_cause"]["receiver_down"] > 0
    assert_identical(a, b)  # the new lives replayed the first ones' parts, recordings included


def test_crash_without_restart_in_ten_tick_windows(tmp_path: Path) -> None:
    """No restart: after the last window a new process replays the dead agent's part
    to report its recordings and counters (it sends nothing)."""
    cfg = config.resolve({"faults": [{"kind": "crash", "agent": 0, "start": 0.12}]},
                         ["sim.duration=0.3", "radio.latency_ms=10", "radio.jitter_ms=4",
                          'radio.delay_kind="uniform"', "deploy.timeout_s=20"])
    b = deploy(cfg, 2, log_dir=tmp_path)
    d = b.summary["deploy"]
    assert d["window_ticks"] == 10 and d["assignment"] == {"0": [0], "1": list(range(1, 10))}
    assert d["former_exit_codes"] == {"0": [-signal.SIGKILL]}
    assert _events(b.summary) == [("crash", 0), ("died", 0), ("restart", 1)]
    a = Simulation(cfg).run()
    assert not a.timeseries["alive"][-1, 0]
    assert_identical(a, b)


def test_crash_plans_and_refusals() -> None:
    cfg = config.spec(config.resolve({"faults": [{"kind": "crash", "agent": 3, "start": 0.1, "restart": 0.105}]},
                                     ["sim.duration=0.3", "radio.latency_ms=10"]))
    with pytest.raises(ConfigError, match="at least one synchronization window"):
        crashes.schedule(cfg, 300, 10)
    assert crashes.schedule(cfg, 300, 1)[0] == crashes.ProcessCrash(0, 3, 100, 105, 100, 105)
    assert placement.assign(10, 3, {3, 7}) == [[0, 1, 2, 4, 5, 6, 8, 9], [3], [7]]
    assert placement.assign(10, 5, {3}) == [[0, 1, 2], [3], [4, 5], [6, 7], [8, 9]]
    ok = config.resolve({"faults": [{"kind": "crash", "agent": 3, "start": 0.1}]}, ["sim.duration=0.3"])
    spec = zsession.SessionSpec(mode="router", listen=(zsession.loopback(zsession.free_port()),))
    c = Coordinator(ok, "x", spec)
    c.roster.add(ProcInfo(0, list(range(10))), "ab" * 8)
    with pytest.raises(DeployError, match="must run alone"):
        c.join.check_crash_hosting()
    with pytest.raises(ConfigError, match="realtime"):
        Coordinator(ok, "x", spec, realtime=1.0)


def test_replay_chunks_round_trip() -> None:
    aggs = [bytes([k]) * (100 + k) for k in range(50)]
    chunks = crashes.pack_replay(aggs, chunk_bytes=1000)
    assert len(chunks) > 1
    got = [crashes.unpack_replay(c) for c in chunks]
    assert all(g is not None and g[1] == len(chunks) for g in got)
    assert [a for g in got if g is not None for a in g[2]] == aggs
    assert crashes.unpack_replay(b"junk") is None and crashes.unpack_replay(chunks[0][:-3]) is None


def test_pieces_the_coordinator_asks_for_the_new_life(tmp_path: Path) -> None:
    """With ``cosim coordinator`` and ``cosim agent`` run by hand, the crashing agent in
    a process of its own: the coordinator says which command to run for the new life,
    and the run ends as in process."""
    import json
    import queue
    import subprocess
    import sys
    import threading

    from cosim.outputs.run_folder import load_timeseries
    from cosim.sim.kernel import Result

    faults = [{"kind": "crash", "agent": 9, "start": 0.1, "restart": 0.15}]
    cfg_file = tmp_path / "crash.toml"
    cfg_file.write_text('[sim]\nduration = 0.25\n\n[deploy]\ntimeout_s = 20.0\n\n'
                        '[[faults]]\nkind = "crash"\nagent = 9\nstart = 0.1\nrestart = 0.15\n')
    port = zsession.free_port()
    ep = zsession.loopback(port)
    out = tmp_path / "out"
    cosim = [sys.executable, "-m", "cosim"]
    secret = secret_file(tmp_path)
    env = {**os.environ, "COSIM_SECRET_FILE": str(secret), "COLUMNS": "1000"}  # every piece reads the secret there
    coord = subprocess.Popen([*cosim, "coordinator", str(cfg_file), "--run-id", "pieces-crash", "--listen", ep,
                              "--out", str(out), "--no-figures"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    lines: queue.SimpleQueue[str] = queue.SimpleQueue()
    reader = threading.Thread(target=lambda: [lines.put(x) for x in iter(coord.stderr.readline, "")], daemon=True)
    reader.start()
    procs = [subprocess.Popen([*cosim, "agent", "--run-id", "pieces-crash", "--agents", ids, "--connect", ep,
                               "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
             for ids in ("0-8", "9")]
    try:
        text, deadline = "", time.monotonic() + 180
        while "--life 1" not in " ".join(text.split()) and time.monotonic() < deadline:
            try:
                text += lines.get(timeout=1)
            except queue.Empty:
                assert coord.poll() is None, text
        assert f"cosim agent --run-id pieces-crash --agents 9 --life 1 --secret-file {secret}" \
            in " ".join(text.split()), text
        procs.append(subprocess.Popen([*cosim, "agent", "--run-id", "pieces-crash", "--agents", "9", "--life", "1",
                                       "--connect", ep, "--quiet", "--secret-file", str(secret)],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        assert coord.wait(timeout=180) == 0
        codes = [p.wait(timeout=60) for p in procs]
    finally:
        for p in (coord, *procs):
            if p.poll() is None:
                p.kill()
                p.wait(timeout=10)
    assert codes == [0, -signal.SIGKILL, 0]
    summary = json.loads((out / "summary.json").read_text())
    ts = load_timeseries(out / "timeseries.npz")
    ts.pop("seed")
    assert summary["complete"] and [e["event"] for e in summary["deploy"]["crashes"]] == ["crash", "died", "restart"]
    cfg = config.resolve({"faults": faults}, ["sim.duration=0.25", "deploy.timeout_s=20.0"])
    assert_identical(Simulation(cfg).run(), Result(cfg, summary, ts))


def test_a_new_life_that_does_not_join_is_lost_after_the_startup_timeout(tmp_path: Path) -> None:
    """Nobody starts the new life (as with a bare ``cosim coordinator`` whose user does
    not run the logged command): it is lost ``deploy.startup_timeout_s`` after it was
    asked for, and with ``"stop"`` the others report."""
    startup_s = 30.0  # also the initial join's: three processes start in well under that, even on a loaded machine
    cfg = config.resolve({"faults": [{"kind": "crash", "agent": 8, "start": 0.1, "restart": 0.2}]},
                         ["sim.duration=0.3", f"deploy.startup_timeout_s={startup_s}"])
    with Deployment(cfg, 3, log_dir=tmp_path) as dep:
        dep.coordinator.spawn = None  # the coordinator logs the command instead
        b = dep.run()
    d = b.summary["deploy"]
    assert b.summary["complete"] is False
    (lost,) = d["lost_agents"]
    assert lost["proc"] == 8 and f"did not join within {startup_s:g} s (deploy.startup_timeout_s)" in lost["reason"]
    (asked,) = [e for e in d["crashes"] if e["event"] == "restart"]
    assert startup_s <= lost["wall_time_s"] - asked["wall_time_s"] <= startup_s + 1.5
    assert d["reported"] == [0, 5] and d["exit_codes"]["8"] == -signal.SIGKILL  # the first life's crash
