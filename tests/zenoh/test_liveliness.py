"""An agent process killed in the middle of a deployment: go on, or stop cleanly."""

from __future__ import annotations

import json
import os
import queue
import signal
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cosim import config
from cosim.deploy import protocol as P
from cosim.deploy.launch import Deployment
from cosim.net import auth, zsession
from cosim.outputs.run_folder import load_timeseries, write_run
from tests.zenoh import procs


class Killer:
    """Kills one agent process (SIGKILL) once its status says it reached ``tick``."""

    def __init__(self, dep: Deployment, victim: int, tick: int) -> None:
        self.dep, self.victim, self.tick = dep, victim, tick
        self.q: queue.SimpleQueue[zsession.Item] = queue.SimpleQueue()
        self.killed_at: float | None = None
        self.session = zsession.open_session(zsession.SessionSpec(mode="client", connect=(dep.endpoint,)))
        keys = zsession.Keys(dep.run_id)
        self.sub = self.session.declare_subscriber(keys.status(victim), zsession.queue_handler(self.q, "st"))
        self.ch = auth.RunAuth(dep.secret, dep.run_id).channel("status", keys.status(victim))
        self.thread = threading.Thread(target=self._watch, daemon=True)

    def _watch(self) -> None:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            try:
                _, _, payload, _ = self.q.get(timeout=1)
            except queue.Empty:
                continue
            msg = P.open_msg(self.ch, payload, ("status",))
            if msg is not None and msg["tick"] >= self.tick:
                os.kill(self.dep.children[self.victim].pid, signal.SIGKILL)
                self.killed_at = time.monotonic()
                return

    def close(self) -> None:
        self.sub.undeclare()
        self.session.close()


def _deploy_and_kill(tmp_path: Path, on_loss: str) -> tuple[Any, Killer, float, list[int]]:
    cfg = config.resolve({}, ["sim.duration=1.0", f'deploy.on_agent_loss="{on_loss}"', "deploy.timeout_s=5"])
    dep = Deployment(cfg, 3, log_dir=tmp_path / "logs")
    with dep:
        victim = dep.assignment[1][0]
        killer = Killer(dep, victim, tick=300)
        killer.thread.start()
        try:
            res = dep.run()
        finally:
            killer.close()
        ended = time.monotonic()
    assert killer.killed_at is not None
    assert res.summary["deploy"]["exit_codes"][str(victim)] == -signal.SIGKILL
    return res, killer, ended, dep.assignment[1]


@pytest.mark.parametrize("on_loss", ["continue", "stop"])
def test_killed_agent_process(tmp_path: Path, on_loss: str) -> None:
    res, killer, ended, lost_agents = _deploy_and_kill(tmp_path, on_loss)
    s = res.summary
    lost = s["deploy"]["lost_agents"]
    assert [x["proc"] for x in lost] == [lost_agents[0]]
    assert lost[0]["agents"] == lost_agents and "liveliness" in lost[0]["reason"]
    assert 0.3 <= lost[0]["sim_time_s"] < 1.0 and lost[0]["wall_time_s"] > 0
    out = write_run(tmp_path / "out", res, figures=False)
    saved = json.loads((out / "summary.json").read_text())
    ts = load_timeseries(out / "timeseries.npz")
    survivors = [a for a in range(10) if a not in lost_agents]
    assert np.isfinite(ts["positions"][:, survivors]).all()
    assert np.isnan(ts["positions"][:, lost_agents]).all()  # its recordings died with it
    if on_loss == "continue":
        assert saved["complete"] is True and saved["sim_time_s"] == pytest.approx(1.0)
        # the others carried on: their links to the lost agents timed out
        last = ts["link_sample"] == ts["t"].size - 1
        assert last.any() and not np.isin(ts["link_j"][last], lost_agents).any()
        assert saved["packets"]["sent"] > 0
    else:
        assert saved["complete"] is False
        assert lost[0]["sim_time_s"] <= saved["sim_time_s"] < 1.0
        assert ended - killer.killed_at < procs.slack(5.0)  # within deploy.timeout_s
        assert ts["t"][-1] == pytest.approx(saved["sim_time_s"])


#: deploy.timeout_s of the stopped-process test, s (small: the bounds are formulas of it)
TIMEOUT_S = 2.0


def test_a_stopped_agent_process_is_lost_within_the_bounds(tmp_path: Path) -> None:
    """SIGSTOP one of three agent processes of a ``cosim deploy``: it neither dies nor
    answers (its token stays, SIGTERM waits for a SIGCONT). The README's bounds, from the
    stop: the outputs within ``deploy.timeout_s + 3 s``, every process gone within
    ``deploy.timeout_s + 5 s``."""
    out = tmp_path / "out"

    def stop(_: Any, agents: dict[str, int]) -> None:
        assert sorted(agents) == ["0,1,2,3", "4,5,6", "7,8,9"], agents
        os.kill(agents["4,5,6"], signal.SIGSTOP)

    e = procs.act_on(["deploy", "-P", "3", "--set", "sim.duration=60", "--set", f"deploy.timeout_s={TIMEOUT_S}",
                      "--out", str(out), "--quiet", "--no-figures"], out, tmp_path / "deploy.log", stop)
    assert e.code == 1, e.log  # incomplete for a reason inside the run
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and "partial" not in s, s
    lost = s["deploy"]["lost_agents"]
    assert [x["proc"] for x in lost] == [4] and "deploy.timeout_s" in lost[0]["reason"], lost
    assert 0.3 <= s["sim_time_s"] < 60
    assert TIMEOUT_S - 0.5 <= e.written(out) <= TIMEOUT_S + procs.slack(3.0), e.written(out)
    assert e.ended - e.acted <= TIMEOUT_S + procs.slack(5.0), e.ended - e.acted
    assert e.left == [], e.left
