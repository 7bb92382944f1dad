"""The team engine (:mod:`cosim.sim.team`) gives the results of one SimPy process per
agent, bit for bit: each configuration below runs twice, once with the team running its
members and once with every agent on its own processes (no agent a member), and once
with the members' ticks shared among two threads."""

from __future__ import annotations

from typing import Any

import pytest

from cosim import config, testing
from cosim.sim.agent import Agent
from cosim.sim.kernel import Result, Simulation

CRASH = {"faults": [{"kind": "crash", "agent": 4, "start": 0.1, "restart": 0.2},
                    {"kind": "crash", "agent": 0, "start": 0.0},  # at once (the tick after the first)
                    {"kind": "spoof", "agent": 8, "as_agent": 9, "position": [200.0, 0.0], "start": 0.05}]}

CASES: dict[str, tuple[dict[str, Any], list[str]]] = {
    "paper_packets": ({}, ["sim.duration=0.4", 'esc.j_source="packets"']),
    "random_phase_100hz": ({}, ["sim.duration=0.4", 'esc.j_source="packets"', 'radio.beacon_phase="random"',
                                "radio.beacon_hz=100"]),
    "crash_and_spoof": (CRASH, ["sim.duration=0.3", 'esc.j_source="packets"']),
    "csma": ({}, ["sim.duration=0.2", 'radio.mac.preset="wifi-adhoc"', 'esc.j_source="packets"']),
    "grown_tables": ({}, ['scenario.name="grid"', "scenario.n=300", "sim.duration=0.03", 'esc.j_source="packets"']),
    "double_integrators": ({}, ["sim.duration=0.2", 'agent.dynamics="double"']),
}


def _run(name: str, sets: list[str] = ()) -> Result:  # type: ignore[assignment]
    table, base = CASES[name]
    sim = Simulation(config.resolve(dict(table), [*base, *sets]))
    try:
        return sim.run()
    finally:
        sim.close()


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_team_gives_the_results_of_one_process_per_agent(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    team = _run(name)
    threads = _run(name, ["sim.threads=2"])
    with monkeypatch.context() as m:
        m.setattr(Agent, "runs_plain", lambda self: False)  # no member: each agent its own processes
        alone = _run(name)
    assert testing.compare(team, alone).identical, testing.compare(team, alone)
    assert testing.compare(team, threads).identical, testing.compare(team, threads)


def test_the_team_runs_the_plain_agents_and_only_those() -> None:
    cfg = config.resolve(dict(CRASH), [*CASES["crash_and_spoof"][1], "sim.duration=0.01"])
    sim = Simulation(cfg)
    members = {a.id for a in sim.agents if a.team is not None}
    assert members == set(range(10)) - {8}  # the spoofer's beacons are its own
    res = sim.run()
    assert {a.id for a in sim.agents if a.team is not None} == members - {0}  # crashed at tick 0: gone for good
    assert testing.compare(res, _run("crash_and_spoof", ["sim.duration=0.01"])).identical
