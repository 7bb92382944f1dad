"""The vector environment (:mod:`cosim.env.vector`): N teams in one process behind
gymnasium's vector API, a row per agent; the same as N ParallelEnvs with the same seeds
and actions, next-step autoreset included; its seeds; its checks."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pytest

from tests.env.conftest import SKIP

pytestmark = SKIP

#: three teams, different configurations: team 1 loses more packets, team 2's episodes are
#: 6 steps (30 ms), the others' 10 (max_cycles, 5 ticks a step), so they reset at different steps
CONFIGS: list[Any] = [None, {"radio": {"extra_loss": 0.4}}, {"sim": {"duration": 0.03}}]
KW: dict[str, Any] = {"sets": ['esc.j_source="packets"'], "ticks_per_step": 5, "max_cycles": 10}


def _random_actions(rng: np.random.Generator, rows: int, mode: str) -> np.ndarray:
    limit, k = (20.0, 2) if mode == "velocity" else (10.0, 1)
    return rng.uniform(-1.5 * limit, 1.5 * limit, (rows, k)).astype(np.float32)  # some clipped


@pytest.mark.parametrize("mode", ["velocity", "rhat_bias"])
def test_n_teams_are_n_parallel_envs(mode: str) -> None:
    """Team k of the vector environment is a ParallelEnv reset with seed 10 + k and given
    its rows of the actions: the same observations, rewards, truncations and infos, bit for
    bit, over 25 steps; a team whose episode ended starts its next one at the following
    step (reset without a seed, reward 0, nothing ended), its actions ignored."""
    from cosim import env

    vec = env.vector_env(CONFIGS, action=mode, **KW)
    singles = [env.parallel_env(c, action=mode, **KW) for c in CONFIGS]
    assert vec.num_envs == 30 and vec.metadata["autoreset_mode"].value == "NextStep"
    obs, infos = vec.reset(seed=10)
    ref = [s.reset(seed=10 + k) for k, s in enumerate(singles)]
    names = singles[0].possible_agents

    def same(got_obs: np.ndarray, got_infos: dict[str, np.ndarray], want: list[tuple[Any, Any]]) -> None:
        for k, (o, inf) in enumerate(want):
            rows = slice(10 * k, 10 * k + 10)
            assert np.array_equal(got_obs[rows], np.stack([o[a] for a in names])), k
            for key in ("t", "team_j", "links", "alive"):
                assert got_infos[key][rows].tolist() == [inf[a][key] for a in names], (k, key)
                assert got_infos[f"_{key}"].all()

    same(obs, infos, [(o, i) for o, i in ref])
    rng = np.random.default_rng(0)
    ended = [False, False, False]
    resets = 0
    for _ in range(25):
        acts = _random_actions(rng, 30, mode)
        obs, rew, term, trunc, infos = vec.step(acts)
        want = []
        for k, s in enumerate(singles):
            rows = slice(10 * k, 10 * k + 10)
            if ended[k]:
                o, inf = s.reset()
                resets += 1
                r, tr = dict.fromkeys(names, 0.0), dict.fromkeys(names, False)
            else:
                o, r, _, tr, inf = s.step({a: acts[10 * k + i] for i, a in enumerate(names)})
            assert rew[rows].tolist() == [r[a] for a in names], k
            assert trunc[rows].tolist() == [tr[a] for a in names] and not term[rows].any(), k
            ended[k] = all(tr.values())
            want.append((o, inf))
        same(obs, infos, want)
    assert resets == 2 + 2 + 3  # teams 0 and 1 end at steps 10 and 21, team 2 at 6, 13 and 20
    assert vec.envs[0].sim is not None and vec.envs[0].sim.seed == singles[0].sim.seed != 10  # a child seed


def test_each_team_is_a_parallel_env_and_the_batch_is_in_its_spaces() -> None:
    """PettingZoo's parallel_api_test on each team (a CosimParallelEnv); the batch: in the
    vector spaces, of their dtypes, fresh arrays at every step."""
    from pettingzoo.test import parallel_api_test

    from cosim import env

    vec = env.vector_env(None, num_teams=2, **KW)
    assert vec.observation_space.shape == (20, 56) and vec.action_space.shape == (20, 2)
    assert vec.single_observation_space == vec.envs[0].observation_space("agent_0")
    obs, infos = vec.reset(seed=1)
    vec.action_space.seed(3)
    for _ in range(12):  # across an autoreset
        before = obs
        obs, rew, term, trunc, infos = vec.step(vec.action_space.sample())
        assert vec.observation_space.contains(obs) and obs is not before
        assert rew.shape == term.shape == trunc.shape == (20,) and rew.dtype == np.float64
        assert term.dtype == trunc.dtype == np.bool_
        assert infos["links"].dtype == np.int64 and infos["alive"].dtype == np.bool_
    for e in vec.envs:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            parallel_api_test(e, num_cycles=1000)
    vec.close()
    assert vec.closed


def test_seeds() -> None:
    """reset(seed=s): team k has run seed s + k, the same trajectories every time, others for
    another s; a list: one per team; None: each team's next child seed; before any seed,
    team k starts from its configuration's run.seed + k (the teams differ)."""
    from cosim import env

    vec = env.vector_env(None, num_teams=2, **KW)

    def trajectory(seed: Any) -> np.ndarray:
        obs, _ = vec.reset(seed=seed)
        got = [obs]
        for _ in range(6):
            got.append(vec.step(np.zeros((20, 2), dtype=np.float32))[0])  # standing still: the packets differ
        return np.stack(got)

    assert np.array_equal(trajectory(7), trajectory(7))
    assert [e.sim.seed for e in vec.envs if e.sim is not None] == [7, 8]
    assert not np.array_equal(trajectory(7), trajectory(9))
    t = trajectory([8, 7])
    assert [e.sim.seed for e in vec.envs if e.sim is not None] == [8, 7]
    assert np.array_equal(t[:, :10], trajectory(7)[:, 10:])  # team 0 with seed 8 is team 1 with seed 8
    vec.reset()  # team 0 was last seeded 7
    f = env.parallel_env(**KW)
    f.reset(seed=7)
    f.reset()
    assert vec.envs[0].sim is not None and vec.envs[0].sim.seed == f.sim.seed  # type: ignore[union-attr]
    fresh = env.vector_env(None, num_teams=3, **KW)
    fresh.reset()
    assert [e.sim.seed for e in fresh.envs if e.sim is not None] == [1, 2, 3]  # run.seed = 1 in the paper's


