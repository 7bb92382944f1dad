"""The PettingZoo ``ParallelEnv`` over the packet-level kernel (see :mod:`cosim.env`)."""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import gymnasium
import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from pettingzoo import ParallelEnv

from cosim import config
from cosim.config import build
from cosim.config.runspec import replaced
from cosim.env import observe
from cosim.env.actions import Actions, EnvError, check_mode, positive, whole
from cosim.env.observe import EnvState
from cosim.sim.kernel import Result, Simulation

if TYPE_CHECKING:
    from cosim.env.render import Renderer

Obs = npt.NDArray[np.float32]
RewardFn = Callable[[EnvState], Mapping[str, float]]
RENDER_MODES = ("human", "rgb_array")
MAX_CYCLES = 1000  #: steps in an episode by default (PettingZoo's ``max_cycles``)


def resolve(cfg: str | Path | Mapping[str, Any] | None, sets: Iterable[str] = ()) -> dict[str, dict[str, Any]]:
    """The resolved configuration of ``cfg``: None (the paper's scenario), a TOML file, or a
    table as a file holds it (a resolved configuration is one); ``sets``: ``section.key=value``
    overrides, as ``cosim run --set``. Raises :class:`cosim.config.ConfigError`."""
    if cfg is None or isinstance(cfg, str | Path):
        return config.load(cfg, sets)
    if not isinstance(cfg, Mapping):
        raise EnvError(f"cosim.env: config must be None, a TOML path or a table, got {type(cfg).__name__}")
    return config.resolve(copy.deepcopy(dict(cfg)), sets)


