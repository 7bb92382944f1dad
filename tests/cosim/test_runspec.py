"""The typed run specification (:mod:`cosim.config.runspec`): built once from the
resolved table, frozen, its time grid the one place ticks come from."""

from __future__ import annotations

import dataclasses

import pytest

from cosim import config
from cosim.config import build


def test_spec_of_the_defaults() -> None:
    s = config.spec(config.resolve({}, ["sim.duration=0.7", "radio.beacon_hz=100", "deploy.timeout_s=3"]))
    assert (s.seed, s.team.n, s.team.external) == (1, 10, ())
    assert (s.time.dt, s.time.total_ticks, s.time.sample_ticks, s.time.beacon_ticks) == (1e-3, 700, 10, 10)
    assert s.execution.transport == "inproc"
    assert (s.deploy.silence_s, s.deploy.process_wait_s) == (3.0, 11.0)  # T and 2T + 5


def test_spec_is_frozen_and_owns_its_table() -> None:
    cfg = config.resolve({})
    s = config.spec(cfg)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.seed = 2  # type: ignore[misc]
    cfg["run"]["seed"] = 2
    assert s.seed == 1 and s.table["run"]["seed"] == 1  # a copy, taken when the spec was built
    assert config.spec(s) is s


def test_time_grid_ticks_are_the_builders() -> None:
    cfg = config.resolve({}, ["sim.duration=2", "sim.dt=0.01", "esc.a=0", "sim.sample_interval=0.01", "radio.beacon_hz=100"])
    g = config.spec(cfg).time
    for t in (0.0, 0.01, 0.29, 0.3, 0.7, 1.1, 1.999):
        assert g.ticks(t) == build.ticks(cfg, t)
    assert g.first_tick(0.29) == 29 and g.ticks_in(0.29) == 29  # 28.999999999999996 ticks: on tick 29


def test_the_deployment_timeouts_are_named() -> None:
    """``deploy.timeout_s`` T bounds the coordinator's patience with a silent process; the
    processes are told to wait 2T + 5 s (the coordinator's own timeout first)."""
    from cosim.deploy.coordinator import Coordinator
    from cosim.deploy.coordinator.join import start_msg
    from cosim.net import zsession

    cfg = config.resolve({}, ["sim.duration=0.1", "deploy.timeout_s=3"])
    c = Coordinator(cfg, "spec-timeouts", zsession.SessionSpec(mode="router", listen=(zsession.loopback(1),)),
                    secret=b"s" * 32)
    assert c.timeout_s == c.runspec.deploy.silence_s == 3.0
    assert start_msg(c.plan, c.roster)["timeout_s"] == c.runspec.deploy.process_wait_s == 2 * 3.0 + 5.0


def test_a_spec_is_built_once_and_passed_on() -> None:
    from cosim.sim.kernel import Simulation

    s = config.spec(config.resolve({}, ["sim.duration=0.01"]))
    sim = Simulation(s)
    assert sim.spec is s and sim.cfg is s.table
    again = config.runspec.replaced(s, {"run.seed": 7})
    assert (again.seed, s.seed, again.time) == (7, 1, s.time) and again.table is not s.table
