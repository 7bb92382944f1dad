"""What an agent's action does, and the checks every action passes first.

Two kinds (the environment's ``action`` flag), each a Box:

* ``velocity``: (2,) the velocity command (m/s) the agent holds for the whole step, in
  place of its control law's (eq. 10); each component within ``max_speed``;
* ``rhat_bias``: (1,) an offset (m) added to the r_hat of every one of its links in its
  control law, within ``max_bias``: it commands the spacings ``r_hat + b + a sin w0 t``
  (a link the seeker does not run on, ``neighbours.seek``, is commanded at its spacing, no offset).
  The extremum seekers go on as they are (with J from the model they still find r*, so
  the spacings settle near r* + b; with J measured at the true spacing they see the offset
  and work against it). A zero bias is the paper's controller, to the bit.

:class:`Actions` is the kernel's :class:`~cosim.sim.team.TeamOverride`: the team calls
:meth:`Actions.team` once a tick, after its members' control ticks, and the actions of
all of them are put in force by one compiled call (:func:`hold_velocity`,
:func:`add_offset`); an agent that runs its own processes (a fault of its own, a
restart after a crash, another controller or body) gets :meth:`Actions.__call__` after
each of its ticks, which does the same for that agent alone, to the bit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.jit import jit
from cosim.model import control
from cosim.model.components import is_real
from cosim.model.tick import Own, Slot
from cosim.sim.agent import Agent
from cosim.sim.team import Team

MODES = ("velocity", "rhat_bias")
SHAPES = {"velocity": (2,), "rhat_bias": (1,)}


class EnvError(ValueError):
    """A bad argument or action given to the environment; the message names it."""


def check_mode(action: Any) -> str:
    if action not in MODES:
        raise EnvError(f"cosim.env: action must be one of {', '.join(map(repr, MODES))}, got {action!r}")
    return str(action)


def whole(name: str, value: Any) -> int | None:
    """``value`` (None, or a whole number >= 1), refused otherwise."""
    if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
        raise EnvError(f"cosim.env: {name} must be a whole number >= 1, got {value!r}")
    return value


def positive(name: str, value: Any) -> float:
    """``value`` as a float, refused unless finite and > 0."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
        raise EnvError(f"cosim.env: {name} must be a finite number > 0, got {value!r}")
    return float(value)


class Actions:
    """The actions in force during a step, one row per agent id (zero until the first step)."""

    def __init__(self, mode: str, n_agents: int, limit: float, control_params: control.ControlParams) -> None:
        self.mode = check_mode(mode)
        self.limit = limit  #: max_speed (m/s) or max_bias (m)
        self.value = np.zeros((n_agents, *SHAPES[mode]))
        self._control = control_params

    def use(self, block: npt.NDArray[np.float64]) -> None:
        """Keep the actions in ``block`` from now on (rows of another owner's: a vector
        environment's), a float64 block of :attr:`value`'s shape, zeroed."""
        if block.shape != self.value.shape or block.dtype != np.float64:
            raise ValueError(f"Actions.use: a float64 block of shape {self.value.shape}, got {block.dtype} "
                             f"{block.shape}")
        block[:] = 0.0
        self.value = block

    def clear(self) -> None:
        """No action (a new episode)."""
        self.value[:] = 0.0

    def set(self, actions: Mapping[str, Any], names: Sequence[str], ids: Mapping[str, int]) -> None:
        """Take one action per agent of ``names`` (the live ones): checked, then clipped to
        the action space; none is taken unless all pass."""
        want = SHAPES[self.mode]
        fast = len(actions) == len(names)
        if fast:  # float arrays of the right shape (what spaces and policies give): checked at once below
            for name in names:
                a = actions.get(name)
                if type(a) is not np.ndarray or a.dtype.kind != "f" or a.shape != want:
                    fast = False
                    break
        idx = [ids[name] for name in names]
        if fast and idx == list(range(self.value.shape[0])):  # every agent, in id order (the environment's)
            block = np.array([actions[name] for name in names], dtype=np.float64)
            if clip_finite(block, self.limit, self.value):
                return
        # anything else, or something wrong: agent by agent, the first wrong one named
        self.value[idx] = np.clip(self._checked_all(actions, names), -self.limit, self.limit)

    def _checked_all(self, actions: Mapping[str, Any], names: Sequence[str]) -> npt.NDArray[np.float64]:
        unknown = sorted(set(actions) - set(names), key=str)
        if unknown:
            raise EnvError(f"cosim.env: actions has {unknown[0]!r}, which is not a live agent; live: {list(names)}")
        missing = [a for a in names if a not in actions]
        if missing:
            raise EnvError(f"cosim.env: actions has no action for {missing[0]!r} (every live agent needs one)")
        return np.array([self._checked(name, actions[name]) for name in names], dtype=np.float64).reshape(
            len(names), *SHAPES[self.mode])

    def _checked(self, name: str, a: Any) -> npt.NDArray[np.float64]:
        """Real numbers (ints and floats, numpy's too; not strings, booleans or complex
        numbers), of the mode's shape, finite."""
        try:
            raw = np.asarray(a)
        except (TypeError, ValueError):  # ragged
            raw = np.asarray(None)
        real = raw.dtype.kind in "iuf" or (raw.dtype.kind == "O" and all(is_real(x) for x in raw.ravel().tolist()))
        if not real:
            raise EnvError(f"cosim.env: actions[{name!r}] must be real numbers ({self.mode}), got {a!r}")
        v = raw.astype(np.float64)
        want = SHAPES[self.mode]
        if v.shape != want:
            raise EnvError(f"cosim.env: actions[{name!r}] must have shape {want} ({self.mode}), got {v.shape}")
        if not np.isfinite(v).all():
            raise EnvError(f"cosim.env: actions[{name!r}] must be finite, got {v.tolist()}")
        return v

    def team(self, team: Team, rows: npt.NDArray[np.int64], tick: int) -> None:
        """The team's hook: after its members' control ticks, put their actions in force."""
        if self.mode == "velocity":
            hold_velocity(rows, team.G, team.ids, self.value)
        else:
            add_offset(rows, team.G, team.tables.S, team.ids, self.value, self._control.mu)

    def __call__(self, agent: Agent, tick: int) -> None:
        """The override of an agent on its own processes: after its control tick, put its
        action in force (what :meth:`team` does for its row)."""
        v = self.value[agent.id]
        if self.mode == "velocity":
            agent.velocity[:] = v
        elif v[0] != 0.0:
            h = agent.heard()
            agent.velocity[:] += control.offset_velocity(agent.position, h.used[h.sought], float(v[0]),
                                                         self._control, int(h.link.sum()))