def test_rewards_of_a_reward_fn() -> None:
    from cosim import env

    def own_links(state: env.EnvState) -> dict[str, float]:
        return {a: float((state.links[:, 0] == int(a.split("_")[1])).sum()) for a in state.agents}

    vec = env.vector_env(None, num_teams=2, reward_fn=own_links, **KW)
    vec.reset(seed=1)
    _, rew, _, _, infos = vec.step(np.zeros((20, 2), dtype=np.float32))
    assert np.array_equal(rew, infos["links"].astype(np.float64)) and rew.max() > 0


@pytest.mark.parametrize(("bad", "words"), [
    (np.zeros((20, 3)), ["shape", "(20, 2)", "(20, 3)"]),
    (np.zeros(40), ["shape", "(20, 2)", "(40,)"]),
    (np.full((20, 2), "1"), ["real numbers"]),
    ([[1.0, 2.0]] * 19 + [[1.0]], ["real numbers"]),
    (np.where(np.arange(40).reshape(20, 2) == 25, np.nan, 0.0), ["actions[12]", "team 1", "agent_2", "finite", "nan"]),
])
def test_bad_actions_are_refused_before_anything_runs(bad: Any, words: list[str]) -> None:
    from cosim import env

    vec = env.vector_env(None, num_teams=2, **KW)
    with pytest.raises(env.EnvError, match="reset"):
        vec.step(np.zeros((20, 2)))
    vec.reset(seed=1)
    with pytest.raises(env.EnvError) as err:
        vec.step(bad)
    assert all(w in str(err.value) for w in words), str(err.value)
    assert all(e.sim is not None and int(e.sim.env.now) == 0 for e in vec.envs)
    assert not vec._act.any()


def test_bad_arguments_name_them() -> None:
    from cosim import config, env

    with pytest.raises(env.EnvError, match=r"same number of agents.*team 1 has 5.*configs\[1\]"):
        env.vector_env([None, {"scenario": {"name": "grid", "n": 5}}], **KW)
    with pytest.raises(env.EnvError, match="num_teams"):
        env.vector_env(None, num_teams=0)
    with pytest.raises(env.EnvError, match="num_teams=3 but 2"):
        env.vector_env([None, None], num_teams=3)
    with pytest.raises(env.EnvError, match="at least one team"):
        env.vector_env([])
    vec = env.vector_env(None, num_teams=2, **KW)
    with pytest.raises(env.EnvError, match="2 seeds"):
        vec.reset(seed=[1, 2, 3])
    with pytest.raises(config.ConfigError, match=r"seed\[1\]"):
        vec.reset(seed=[5, -1])
    assert all(e.sim is None for e in vec.envs)  # checked before any team was reset
    with pytest.raises(env.EnvError, match=r"no options.*reset_mask"):
        vec.reset(seed=1, options={"reset_mask": np.ones(20, dtype=bool)})


def test_gymnasiums_vector_wrappers_run_on_it() -> None:
    """What RL code wraps a vector environment in works on it: gymnasium's
    RecordEpisodeStatistics (which reads the autoreset mode) counts every row's episode as
    its truncations end it, over the rewards given; NormalizeObservation and ClipAction
    pass the batch through."""
    from gymnasium.wrappers.vector import ClipAction, NormalizeObservation, RecordEpisodeStatistics

    from cosim import env

    vec = env.vector_env(None, num_teams=2, **{**KW, "max_cycles": 4})
    w = RecordEpisodeStatistics(NormalizeObservation(ClipAction(vec)))
    w.reset(seed=1)
    w.action_space.seed(0)
    total = np.zeros(20)
    episodes = 0
    for _ in range(9):  # two episodes of 4 steps, each followed by its reset step
        obs, rew, _, trunc, infos = w.step(w.action_space.sample() * 2.0)
        assert obs.shape == (20, 56) and np.isfinite(obs).all()
        total += rew
        if trunc.any():
            assert trunc.all() and infos["_episode"].all()
            assert np.array_equal(infos["episode"]["l"], np.full(20, 4))
            assert np.allclose(infos["episode"]["r"], total)
            total[:] = 0.0
            episodes += 1
    assert episodes == 2
