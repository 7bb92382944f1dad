"""The environment's contract: observations, actions, rewards, seeds, and clear errors for
bad arguments and bad actions."""

from __future__ import annotations

import json
import warnings
from typing import Any

import numpy as np
import pytest

from tests.env.conftest import RANDOM, SHORT, SKIP
from tests.radios.experiment_module import load

pytestmark = SKIP


def zeros(e: Any) -> dict[str, np.ndarray]:
    return {a: np.zeros(e.action_space(a).shape, dtype=np.float32) for a in e.agents}


def test_observation_is_what_the_agent_heard() -> None:
    from cosim import env

    e = env.parallel_env(sets=SHORT, action="rhat_bias", ticks_per_step=20)
    obs, _ = e.reset(seed=1)
    o = env.unpack(obs["agent_3"], 10)
    assert not o["heard"].any() and np.array_equal(o["own"], [25.0, -25.0])  # nothing heard before the first tick
    obs, *_ = e.step(zeros(e))
    assert e.sim is not None
    o = env.unpack(obs["agent_3"], 10)
    assert o["heard"].all()  # every other agent is within the radio's cutoff, 1 kHz beacons
    others = np.array([j for j in range(10) if j != 3])
    assert np.all((o["age"] > 0) & (o["age"] <= 0.02 + 1e-9))  # sent at or after tick 0, seen by tick 19
    fresh = o["age"] <= 0.005  # the agents move well under 20 m/s: a recent report is near the truth
    assert fresh.sum() >= 5
    true = e.sim.state[others, 0:2]
    assert np.allclose(np.c_[o["x"], o["y"]][fresh], true[fresh], atol=0.1)
    h = e.sim.agents[3].heard()  # the same, by id: the rows are the other agents in id order
    for k, j in enumerate(h.sender.tolist()):
        row = int(np.flatnonzero(others == j)[0])
        assert o["age"][row] == pytest.approx(0.02 - h.t_send[k], abs=1e-6)
        assert o["outage_est"][row] == pytest.approx(h.outage_est[k], abs=1e-6)
        assert o["link"][row] == h.link[k]
    assert 0 < o["link"].sum() < 9
    assert e.observation_space("agent_3").contains(obs["agent_3"])


def test_global_state_is_the_truth() -> None:
    """state(): one float32 vector in state_space, the true positions (each agent's own
    position in its observation), the velocity commands, alive flags and the links."""
    from cosim import env

    e = env.parallel_env({"faults": [{"kind": "crash", "agent": 2, "start": 0.01}]}, sets=SHORT, ticks_per_step=20)
    with pytest.raises(env.EnvError, match="reset"):
        e.state()
    e.reset(seed=1)
    s0 = e.state()
    v = {a: np.array([4.0, -2.0 + i], dtype=np.float32) for i, a in enumerate(e.agents)}
    obs, *_ = e.step(v)
    s = e.state()
    assert s.dtype == np.float32 and s.shape == e.state_space.shape == (1 + 5 * 10 + 5 * 90,)
    assert e.state_space.contains(s0) and e.state_space.contains(s)
    u, u0 = env.unpack_state(s, 10), env.unpack_state(s0, 10)
    assert u["t"] == pytest.approx(0.02) and u0["t"] == 0.0
    xy = np.c_[u["x"], u["y"]]
    assert e.sim is not None
    assert np.allclose(xy, [a.position + e.sim.dt * a.velocity for a in e.sim.agents], atol=1e-4)
    for k, a in enumerate(e.possible_agents):  # an agent's own position is the true one
        assert np.allclose(obs[a][:2], xy[k], atol=1e-4)
    moved = np.c_[u["x"] - u0["x"], u["y"] - u0["y"]]
    held = np.array([v[a] for a in e.possible_agents])
    up = np.arange(10) != 2  # agent 2 crashed at 10 ms and stopped
    assert np.allclose(moved[up], 0.02 * held[up], atol=1e-4)
    assert np.allclose(np.c_[u["vx"], u["vy"]][up], held[up])
    assert u["alive"].tolist() == up.tolist() and u0["alive"].all()
    d = xy[None, :, :] - xy[:, None, :]
    assert np.allclose(u["spacing"], np.hypot(d[..., 0], d[..., 1]), atol=1e-3)
    assert np.all((u["outage_true"] > 0) == ~np.eye(10, dtype=bool))
    rows = e.sim.agents[0].links()  # agent 0's links: neighbour, r_hat, estimated outage
    assert u["link"][0].sum() == rows.shape[0] > 0
    for j, r_hat, est in rows.tolist():
        assert u["link"][0, int(j)] and u["r_hat"][0, int(j)] == pytest.approx(r_hat, rel=1e-6)
        assert u["outage_est"][0, int(j)] == pytest.approx(est, rel=1e-5, abs=1e-7)
    assert u["r_hat"][~u["link"]].max() == 0.0 == u["outage_est"][~u["link"]].max()  # no link: zeros
    assert u["link"].sum() == sum(a.links().shape[0] for a in e.sim.agents)


