"""A PettingZoo ``ParallelEnv`` over the packet-level kernel, for reinforcement learning.

>>> from cosim import env
>>> e = env.parallel_env(sets=["sim.duration=0.05"], action="rhat_bias", ticks_per_step=10)
>>> obs, infos = e.reset(seed=1)
>>> obs, rewards, terminations, truncations, infos = e.step({a: [0.0] for a in e.agents})

* agents: ``agent_0`` ... ``agent_{n-1}``, one per team member (its id);
* observation: what the agent knows from the packets it received (:mod:`cosim.env.observe`);
* action: a velocity command (m/s) or an offset (m) on its links' r_hat (``action=``,
  :mod:`cosim.env.actions`);
* global state (``state()``, ``state_space``): the truth, for a centralised critic: every
  agent's true position, velocity and alive flag, every ordered pair's link flag, true
  spacing and outage, r_hat and estimated outage (:mod:`cosim.env.observe`);
* reward: the team's J, the mean over the live links i -> j of the index J (eq. 8) at
  their true spacing, the same for every agent; or ``reward_fn(state) -> dict``
  (:class:`cosim.env.observe.EnvState`);
* a step advances the kernel by ``ticks_per_step`` control ticks (default 1, ``sim.dt``);
  an episode is one run to its horizon, ``max_cycles`` steps (default 1000: 1 s of the
  paper's 1 ms ticks at one tick a step) or ``sim.duration`` if sooner (then every agent
  is truncated); ``max_cycles=None`` runs to ``sim.duration`` (the paper's 30 s).
  :meth:`CosimParallelEnv.result` is that run as ``cosim run`` gives it;
* :func:`env` is the same environment in PettingZoo's AEC form (``parallel_to_aec``), the
  form PettingZoo's ``render_test`` and ``state_test`` step;
* :func:`vector_env` is N independent teams (seeds, configurations) in one process behind
  gymnasium's vector API, a row per agent, team after team (SuperSuit's layout;
  :mod:`cosim.env.vector`):

>>> v = env.vector_env(None, num_teams=4, sets=["sim.duration=0.05"], ticks_per_step=10)
>>> obs, infos = v.reset(seed=1)           # team k: run seed 1 + k
>>> obs.shape, v.action_space.shape
((40, 56), (40, 2))
>>> obs, rewards, terminations, truncations, infos = v.step(v.action_space.sample())

Needs the ``env`` extra (``pip install -e ".[env]"``: pettingzoo, gymnasium). See
``cosim/docs/env.md``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

try:
    import gymnasium  # noqa: F401
    import pettingzoo  # noqa: F401
except ImportError as e:  # pragma: no cover - the extra is missing
    raise ImportError(f"cosim.env needs the env extra (pip install -e \".[env]\"): {e}") from None

from pettingzoo import AECEnv

from cosim.env.actions import MODES, EnvError
from cosim.env.observe import AGENT_FIELDS, FIELDS, PAIR_FIELDS, EnvState, unpack, unpack_state
from cosim.env.parallel import MAX_CYCLES, CosimParallelEnv, RewardFn
from cosim.env.vector import CosimVectorEnv, vector_env

__all__ = ["AGENT_FIELDS", "FIELDS", "MAX_CYCLES", "MODES", "PAIR_FIELDS", "CosimParallelEnv", "CosimVectorEnv",
           "EnvError", "EnvState", "RewardFn", "env", "parallel_env", "unpack", "unpack_state", "vector_env"]


def parallel_env(config: str | Path | Mapping[str, Any] | None = None, *, sets: Iterable[str] = (),
                 action: str = "velocity", ticks_per_step: int | None = None, reward_fn: RewardFn | None = None,
                 render_mode: str | None = None, max_speed: float = 20.0, max_bias: float = 10.0,
                 max_cycles: int | None = MAX_CYCLES) -> CosimParallelEnv:
    """The environment of a configuration: None (the paper's scenario), a TOML path, or a
    table as the file holds it; ``sets``: ``section.key=value`` overrides as ``cosim run
    --set``. ``action``: ``"velocity"`` (Box (2,), m/s, within ``max_speed``) or
    ``"rhat_bias"`` (Box (1,), m, within ``max_bias``). ``ticks_per_step``: control ticks
    per step (default 1). ``max_cycles``: steps in an episode (default 1000; the episode
    ends at ``sim.duration`` if that is sooner, and None runs to it). ``render_mode``:
    None, ``"human"`` (a matplotlib window redrawn every step; drawn off screen, with a
    warning at construction, where matplotlib has no interactive backend) or
    ``"rgb_array"`` (``render()`` gives a 400 x 480 x 3 uint8 frame).

    Raises :class:`cosim.config.ConfigError` for a bad configuration key and
    :class:`EnvError` for a bad argument, each naming it."""
    return CosimParallelEnv(config, sets=sets, action=action, ticks_per_step=ticks_per_step, reward_fn=reward_fn,
                            render_mode=render_mode, max_speed=max_speed, max_bias=max_bias, max_cycles=max_cycles)


def env(config: str | Path | Mapping[str, Any] | None = None, **kwargs: Any) -> AECEnv[str, Any, Any]:
    """:func:`parallel_env` (the same arguments) in PettingZoo's AEC form: the agents act in
    turn and the kernel advances once all of them have (``pettingzoo.utils.parallel_to_aec``)."""
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(parallel_env(config, **kwargs))
