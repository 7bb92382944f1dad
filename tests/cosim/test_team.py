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


#: the velocities (m/s) :class:`_Hold` holds agents 1, 4 and 8 at
HELD = {1: (3.0, -1.0), 4: (-2.0, 2.5), 8: (0.5, 4.0)}


class _Hold:
    """A policy's hook that holds agents 1, 4 and 8 at velocities of their own (m/s), every
    other agent left to its law: as a team hook (its rows at once) and as an override."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, int]] = []

    def team(self, team: Any, rows: Any, tick: int) -> None:
        self.calls.append(("team", tick))
        for k in rows.tolist():
            if int(team.ids[k]) in HELD:
                team.G[k, 2:4] = HELD[int(team.ids[k])]

    def __call__(self, agent: Agent, tick: int) -> None:
        self.calls.append(("agent", agent.id))
        if agent.id in HELD:
            agent.velocity[:] = HELD[agent.id]


def test_a_team_override_is_the_override_agent_by_agent() -> None:
    """Simulation(team_override=h) gives what Simulation(override=h) gives, bit for bit,
    when h does the same to the team's rows as to each agent: the members keep their
    compiled ticks (the hook acts on their rows once a tick), the spoofer (agent 8, not a
    member) and agent 4 after its crash and restart (it leaves the team) get it one by one."""
    cfg = config.resolve(dict(CRASH), CASES["crash_and_spoof"][1])
    team, alone = _Hold(), _Hold()
    sim = Simulation(cfg, team_override=team)
    assert {a.id for a in sim.agents if a.team is not None} == set(range(10)) - {8}
    a = sim.run()
    b = Simulation(config.resolve(dict(CRASH), CASES["crash_and_spoof"][1]), override=alone).run()
    assert testing.compare(a, b).identical, testing.compare(a, b)
    assert testing.compare(a, _run("crash_and_spoof")).summary  # the hook did act
    ticks = sim.total_ticks
    assert [c for c in team.calls if c[0] == "team"] == [("team", t) for t in range(ticks)]
    own = [c[1] for c in team.calls if c[0] == "agent"]  # the spoofer every tick, agent 4 once restarted
    assert own.count(8) == ticks and own.count(4) == ticks - 200 and set(own) == {4, 8}
    with pytest.raises(ValueError, match="not both"):
        Simulation(cfg, override=alone, team_override=team)
