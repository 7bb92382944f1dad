"""External agents (hardware in the loop): the reference script of experiments/hil/ as
one agent of a real-time deployment beside nine simulated ones."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from pathlib import Path
from typing import IO, Any

import numpy as np
import pytest

from cosim import config
from cosim.config import ConfigError
from cosim.deploy.coordinator import Coordinator
from cosim.deploy.external import beacon_key
from cosim.deploy.launch import Deployment
from cosim.net import auth, wire, zsession
from cosim.sim.kernel import Simulation

SCRIPT = Path(__file__).resolve().parents[2] / "experiments" / "hil" / "agent.py"
EXT = 9  #: the paper's agent at (188, 0): four neighbours at 37 to 63 m
R_STAR = 68.11  #: m, argmax J of the paper's channel (cosim/docs/model.md)


class Script:
    """The reference external agent as a subprocess; its JSON reports, read as they come."""

    def __init__(self, run_id: str, port: int, secret_file: Path, duration: float) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, str(SCRIPT), "--run-id", run_id, "--id", str(EXT), "--x0", "188", "0",
             "--connect", zsession.loopback(port), "--secret-file", str(secret_file), "--duration", str(duration),
             "--report-s", "0.25"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env={**os.environ, "PYTHONPATH": ""})
        self.reports: list[dict[str, Any]] = []
        self.synced = threading.Event()  #: its inbox has begun: the run is under way
        self.seconds: dict[float, threading.Event] = {}
        self._reader = threading.Thread(target=self._read, args=(self.proc.stdout,), daemon=True)
        self._reader.start()

    def at(self, t: float) -> threading.Event:
        """Set once the script reports a run time of ``t`` (s) or more."""
        return self.seconds.setdefault(t, threading.Event())

    def _read(self, out: IO[bytes]) -> None:
        for line in out:
            r = json.loads(line)
            self.reports.append(r)
            if r["synced"]:
                self.synced.set()
                for t, ev in list(self.seconds.items()):
                    if r["t"] >= t:
                        ev.set()

    def close(self) -> str:
        if self.proc.poll() is None:
            self.proc.kill()
        _, err = self.proc.communicate(timeout=10)
        self._reader.join(timeout=5)
        return err.decode(errors="replace")


def _cfg(duration: float, *extra: str) -> dict[str, Any]:
    return config.resolve({}, [f"sim.duration={duration}", f"scenario.external=[{EXT}]",
                               'radio.preset="wifi-adhoc"', *extra])


def _secret(tmp: Path) -> tuple[bytes, Path]:
    s = auth.new_secret()
    return s, auth.write_secret_file(tmp / "run.secret", s)


def _forge(port: int, run_id: str, synced: threading.Event) -> None:
    """Once the run is under way: beacons on the external agent's key under another
    secret, and garbage; every session closed."""
    if not synced.wait(30):
        return
    key = beacon_key(zsession.Keys(run_id), EXT)
    other = auth.RunAuth(auth.new_secret(), run_id).channel("ext-beacon", key)
    row = (EXT, 0, 0, 0.0, 500.0, 500.0, 0.0, 0.0, 500.0, 500.0)
    with zsession.open_session(zsession.SessionSpec(mode="client", connect=(zsession.loopback(port),))) as z:
        pub = z.declare_publisher(key)
        for k in range(20):
            pub.put(other.seal(wire.encode_beacon((*row[:1], 1000 + k, *row[2:]), wire.run_hash(run_id))))
            pub.put(b"garbage" * k)
        pub.undeclare()


def _run(tmp: Path, cfg: dict[str, Any], duration: float, run_id: str, kill_at: float | None = None
         ) -> tuple[Any, Script, str]:
    secret, path = _secret(tmp)
    port = zsession.free_port()
    script = Script(run_id, port, path, duration + 2)
    forger = threading.Thread(target=_forge, args=(port, run_id, script.synced), daemon=True)
    killer = None
    if kill_at is not None:
        def kill() -> None:
            if script.at(kill_at).wait(duration + 30):
                script.proc.kill()
        killer = threading.Thread(target=kill, daemon=True)
    try:
        forger.start()
        if killer is not None:
            killer.start()
        with Deployment(cfg, 3, log_dir=tmp / "logs", run_id=run_id, realtime=1.0, secret=secret, port=port) as d:
            res = d.run()
    finally:
        forger.join(timeout=30)
        err = script.close()
    return res, script, err


def test_an_external_agent_beside_nine_simulated_ones(tmp_path: Path) -> None:
    """10 s real time: the external agent's links are born at both ends, its seeker moves
    its estimates towards r*, its beacons go through the radio and its inbox comes back,
    the forged beacons are dropped and counted, the packet balance holds."""
    res, script, err = _run(tmp_path, _cfg(10.0), 10.0, "hil-ten")
    s = res.summary
    assert s["complete"] and s["deploy"]["lost_agents"] == [], s["deploy"]["lost_agents"]
    ext = s["deploy"]["external"][str(EXT)]
    assert ext["beacons"] > 1000 and ext["sent"] > 1000 and ext["inbox_records"] > 1000, ext
    assert ext["dropped"].get("mac", 0) == 40, ext  # 20 forged, 20 garbage (too short or not tagged)
    assert s["packets"]["foreign_by_reason"].get("mac", 0) >= 40
    pk = s["packets"]
    assert pk["sent"] == pk["delivered"] + pk["lost"] + pk["rejected"] + pk["in_flight"]
    ts = res.timeseries
    heard = set(ts["link_i"][ts["link_j"] == EXT].tolist())  # simulated agents with a link to it
    assert {5, 6, 7, 8} <= heard, heard
    pos = ts["positions"][:, EXT]  # recorded from its own beacons
    assert np.isfinite(pos).all() and np.linalg.norm(pos[-1] - [188.0, 0.0]) > 1.0
    # where its own last report puts it: within 2 m and one report interval's motion (its reports
    # are 0.5 s apart, so the run's last sample may come up to one interval after the last report)
    x1, x0 = (np.asarray(r["x"]) for r in (script.reports[-1], script.reports[-2]))
    assert np.linalg.norm(pos[-1] - x1) <= 2.0 + np.linalg.norm(x1 - x0), (pos[-1], script.reports[-2:])
    # its own view: links born, and each estimate of its two close neighbours (born at 37 and
    # 38 m) at least halfway to r* (the model J the paper simulates: no noise in the seeker)
    last = [r for r in script.reports if r["links"] > 0][-1]
    assert last["born"] >= 4, last
    for j in ("5", "6"):
        first, now = last["r_hat_first"][j], last["r_hat"][j]
        assert abs(now - R_STAR) < 0.5 * abs(first - R_STAR), (j, first, now)
    assert script.reports[-1]["inbox_bad"] == 0, err


def test_a_silent_external_agent_is_a_crash(tmp_path: Path) -> None:
    """The script killed 3 s into the run: its process is lost within deploy.timeout_s
    (plus a window and the coordinator's look), the others go on to the end, the
    simulated agents' links to it die."""
    cfg = _cfg(8.0, "deploy.timeout_s=2", 'deploy.on_agent_loss="continue"')
    res, script, _ = _run(tmp_path, cfg, 8.0, "hil-kill", kill_at=3.0)
    s = res.summary
    lost = s["deploy"]["lost_agents"]
    assert [x["proc"] for x in lost] == [EXT], lost
    # its process fails saying why (the coordinator may see its liveliness token go first)
    log = (tmp_path / "logs" / f"proc-{EXT}.log").read_text()
    assert "external agent 9: no valid beacon" in log and "handled as a crash" in log, log
    assert "external agent 9" in lost[0]["reason"] or "liveliness token" in lost[0]["reason"], lost
    killed = script.reports[-1]["t"]  # its last report, at most 0.25 s before the kill
    assert 3.0 <= killed and lost[0]["sim_time_s"] - killed <= 2.0 + 1.0, (killed, lost)
    assert s["sim_time_s"] == pytest.approx(8.0)
    ts = res.timeseries
    late = ts["t"][ts["link_sample"][ts["link_j"] == EXT]]
    assert late.max() < lost[0]["sim_time_s"], "links to the silent agent die"


def test_bad_external_configurations_name_the_key() -> None:
    with pytest.raises(ConfigError, match=r"scenario\.external = \[10\]: ids must be agents"):
        config.resolve({}, ["scenario.external=[10]"])
    with pytest.raises(ConfigError, match=r"scenario\.external must not repeat"):
        config.resolve({}, ["scenario.external=[3, 3]"])
    with pytest.raises(ConfigError, match=r"scenario\.external = \[9\]: agent\(s\) \[9\] have faults"):
        config.resolve({"faults": [{"kind": "crash", "agent": 9, "start": 1.0}]}, ["scenario.external=[9]"])
    cfg = _cfg(1.0)
    spec = zsession.SessionSpec(mode="router", listen=(zsession.loopback(zsession.free_port()),))
    for rt in (None, 0.5):
        with pytest.raises(ConfigError, match=r"scenario\.external = \[9\]: .*needs --realtime"):
            Coordinator(cfg, "hil-bad", spec, realtime=rt)
    with pytest.raises(ConfigError, match=r"scenario\.external = \[9\]: .*cosim deploy --realtime"):
        Simulation(cfg)


def test_cosim_run_and_deploy_refuse_external_agents_without_real_time(tmp_path: Path) -> None:
    for cmd in (["run"], ["deploy", "-P", "3"]):
        p = subprocess.run([sys.executable, "-m", "cosim", *cmd, "--set", "scenario.external=[9]", "--set",
                            "sim.duration=0.1", "--quiet", "--no-figures", "--out", str(tmp_path / cmd[0])],
                           capture_output=True, text=True, timeout=120)
        assert p.returncode == 2 and "scenario.external" in p.stderr, p.stderr
