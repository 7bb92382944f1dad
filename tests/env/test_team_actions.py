"""The environment's actions as the team's hook (``Simulation(team_override=...)``: one
compiled call for all the members after their ticks) are what they are as every agent's
own override (``Simulation(override=...)``: the environment before the team hook, each
agent on its own SimPy processes), bit for bit: random actions changed at every tick, J
from packets with loss, a crash with a restart (the restarted agent leaves the team) and a
spoofer (never a member)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from cosim import config, testing
from cosim.model.tick import Own
from tests.env.conftest import SKIP

pytestmark = SKIP

FAULTS = {"faults": [{"kind": "crash", "agent": 4, "start": 0.05, "restart": 0.1},
                     {"kind": "spoof", "agent": 8, "as_agent": 9, "position": [200.0, 0.0], "start": 0.03}]}
SETS = ["sim.duration=0.15", 'esc.j_source="packets"', "radio.extra_loss=0.1"]


def _pair(mode: str, limit: float) -> tuple[Any, Any]:
    """The same configuration with the same Actions as each kind of hook."""
    from cosim.config import build
    from cosim.env.actions import Actions
    from cosim.sim.kernel import Simulation

    out = []
    for kind in ("team_override", "override"):
        cfg = config.resolve(dict(FAULTS), SETS)
        acts = Actions(mode, 10, limit, build.agent(cfg).control)
        out.append((Simulation(cfg, **{kind: acts}), acts))
    return out[0], out[1]


@pytest.mark.parametrize(("mode", "limit"), [("velocity", 20.0), ("rhat_bias", 10.0)])
def test_the_team_hook_is_the_override_agent_by_agent(mode: str, limit: float) -> None:
    (team, a), (alone, b) = _pair(mode, limit)
    assert {x.id for x in team.agents if x.team is not None} == set(range(10)) - {8}
    assert not any(x.team is not None for x in alone.agents)
    rng = np.random.default_rng(5)
    for tick in range(1, team.total_ticks + 1):
        v = rng.uniform(-limit, limit, a.value.shape)
        v[rng.random(10) < 0.3] = 0.0  # some agents without an offset (rhat_bias: the paper's law, untouched)
        a.value[:] = v
        b.value[:] = v
        team.advance(tick)
        alone.advance(tick)
        assert np.array_equal(team.state, alone.state), f"tick {tick}"
    assert {x.id for x in team.agents if x.team is not None} == set(range(10)) - {4, 8}  # 4 left at its crash
    c = testing.compare(team.result(), alone.result())
    assert c.identical, str(c)
    moved = team.state[:, Own.UX:Own.UY + 1]
    if mode == "velocity":  # the commands held are the last actions, the crashed agent's aside
        up = np.array([x.alive for x in team.agents])
        assert np.array_equal(moved[up], a.value[up])


def test_the_offset_is_on_the_links_the_seeker_runs_on_only() -> None:
    """With J from packets the paper's range rule seeks on the Gabriel graph of its links
    (``neighbours.seek``): a link not sought is commanded at its spacing, so an offset on
    r_hat does not reach it; it still counts in the gain mu / (1 + |N_i|). Before the fix the
    offset pushed along every link."""
    from cosim.config import build
    from cosim.env.actions import Actions
    from cosim.model import control
    from cosim.sim.kernel import Simulation

    cfg = config.resolve({}, ["sim.duration=0.3", 'esc.j_source="packets"'])
    assert cfg["neighbours"]["seek"] == "gabriel"
    law = build.agent(cfg).control
    seen: list[tuple[np.ndarray, np.ndarray]] = []

    class Recorded(Actions):
        def team(self, team: Any, rows: Any, tick: int) -> None:
            before = team.G[:, Own.UX:Own.UY + 1].copy()
            super().team(team, rows, tick)
            seen.append((before, team.G[:, Own.UX:Own.UY + 1].copy()))

    acts = Recorded("rhat_bias", 10, 10.0, law)
    acts.value[:, 0] = 4.0
    sim = Simulation(cfg, team_override=acts)
    unsought = 0
    try:
        for tick in range(1, sim.total_ticks + 1):
            sim.advance(tick)
            before, after = seen[-1]
            for k, agent in enumerate(sim.agents):
                h = agent.heard()
                unsought += int((h.link & ~h.sought).sum())
                want = control.offset_velocity(agent.position, h.used[h.sought], 4.0, law, int(h.link.sum()))
                assert np.allclose(after[k] - before[k], want, rtol=1e-9, atol=1e-9), f"tick {tick}, agent {k}"
    finally:
        sim.close()
    assert unsought > 0  # the paper's team has links the seeker does not run on