@jit
def clip_finite(block: np.ndarray, limit: float, value: np.ndarray) -> bool:
    """``block``, ``value``: (n, k). If every entry of ``block`` is finite, ``value[:] = clip(block, -limit, limit)`` (as
    ``np.clip``) and True; else False and ``value`` untouched."""
    for i in range(block.shape[0]):
        for c in range(block.shape[1]):
            if not math.isfinite(block[i, c]):
                return False
    for i in range(block.shape[0]):
        for c in range(block.shape[1]):
            value[i, c] = min(max(block[i, c], -limit), limit)
    return True


@jit
def hold_velocity(rows: np.ndarray, G: np.ndarray, ids: np.ndarray, value: np.ndarray) -> None:
    """The velocity command of the agent of each row ``rows[q]`` of ``G`` is its action,
    ``value[ids[rows[q]]]`` (m/s)."""
    for q in range(rows.size):
        k = rows[q]
        i = ids[k]
        G[k, Own.UX] = value[i, 0]
        G[k, Own.UY] = value[i, 1]


@jit
def add_offset(rows: np.ndarray, G: np.ndarray, S3: np.ndarray, ids: np.ndarray, value: np.ndarray,
               mu: float) -> None:
    """Add to the velocity command of the agent of each row ``rows[q]`` what an offset
    ``b = value[ids[k], 0]`` (m) on the r_hat of its links adds in eq. (10): as
    :func:`cosim.model.control.offset_velocity` computes it for the links of its slots the
    seeker runs on (``S3[k]``, in slot order, at the positions its tick used; a link not
    sought is commanded at its spacing: no offset, but it counts in the gain), operation for
    operation, so the same bits; nothing for b = 0."""
    for q in range(rows.size):
        k = rows[q]
        b = value[ids[k], 0]
        if b == 0.0:
            continue
        g = G[k]
        S = S3[k]
        x = g[Own.X]
        y = g[Own.Y]
        links = 0
        pulls = 0
        sx = 0.0
        sy = 0.0
        for s in range(int(g[Own.SLOTS])):
            if S[s, Slot.LINK] > 0:
                links += 1
            if S[s, Slot.LINK] > 0 and S[s, Slot.SELECTED] <= 1.0:
                dx = S[s, Slot.PX] - x
                dy = S[s, Slot.PY] - y
                r = math.sqrt(dx * dx + dy * dy)
                if r < 1e-9:
                    r = 1e-9
                if pulls == 0:  # numpy's sum starts from the first term
                    sx = dx / r
                    sy = dy / r
                else:
                    sx += dx / r
                    sy += dy / r
                pulls += 1
        if pulls == 0:  # no link the offset is on: offset_velocity's zeros
            g[Own.UX] += 0.0
            g[Own.UY] += 0.0
            continue
        c = -control.gain(mu, links) * b
        g[Own.UX] += c * sx
        g[Own.UY] += c * sy
