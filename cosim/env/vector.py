"""N independent teams in one process, behind gymnasium's vector API (see :mod:`cosim.env`).

A row per agent, team after team (SuperSuit's ``concat_vec_envs_v1(pettingzoo_env_to_vec_env_v1(env),
N)`` layout: row ``k * n + i`` is ``agent_i`` of team ``k``): ``num_envs = N n``,
observations ``(N n, size)`` float32, actions ``(N n, 2)`` or ``(N n, 1)``, rewards,
terminations and truncations ``(N n,)``, infos a dict of ``(N n,)`` arrays (gymnasium's
convention, each key with its ``_key`` mask). Each team is a
:class:`~cosim.env.parallel.CosimParallelEnv` (``envs[k]``: its ``sim``, ``state()``,
``result()``); a step puts every action in force with one array operation, advances
every team's kernel by its step and writes its observations, links and J straight into
the batch (compiled calls), with no per-agent Python. A team whose episode ended
(truncated at its horizon) starts its next one at the following step, whose actions for
it are ignored (gymnasium's next-step autoreset, ``metadata["autoreset_mode"]``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from cosim import config
from cosim.env import observe
from cosim.env.actions import SHAPES, EnvError, whole
from cosim.env.parallel import MAX_CYCLES, CosimParallelEnv, RewardFn

Config = str | Path | Mapping[str, Any] | None
Array = npt.NDArray[np.float64]
#: the infos of every row, a (N n,) array each
INFO_KEYS = ("t", "team_j", "links", "alive")


class CosimVectorEnv(VectorEnv):  # type: ignore[type-arg]
    """``configs``: one configuration per team (None: the paper's scenario; a TOML path; a
    table), all with the same number of agents; the other arguments are
    :func:`cosim.env.parallel_env`'s, the same for every team."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012  (gymnasium's, an instance variable there)

    def __init__(self, configs: Sequence[Config], *, sets: Iterable[str] = (), action: str = "velocity",
                 ticks_per_step: int | None = None, reward_fn: RewardFn | None = None, max_speed: float = 20.0,
                 max_bias: float = 10.0, max_cycles: int | None = MAX_CYCLES) -> None:
        if not configs:
            raise EnvError("cosim.env: a vector environment needs at least one team (configs is empty)")
        sets = list(sets)
        self.envs = [CosimParallelEnv(c, sets=sets, action=action, ticks_per_step=ticks_per_step,
                                      reward_fn=reward_fn, max_speed=max_speed, max_bias=max_bias,
                                      max_cycles=max_cycles) for c in configs]  #: team k
        first = self.envs[0]
        for k, e in enumerate(self.envs):
            if e.n != first.n:
                raise EnvError(f"cosim.env: every team needs the same number of agents; team 0 has {first.n}, "
                               f"team {k} has {e.n} (configs[{k}])")
        self.num_teams = len(self.envs)
        self.n_agents = first.n  #: agents per team
        self.num_envs = self.num_teams * self.n_agents
        self.mode = first.mode
        self.reward_fn = reward_fn
        self.single_observation_space = first.observation_space(first.possible_agents[0])
        self.single_action_space = first.action_space(first.possible_agents[0])
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._limit = first.max_speed if self.mode == "velocity" else first.max_bias
        self._size = observe.size(self.n_agents)
        #: every agent's action, a row each; team k's rows are its Actions' own block
        self._act = np.zeros((self.num_envs, *SHAPES[self.mode]))
        for k, e in enumerate(self.envs):
            e._actions.use(self._act[self._rows(k)])
        self._autoreset = np.zeros(self.num_teams, dtype=bool)  #: per team: its episode ended at the last step
        self._started = False

    def _rows(self, k: int) -> slice:
        return slice(k * self.n_agents, (k + 1) * self.n_agents)

    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        """A new episode for every team. ``seed``: an int ``s`` gives team ``k`` the run seed
        ``s + k`` (gymnasium's convention); a list, one seed (or None) per team; None, each
        team's next seed (:meth:`CosimParallelEnv.reset`: the next child of its last seed;
        before any seed, team ``k`` starts from its configuration's ``run.seed + k``).
        ``options``: none are taken."""
        if options:
            raise EnvError(f"cosim.env: reset takes no options, got {sorted(options)}")
        seeds = self._seeds(seed)
        if isinstance(seed, int | np.integer):
            super().reset(seed=int(seed))
        obs, out = self._blocks()
        for k, e in enumerate(self.envs):
            sim = e._reset(seeds[k])
            r = self._rows(k)
            observe.observations(sim, obs[r], e._ep)
            out["team_j"][r] = observe.team_j(sim, out["links"][r])
            self._put(out, r, sim)
        self._autoreset[:] = False
        self._started = True
        return obs, self._infos(out)

    def _seeds(self, seed: int | Sequence[int | None] | None) -> list[int | None]:
        if seed is None:
            return [None if e._seeds is not None else e.spec.seed + k for k, e in enumerate(self.envs)]
        if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            return self._seeds([int(seed) + k for k in range(self.num_teams)])
        if isinstance(seed, str | bytes) or not isinstance(seed, Sequence) or len(seed) != self.num_teams:
            raise EnvError(f"cosim.env: seed must be None, an int or a list of {self.num_teams} seeds (one per "
                           f"team), got {seed!r}")
        seeds = [int(s) if isinstance(s, np.integer) else s for s in seed]
        for k, s in enumerate(seeds):  # all checked before any team is reset
            if s is not None:
                config.check_value("run", "seed", s, name=f"seed[{k}]")
        return seeds

    def step(self, actions: npt.ArrayLike) -> tuple[npt.NDArray[np.float32], Array, npt.NDArray[np.bool_],
                                                    npt.NDArray[np.bool_], dict[str, Any]]:
        """Put every row's action in force (checked, then clipped to the action space) and
        advance every team by its step; a team whose episode ended at the last step is
        reset instead (its actions ignored, its reward 0)."""
        if not self._started:
            raise EnvError("cosim.env: call reset() before step()")
        self._take(actions)
        obs, out = self._blocks()
        rewards = np.zeros(self.num_envs)
        truncations = np.zeros(self.num_envs, dtype=bool)
        for k, e in enumerate(self.envs):
            r = self._rows(k)
            if self._autoreset[k] or e.sim is None:
                sim = e._reset(None)
                observe.observations(sim, obs[r], e._ep)
                tj = observe.team_j(sim, out["links"][r])
            else:
                sim = e.sim
                tj, over = e._advance(sim, obs[r], out["links"][r])
                truncations[r] = over
                rewards[r] = tj if self.reward_fn is None else self._rewarded(e, self.reward_fn)
            out["team_j"][r] = tj
            self._put(out, r, sim)
        self._autoreset[:] = truncations[::self.n_agents]
        return obs, rewards, np.zeros(self.num_envs, dtype=bool), truncations, self._infos(out)

    def _take(self, actions: npt.ArrayLike) -> None:
        """The actions, checked (real numbers, of the batch's shape, finite), clipped into place."""
        try:
            a = np.asarray(actions)
        except (TypeError, ValueError):  # ragged
            a = np.asarray(None)
        want = self._act.shape
        if a.dtype.kind not in "iuf":
            raise EnvError(f"cosim.env: actions must be real numbers, an array of shape {want} ({self.mode}), "
                           f"got {a.dtype}")
        if a.shape != want:
            raise EnvError(f"cosim.env: actions must have shape {want} ({self.mode}: a row per agent, team "
                           f"after team), got {a.shape}")
        bad = ~np.isfinite(a).all(axis=1)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            team, i = divmod(row, self.n_agents)
            raise EnvError(f"cosim.env: actions[{row}] (team {team}, agent_{i}) must be finite, got "
                           f"{a[row].tolist()}")
        np.clip(a, -self._limit, self._limit, out=self._act)

    def _rewarded(self, e: CosimParallelEnv, reward_fn: RewardFn) -> list[float]:
        """``reward_fn``'s rewards of team ``e`` (at the end of its step), in agent order."""
        got = e._rewards(reward_fn, observe.state(e.sim, e.possible_agents))  # type: ignore[arg-type]
        return [got[a] for a in e.possible_agents]

    def _blocks(self) -> tuple[npt.NDArray[np.float32], dict[str, np.ndarray]]:
        """A fresh batch of observations and of infos (never one the caller holds)."""
        n = self.num_envs
        return np.empty((n, self._size), dtype=np.float32), {
            "t": np.empty(n), "team_j": np.empty(n), "links": np.empty(n, dtype=np.int64),
            "alive": np.empty(n, dtype=bool)}

    @staticmethod
    def _put(out: dict[str, np.ndarray], r: slice, sim: Any) -> None:
        out["t"][r] = int(sim.env.now) * sim.dt
        out["alive"][r] = [a.alive for a in sim.agents]

    def _infos(self, out: dict[str, np.ndarray]) -> dict[str, Any]:
        every = np.ones(self.num_envs, dtype=bool)
        return {**out, **{f"_{k}": every for k in INFO_KEYS}}

    def close_extras(self, **kwargs: Any) -> None:
        """Release every team's transport."""
        for e in self.envs:
            e.close()

    def __repr__(self) -> str:
        return f"CosimVectorEnv(num_teams={self.num_teams}, n_agents={self.n_agents}, num_envs={self.num_envs})"


def vector_env(config: Config | Sequence[Config] = None, num_teams: int | None = None, **kwargs: Any
               ) -> CosimVectorEnv:
    """``num_teams`` teams (default 1) of one configuration (:func:`cosim.env.parallel_env`'s
    ``config``), or one team per configuration of a list; the other arguments are
    :class:`CosimVectorEnv`'s."""
    whole("num_teams", num_teams)
    if isinstance(config, list | tuple):
        if num_teams is not None and num_teams != len(config):
            raise EnvError(f"cosim.env: num_teams={num_teams} but {len(config)} configurations were given")
        return CosimVectorEnv(list(config), **kwargs)
    one: Config = config  # type: ignore[assignment]  # not a list: one configuration
    return CosimVectorEnv([one] * (num_teams or 1), **kwargs)
