"""The environment's observations, rewards and infos, made for every agent at once by
compiled calls (:func:`cosim.env.observe.observations`, :func:`cosim.env.observe.team_j`),
are what the agents' own tables and :func:`cosim.env.observe.state` (the team's link table,
agent by agent, in numpy) give, to the bit."""

from __future__ import annotations

from typing import Any

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.env.conftest import SKIP

pytestmark = SKIP

FAULTS = {"faults": [{"kind": "crash", "agent": 2, "start": 0.01, "restart": 0.03},
                     {"kind": "clock_offset", "agent": 6, "offset_ms": 4.0, "start": 0.0}]}
SETS = ["sim.duration=0.05", 'esc.j_source="packets"', "radio.extra_loss=0.2"]


def expected_observation(sim: Any, k: int) -> np.ndarray:
    """Agent ``k``'s observation from its own tables (Agent.heard), in float64 numpy, rounded once."""
    a = sim.agents[k]
    out = np.zeros(2 + 6 * (sim.n - 1))
    out[:2] = a.position + sim.dt * a.velocity
    h = a.heard()
    t = int(sim.env.now) * sim.dt
    heard = a.S[: h.sender.size, 1] > 0
    for q, j in enumerate(h.sender.tolist()):
        if not heard[q]:
            continue
        r = 2 + 6 * (j if j < k else j - 1)
        out[r:r + 6] = [1.0, h.position[q, 0], h.position[q, 1], t - h.t_send[q], h.outage_est[q], float(h.link[q])]
    return out.astype(np.float32)


def test_observations_rewards_and_infos_are_the_tables_to_the_bit() -> None:
    from cosim import env
    from cosim.env import observe

    e = env.parallel_env(dict(FAULTS), sets=SETS, action="velocity", ticks_per_step=3)
    rng = np.random.default_rng(2)
    obs, infos = e.reset(seed=4)
    rewards: dict[str, float] | None = None
    seen_links = False
    while True:
        assert e.sim is not None
        for k, a in enumerate(e.possible_agents):
            assert obs[a].dtype == np.float32
            assert np.array_equal(obs[a], expected_observation(e.sim, k)), (int(e.sim.env.now), a)
        st = observe.state(e.sim, e.possible_agents)
        own = np.bincount(st.links[:, 0].astype(np.int64), minlength=10)
        for k, a in enumerate(e.possible_agents):
            assert infos[a] == {"t": st.t, "team_j": st.team_j, "links": int(own[k]), "alive": bool(st.alive[k])}
            assert type(infos[a]["team_j"]) is float and type(infos[a]["links"]) is int
        if rewards is not None:
            assert rewards == dict.fromkeys(e.possible_agents, st.team_j)
        seen_links |= st.links.shape[0] > 0
        if not e.agents:
            break
        obs, rewards, _, _, infos = e.step({a: rng.uniform(-20, 20, 2).astype(np.float32) for a in e.agents})
    assert seen_links


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False), max_size=700))
def test_the_team_j_mean_adds_as_numpy_does(values: list[float]) -> None:
    """The compiled mean of the links' J adds its terms in numpy's order (pairwise), so
    that team_j is ``np.mean`` to the bit, at any number of links."""
    from cosim.env.observe import _pairwise

    a = np.array(values, dtype=np.float64)
    assert 0.0 + _pairwise(a, 0, a.size) == a.sum()


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(allow_nan=True, allow_infinity=True), st.floats(allow_nan=True, allow_infinity=True)),
                min_size=1, max_size=12))
def test_actions_are_clipped_as_numpy_clips(rows: list[tuple[float, float]]) -> None:
    """The compiled check and clip of a step's actions: numpy's clip, signed zeros
    included, when every entry is finite; nothing taken otherwise."""
    from cosim.env.actions import clip_finite

    block = np.array(rows, dtype=np.float64)
    value = np.full(block.shape, 7.0)
    ok = clip_finite(block, 20.0, value)
    assert ok == bool(np.isfinite(block).all())
    want = np.clip(block, -20.0, 20.0) if ok else np.full(block.shape, 7.0)
    assert np.array_equal(value, want) and np.array_equal(np.signbit(value), np.signbit(want))
