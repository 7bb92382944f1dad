"""A user-written controller runs the same in a deployment as in process: every agent
process imports it by the name the configuration carries."""

from __future__ import annotations

import os
import textwrap
import uuid
from pathlib import Path

import numpy as np
import pytest

from cosim import config
from cosim.deploy.launch import deploy
from tests.zenoh.zhelpers import assert_identical, run_closed

LAW = """
import math

class Damped:
    '''Eq. (10) with each link's pull cut to `cap` m (plain Python).'''
    def __init__(self, mu=50.0, cap=5.0):
        self.mu, self.cap = mu, cap
    def command(self, obs):
        ux = uy = 0.0
        links = obs.links
        for row in links:
            dx, dy = row[6] - obs.own[0], row[7] - obs.own[1]
            r = max(math.sqrt(dx * dx + dy * dy), 1e-9)
            pull = min(max(r - row[13], -self.cap), self.cap)
            ux += pull * dx / r
            uy += pull * dy / r
        g = self.mu / (1.0 + links.shape[0])
        return g * ux, g * uy


class Boom:
    def command(self, obs):
        if obs.t >= 0.05 and obs.agent == 7:
            raise ZeroDivisionError("my law divided by zero")
        return 0.0, 0.0
"""


def test_a_user_controller_in_two_processes_equals_in_process(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    name = f"law_{uuid.uuid4().hex[:8]}"
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(LAW))
    monkeypatch.syspath_prepend(str(tmp_path))  # this process (the coordinator, the in-process run)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    cfg = config.resolve({}, ["sim.duration=0.3", f'agent.controller="{name}:Damped"',
                              "agent.controller_params={cap=2.0}", 'agent.dynamics="double"'])
    b = deploy(cfg, 2, log_dir=tmp_path / "logs")
    assert b.summary["complete"] and b.summary["deploy"]["processes"] == 2
    a = run_closed(cfg)
    assert_identical(a, b)
    plain = run_closed(config.resolve({}, ["sim.duration=0.3", 'agent.dynamics="double"']))
    assert not np.array_equal(a.timeseries["positions"], plain.timeseries["positions"])  # the user's law ran


def test_a_user_controller_failing_in_one_process_stops_every_process_at_once(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Agent 7's controller raises at t = 0.05 s in process 1 of 2: its window's batch
    tells the other process to stop there too, so nobody waits for a batch that will not
    come (no process is lost), and the merged summary says which component of which
    agent failed, with ``complete: false``."""
    name = f"law_{uuid.uuid4().hex[:8]}"
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(LAW))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    cfg = config.resolve({}, ["sim.duration=1.0", f'agent.controller="{name}:Boom"', "deploy.timeout_s=60"])
    b = deploy(cfg, 2, log_dir=tmp_path / "logs")
    s = b.summary
    assert s["complete"] is False and s["deploy"]["lost_agents"] == []
    assert s["error"] == (f"agent.controller '{name}:Boom' of agent 7 failed at t = 0.05 s: "
                          "ZeroDivisionError: my law divided by zero")
    assert s["sim_time_s"] < 0.1  # both processes stopped at the failure's window, not at the horizon