def test_state_is_pettingzoos() -> None:
    """PettingZoo's own state_test, on the AEC and the parallel form."""
    from pettingzoo.test import state_test

    from cosim import env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", "Environment's (minimum|maximum) state space value is")  # positions
        state_test(env.env(sets=SHORT, ticks_per_step=5), env.parallel_env(sets=SHORT, ticks_per_step=5))


def test_velocity_is_held_for_the_step() -> None:
    from cosim import env

    e = env.parallel_env(sets=SHORT, action="velocity", ticks_per_step=25)
    obs0, _ = e.reset(seed=1)
    v = {a: np.array([4.0, -2.0 + i], dtype=np.float32) for i, a in enumerate(e.agents)}
    obs1, *_ = e.step(v)
    for a in e.agents:  # 25 ticks of 1 ms
        assert np.allclose(obs1[a][:2] - obs0[a][:2], 0.025 * v[a], atol=1e-4)
    big, *_ = e.step({a: np.array([1e3, 0.0]) for a in e.agents})  # clipped to max_speed, 20 m/s
    assert np.allclose(big["agent_0"][:2] - obs1["agent_0"][:2], [0.5, 0.0], atol=1e-4)


def test_rhat_bias_moves_the_spacings() -> None:
    """With J from the model the seekers still find r*, so a bias b on the command moves the
    spacings by about b (the formation's compromise between links aside)."""
    from cosim import env
    from cosim.env.rollout import rollout

    med = {}
    for b in (0.0, 8.0):
        e = env.parallel_env(sets=["sim.duration=1.0"], action="rhat_bias", ticks_per_step=50)
        med[b] = rollout(e, lambda obs, b=b: {a: np.array([b]) for a in obs}, seed=1).result.summary["spacing_median"]
    assert 4.0 < med[8.0] - med[0.0] < 12.0


def test_default_reward_is_the_mean_j_of_the_live_links() -> None:
    from cosim import env
    from radios.channel import index_at

    seen: list[Any] = []

    def own_links(state: env.EnvState) -> dict[str, float]:
        seen.append(state)
        return {a: float((state.links[:, 0] == int(a.split("_")[1])).sum()) for a in state.agents}

    kw: dict[str, Any] = {"sets": SHORT, "action": "rhat_bias", "ticks_per_step": 10}
    e, f = env.parallel_env(**kw), env.parallel_env(**kw, reward_fn=own_links)
    e.reset(seed=2)
    f.reset(seed=2)
    for _ in range(3):
        _, rew, _, _, infos = e.step(zeros(e))
        _, rew_f, _, _, infos_f = f.step(zeros(f))
    st = seen[-1]
    ch = e.sim.params.channel if e.sim is not None else None
    assert ch is not None and st.links.shape[0] > 0
    j = [index_at(float(np.hypot(*(st.positions[int(i)] - st.positions[int(k)]))), ch.outage_coeff, ch.nu_p,
                  ch.r_min, ch.r_x, ch.nu_s, ch.j_scale) for i, k in st.links[:, :2]]
    assert len(set(rew.values())) == 1  # the team's, for every agent
    assert rew["agent_0"] == pytest.approx(float(np.mean(j)), rel=1e-12)
    assert rew_f == {a: float(infos_f[a]["links"]) for a in f.agents}
    assert infos == infos_f  # the reward function changes the rewards alone