class CosimParallelEnv(ParallelEnv[str, Obs, npt.NDArray[np.float32]]):
    """A team of ``n`` agents ``agent_0`` ... ``agent_{n-1}`` (one per team member, in id
    order) over one :class:`~cosim.sim.kernel.Simulation` per episode; see :mod:`cosim.env`."""

    metadata: ClassVar[dict[str, Any]] = {"name": "cosim_v0", "render_modes": list(RENDER_MODES), "render_fps": 20}

    def __init__(self, cfg: str | Path | Mapping[str, Any] | None = None, *, sets: Iterable[str] = (),
                 action: str = "velocity", ticks_per_step: int | None = None, reward_fn: RewardFn | None = None,
                 render_mode: str | None = None, max_speed: float = 20.0, max_bias: float = 10.0,
                 max_cycles: int | None = MAX_CYCLES) -> None:
        sets = list(sets)
        self.mode = check_mode(action)
        self.max_speed = positive("max_speed", max_speed)
        self.max_bias = positive("max_bias", max_bias)
        self.ticks_per_step = whole("ticks_per_step", ticks_per_step) or 1  #: one control tick (sim.dt) by default
        self.max_cycles = whole("max_cycles", max_cycles)  #: steps in an episode at most (None: to sim.duration)
        if reward_fn is not None and not callable(reward_fn):
            raise EnvError(f"cosim.env: reward_fn must be callable (EnvState -> dict), got {reward_fn!r}")
        self.reward_fn = reward_fn
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise EnvError(f"cosim.env: render_mode must be None or one of {list(RENDER_MODES)}, got {render_mode!r}")
        self.render_mode = render_mode
        self._window = False  #: human mode on screen (else drawn off screen: no display)
        if render_mode == "human":
            from cosim.env.render import display

            backend, self._window = display()
            if not self._window:
                gymnasium.logger.warn(
                    f"cosim.env: render_mode='human' has no window to draw in: matplotlib's backend {backend!r} "
                    "cannot show one (no display? set DISPLAY, or MPLBACKEND to an interactive backend such "
                    "as TkAgg or QtAgg); the frames are drawn off screen, not shown. render_mode='rgb_array' "
                    "returns them as arrays")
        self.cfg = resolve(cfg, sets)  #: the resolved table (as ``config.toml`` writes it)
        run = config.spec(self.cfg)
        if run.team.dims != 2:
            raise EnvError(f"cosim.env: scenario.dimensions = {run.team.dims} is not supported yet (the "
                           f"observations, the state and the velocity action are planar); use 2")
        if self.max_cycles is not None:  # the episode's horizon: max_cycles steps, if sooner than sim.duration
            ticks = self.max_cycles * self.ticks_per_step
            if ticks < run.time.total_ticks:
                self.cfg = resolve(cfg, [*sets, f"sim.duration={ticks * run.time.dt!r}"])
                run = config.spec(self.cfg)
        self.spec = run  #: the run's spec (every episode's, but for its seed)
        self.n = run.team.n
        if self.n < 2:
            raise EnvError(f"cosim.env: a team needs at least 2 agents, the configuration has {self.n}")
        self.possible_agents = [f"agent_{i}" for i in range(self.n)]
        self.agents: list[str] = []
        self._ids = {a: i for i, a in enumerate(self.possible_agents)}
        lo, hi = observe.bounds(self.n)
        limit = self.max_speed if self.mode == "velocity" else self.max_bias
        shape = (2,) if self.mode == "velocity" else (1,)
        self.observation_spaces = {a: spaces.Box(lo, hi, dtype=np.float32) for a in self.possible_agents}
        self.action_spaces = {a: spaces.Box(-limit, limit, shape, dtype=np.float32) for a in self.possible_agents}
        self.state_space = spaces.Box(*observe.state_bounds(self.n), dtype=np.float32)  #: of :meth:`state`
        self._actions = Actions(self.mode, self.n, limit, build.agent(run.table).control)
        self._size = observe.size(self.n)
        self._links = np.zeros(self.n, dtype=np.int64)  # each agent's links at the last step
        self._seeds: np.random.SeedSequence | None = None
        self._ep = np.zeros(0)
        self.sim: Simulation | None = None  #: the episode's kernel (None before the first reset)
        self._closed = True
        self._renderer: Renderer | None = None

    # -- spaces ----------------------------------------------------------------------
    def observation_space(self, agent: str) -> spaces.Box:
        """The same object for an agent every time (PettingZoo seeds spaces through it)."""
        return self.observation_spaces[self._name(agent)]

    def action_space(self, agent: str) -> spaces.Box:
        """The same object for an agent every time (PettingZoo seeds spaces through it)."""
        return self.action_spaces[self._name(agent)]

    def _name(self, agent: str) -> str:
        if agent not in self._ids:
            raise EnvError(f"cosim.env: no agent {agent!r}; the agents are agent_0 ... agent_{self.n - 1}")
        return agent

    # -- episodes --------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[
            dict[str, Obs], dict[str, dict[str, Any]]]:
        """A fresh Simulation of the configuration. ``seed``: the run's seed (``run.seed``;
        later resets without one draw theirs from it, as child streams); without any seed
        the first episode has the configuration's. ``options``: unused."""
        sim = self._reset(seed)
        block = observe.observations(sim, ep=self._ep)
        tj = observe.team_j(sim, self._links)
        if self.render_mode == "human":
            self._show(observe.state(sim, self.agents))
        return dict(zip(self.agents, block, strict=True)), self._infos(sim, tj)

    def _reset(self, seed: int | None) -> Simulation:
        """The new episode's Simulation (its actions cleared), started with every agent in it."""
        run = replaced(self.spec, {"run.seed": self._next_seed(seed)})
        self._release()
        self._actions.clear()
        sim = self.sim = Simulation(run, team_override=self._actions)
        self._ep = sim.params.estimator.array()  # the observations' outage estimates: its parameters
        self._closed = False
        self.agents = list(self.possible_agents)
        return sim

    def _next_seed(self, seed: int | None) -> int:
        if seed is not None:
            seed = int(seed) if isinstance(seed, np.integer) else seed
            config.check_value("run", "seed", seed, name="seed")
            self._seeds = np.random.SeedSequence(seed)
            return int(seed)
        if self._seeds is None:
            first = self.spec.seed
            self._seeds = np.random.SeedSequence(first)
            return first
        child = self._seeds.spawn(1)[0]
        return int(child.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))  # in [0, 2**63)

    def step(self, actions: Mapping[str, Any]) -> tuple[
            dict[str, Obs], dict[str, float], dict[str, bool], dict[str, bool], dict[str, dict[str, Any]]]:
        """Put the actions in force and advance the kernel by ``ticks_per_step`` ticks."""
        sim = self._running()
        if not isinstance(actions, Mapping):
            raise EnvError(f"cosim.env: actions must be a dict of agent name -> action, got {type(actions).__name__}")
        self._actions.set(actions, self.agents, self._ids)
        agents = self.agents
        block = np.empty((self.n, self._size), dtype=np.float32)
        tj, over = self._advance(sim, block, self._links)
        rewards = dict.fromkeys(agents, tj)
        if self.reward_fn is not None or self.render_mode == "human":  # the team's link table, in numpy
            st = observe.state(sim, agents)
            self._show(st)
            if self.reward_fn is not None:
                rewards = self._rewards(self.reward_fn, st)
        infos = self._infos(sim, tj, agents)
        obs = dict(zip(agents, block, strict=True))  # views of one fresh block
        return obs, rewards, dict.fromkeys(agents, False), dict.fromkeys(agents, over), infos

    def _advance(self, sim: Simulation, obs: Obs, links: npt.NDArray[np.int64]) -> tuple[float, bool]:
        """Advance the kernel by a step, write every agent's observation into ``obs`` (n,
        size) and links into ``links`` (n,); returns the team's J and whether the horizon
        was reached (the episode is then over: no agent is left in it)."""
        over = sim.advance(int(sim.env.now) + self.ticks_per_step) >= sim.total_ticks
        observe.observations(sim, obs, self._ep)
        tj = observe.team_j(sim, links)
        if over:
            self.agents = []
        return tj, over

    def _running(self) -> Simulation:
        if self.sim is None:
            raise EnvError("cosim.env: call reset() before step()")
        if not self.agents:
            raise EnvError("cosim.env: the episode is over (its horizon, max_cycles steps or sim.duration, was "
                           "reached); call reset()")
        return self.sim

    def _infos(self, sim: Simulation, tj: float, agents: list[str] | None = None) -> dict[str, dict[str, Any]]:
        """Per agent: the time (s), the team's J ``tj``, its own links (:attr:`_links`) and alive flag."""
        t = int(sim.env.now) * sim.dt
        return {a: {"t": t, "team_j": tj, "links": k, "alive": up}
                for a, k, up in zip(self.agents if agents is None else agents, self._links.tolist(),
                                    [x.alive for x in sim.agents], strict=True)}

    @staticmethod
    def _rewards(reward_fn: RewardFn, st: EnvState) -> dict[str, float]:
        """``reward_fn``'s rewards of ``st``, checked."""
        got = reward_fn(st)
        if not isinstance(got, Mapping):
            raise EnvError(f"cosim.env: reward_fn must return a dict of agent name -> reward, got {type(got).__name__}")
        out = {}
        for a in st.agents:
            v = got.get(a)
            if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer) \
                    or not np.isfinite(v):
                raise EnvError(f"cosim.env: reward_fn must give every live agent a finite number; {a!r}: {v!r}")
            out[a] = float(v)
        return out

    def result(self) -> Result:
        """The episode's run, as ``cosim run`` gives it (summary and time series; write it with
        :func:`cosim.outputs.run_folder.write_run`); once the horizon is reached."""
        if self.sim is None or not self.sim.complete:
            raise EnvError("cosim.env: result() is the finished run's: step until the horizon (max_cycles steps "
                           "or sim.duration) first")
        return self.sim.result()

    def state(self) -> npt.NDArray[np.float32]:
        """The global state at the paused tick, for a centralised critic: the truth (time,
        every agent's true position, velocity command and alive flag, every ordered pair's
        link flag, true spacing and outage, r_hat and estimated outage), in
        :attr:`state_space`; the layout is :mod:`cosim.env.observe`'s (``unpack_state``)."""
        if self.sim is None:
            raise EnvError("cosim.env: call reset() before state()")
        return observe.global_state(observe.state(self.sim, self.agents))

    def render(self) -> npt.NDArray[np.uint8] | None:
        """``rgb_array``: (H, W, 3) uint8, the formation now; ``human``: draw it (as every
        reset and step does), None; no render mode: None."""
        if self.render_mode is None:
            gymnasium.logger.warn("cosim.env: render() without a render_mode (give render_mode='rgb_array' "
                                  "or 'human')")
            return None
        if self.sim is None:
            raise EnvError("cosim.env: call reset() before render()")
        st = observe.state(self.sim, self.agents)
        if self.render_mode == "human":
            self._show(st)
            return None
        return self._picture().frame(st)

    def _picture(self) -> Renderer:
        if self._renderer is None:
            from cosim.env.render import Renderer

            self._renderer = Renderer(window=self._window)
        return self._renderer

    def _show(self, st: EnvState) -> None:
        """``human``: draw the formation (in its window, for 1 / render_fps s)."""
        if self.render_mode == "human":
            self._picture().show(st, self.metadata["render_fps"])

    def close(self) -> None:
        """Release the episode's transport (once) and close the window of ``human``."""
        self._release()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def _release(self) -> None:
        if self.sim is not None and not self._closed:
            self.sim.close()
            self._closed = True
