"""The tutorial's user seeker and estimator (cosim/docs/agents.md) run the same in a
two-process deployment as in process: every agent process imports them by name."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from cosim import config
from cosim.deploy.launch import deploy
from tests.zenoh.zhelpers import assert_identical, run_closed

TUTORIAL = Path(__file__).resolve().parents[2] / "experiments" / "agents"


def test_the_tutorials_seeker_and_estimator_in_two_processes_equal_in_process(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(TUTORIAL))  # this process (the coordinator, the in-process run)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(TUTORIAL), os.environ.get("PYTHONPATH", "")]))
    cfg = config.resolve({}, ["sim.duration=0.3", 'esc.variant="newton_seeker:Newton"', "esc.params={k=2.0}",
                              'esc.j_source="packets"', 'estimator.kind="kalman_outage:Kalman"',
                              "estimator.params={q=0.05}"])  # every agent process builds them with these
    b = deploy(cfg, 2, log_dir=tmp_path / "logs")
    assert b.summary["complete"] and b.summary["deploy"]["processes"] == 2
    a = run_closed(cfg)
    assert a.summary["links_born"] > 0
    assert_identical(a, b)