def test_episode_length() -> None:
    """An episode is max_cycles steps (default 1000), or sim.duration if that is sooner; the
    paper's 30 s horizon is max_cycles=None, or 1000 steps of 30 ticks. The run is then the
    run of that horizon, as cosim run --set sim.duration gives it."""
    from cosim import env

    assert env.MAX_CYCLES == 1000
    assert env.parallel_env().cfg["sim"]["duration"] == 1.0  # 1000 steps of one 1 ms tick
    assert env.parallel_env(max_cycles=None).cfg["sim"]["duration"] == 30.0
    assert env.parallel_env(ticks_per_step=30).cfg["sim"]["duration"] == 30.0
    assert env.parallel_env(sets=SHORT, max_cycles=None).cfg["sim"]["duration"] == 0.05
    assert env.parallel_env(sets=SHORT).cfg["sim"]["duration"] == 0.05  # sim.duration is sooner
    e = env.parallel_env(sets=SHORT, ticks_per_step=7, max_cycles=3)
    e.reset(seed=1)
    trunc: dict[str, bool] = {}
    steps = 0
    while e.agents:
        *_, trunc, _ = e.step(zeros(e))
        steps += 1
    assert steps == 3 and all(trunc.values()) and e.sim is not None and e.sim.env.now == 21
    assert e.result().summary["complete"] and e.result().cfg["sim"]["duration"] == pytest.approx(0.021)


def test_max_cycles_is_pettingzoos() -> None:
    """PettingZoo's own max_cycles_test: max_cycles steps, in the parallel and the AEC form."""
    from pettingzoo.test import max_cycles_test

    from cosim import env

    max_cycles_test(env)


def test_reset_seeds() -> None:
    """reset(seed=s) is the run of seed s; later resets without a seed draw child seeds from
    it, the same ones every time; without any seed the configuration's run.seed."""
    from cosim import env

    e = env.parallel_env(sets=RANDOM, ticks_per_step=50)
    e.reset()
    assert e.sim is not None and e.sim.seed == 1
    e.reset(seed=np.int64(7))  # a numpy integer is a seed too
    assert e.sim.seed == 7
    e.reset()
    child = e.sim.seed
    f = env.parallel_env(sets=RANDOM, ticks_per_step=50)
    f.reset(seed=7)
    f.reset()
    assert f.sim is not None and f.sim.seed == child != 7
    e.reset()
    assert e.sim.seed not in (7, child)

    def final(seed: int) -> np.ndarray:
        e.reset(seed=seed)
        while e.agents:
            e.step(zeros(e))
        return e.result().timeseries["outage_est"]  # the agents stand still (zero velocity): the packets differ

    assert np.array_equal(final(7), final(7)) and not np.array_equal(final(7), final(8))


@pytest.mark.parametrize(("kwargs", "words"), [
    ({"action": "accel"}, ["action", "'accel'", "velocity", "rhat_bias"]),
    ({"ticks_per_step": 0}, ["ticks_per_step", "0"]),
    ({"ticks_per_step": 2.5}, ["ticks_per_step", "2.5"]),
    ({"max_speed": float("nan")}, ["max_speed", "nan"]),
    ({"max_bias": -1.0}, ["max_bias", "-1.0"]),
    ({"render_mode": "ansi"}, ["render_mode", "'ansi'", "human", "rgb_array"]),
    ({"reward_fn": 3}, ["reward_fn", "3"]),
    ({"max_cycles": 0}, ["max_cycles", "0"]),
    ({"max_cycles": 2.5}, ["max_cycles", "2.5"]),
])
def test_bad_arguments_name_the_field(kwargs: dict[str, Any], words: list[str]) -> None:
    from cosim import env

    with pytest.raises(env.EnvError) as err:
        env.parallel_env(sets=SHORT, **kwargs)
    assert all(w in str(err.value) for w in words), str(err.value)


def test_a_team_in_space_is_refused_in_one_line_naming_the_key() -> None:
    """The environment is planar (observations, state, velocity actions): a team in space is
    refused at construction, the vector environment's too, before any run."""
    from cosim import env

    table = {"scenario": {"name": "custom", "dimensions": 3, "positions": [[0.0, 0.0, 30.0], [40.0, 0.0, 35.0]]}}
    for make in (lambda: env.parallel_env(table, sets=SHORT), lambda: env.vector_env([table], sets=SHORT)):
        with pytest.raises(env.EnvError) as err:
            make()
        assert "scenario.dimensions" in str(err.value) and "\n" not in str(err.value)

def test_a_bad_configuration_key_is_a_config_error() -> None:
    from cosim import config, env

    with pytest.raises(config.ConfigError, match=r"sim\.dt"):
        env.parallel_env(sets=["sim.dt=-1"])
    with pytest.raises(config.ConfigError, match="nosuch"):
        env.parallel_env({"sim": {"nosuch": 1}})
    with pytest.raises(config.ConfigError, match="seed"):
        env.parallel_env(sets=SHORT).reset(seed=-1)


@pytest.mark.parametrize(("action", "bad", "words"), [
    ("velocity", np.zeros(3), ["actions['agent_4']", "shape", "(2,)", "(3,)"]),
    ("velocity", np.array([np.nan, 0.0]), ["actions['agent_4']", "finite", "nan"]),
    ("rhat_bias", np.array([np.inf]), ["actions['agent_4']", "finite", "inf"]),
    ("rhat_bias", np.zeros(2), ["actions['agent_4']", "shape", "(1,)"]),
    ("rhat_bias", "far", ["actions['agent_4']", "real numbers", "'far'"]),
    ("velocity", np.array(["1", "2"]), ["actions['agent_4']", "real numbers", "array(['1', '2']"]),
    ("velocity", [1 + 2j, 0], ["actions['agent_4']", "real numbers", "[(1+2j), 0]"]),
    ("velocity", np.array([1 + 0j, 0]), ["actions['agent_4']", "real numbers", "array([1.+0.j, 0.+0.j])"]),
    ("velocity", [True, False], ["actions['agent_4']", "real numbers", "[True, False]"]),
    ("velocity", ["1", 2.0], ["actions['agent_4']", "real numbers", "['1', 2.0]"]),
    ("velocity", [None, 0.0], ["actions['agent_4']", "real numbers", "[None, 0.0]"]),
    ("velocity", [[1.0], [2.0, 3.0]], ["actions['agent_4']", "real numbers"]),
])
def test_bad_actions_name_the_agent(action: str, bad: Any, words: list[str]) -> None:
    from cosim import env

    e = env.parallel_env(sets=SHORT, action=action, ticks_per_step=5)
    e.reset(seed=1)
    acts: dict[str, Any] = {a: np.ones(e.action_space(a).shape) for a in e.agents}
    acts["agent_4"] = bad
    with pytest.raises(env.EnvError) as err:
        e.step(acts)
    assert all(w in str(err.value) for w in words), str(err.value)
    assert e.sim is not None and int(e.sim.env.now) == 0  # refused before anything ran
    assert not e._actions.value.any()  # and no other agent's action was taken either


def test_bad_step_calls() -> None:
    from cosim import env

    e = env.parallel_env(sets=SHORT, ticks_per_step=25)
    with pytest.raises(env.EnvError, match="reset"):
        e.step({})
    e.reset(seed=1)
    acts = zeros(e)
    with pytest.raises(env.EnvError, match="'agent_9'"):
        e.step({a: v for a, v in acts.items() if a != "agent_9"})
    with pytest.raises(env.EnvError, match="'agent_10'"):
        e.step({**acts, "agent_10": np.zeros(2)})
    with pytest.raises(env.EnvError, match="result"):
        e.result()
    with pytest.raises(env.EnvError, match="agent_x"):
        e.action_space("agent_x")
    e.step(acts)
    _, _, term, trunc, _ = e.step(acts)
    assert e.agents == [] and all(trunc.values()) and not any(term.values())
    with pytest.raises(env.EnvError, match="episode is over"):
        e.step(acts)


@pytest.mark.parametrize("script", ["paper_policy", "random_policy"])
def test_experiment_scripts_run(script: str, capsys: pytest.CaptureFixture[str]) -> None:
    load("experiments/env/paper_policy.py", "paper_policy")
    mod = load(f"experiments/env/{script}.py", f"env_{script}")
    assert mod.main(["--duration", "0.02", "--ticks-per-step", "5"]) == 0
    row = json.loads(capsys.readouterr().out)
    assert row["steps"] == 4 and row["policy"] == script.split("_")[0] and row["j_final"] > 0


@pytest.mark.parametrize("script", ["paper_policy", "random_policy"])
def test_experiment_scripts_run_to_their_duration(script: str, capsys: pytest.CaptureFixture[str]) -> None:
    """--duration is the episode, past the environment's default max_cycles (1000 steps)."""
    load("experiments/env/paper_policy.py", "paper_policy")
    mod = load(f"experiments/env/{script}.py", f"env_{script}")
    assert mod.main(["--duration", "1.05", "--ticks-per-step", "1"]) == 0
    assert json.loads(capsys.readouterr().out)["steps"] == 1050


def test_docstring_example() -> None:
    import doctest

    import cosim.env

    result = doctest.testmod(cosim.env)
    assert result.attempted > 0 and result.failed == 0
