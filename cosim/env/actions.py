"""What an agent's action does, and the checks every action passes first.

Two kinds (the environment's ``action`` flag), each a Box:

* ``velocity``: (2,) the velocity command (m/s) the agent holds for the whole step, in
  place of its control law's (eq. 10); each component within ``max_speed``;
* ``rhat_bias``: (1,) an offset (m) added to the r_hat of every one of its links in its
  control law, within ``max_bias``: it commands the spacings ``r_hat + b + a sin w0 t``.
  The extremum seekers go on as they are (with J from the model they still find r*, so
  the spacings settle near r* + b; with J measured at the true spacing they see the offset
  and work against it). A zero bias is the paper's controller, to the bit.

The kernel calls :meth:`Actions.__call__` after every control tick of every agent (its
override hook, :data:`cosim.sim.agent.Override`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.model import control
from cosim.model.components import is_real
from cosim.sim.agent import Agent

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

    def clear(self) -> None:
        """No action (a new episode)."""
        self.value[:] = 0.0

    def set(self, actions: Mapping[str, Any], names: Sequence[str], ids: Mapping[str, int]) -> None:
        """Take one action per agent of ``names`` (the live ones): checked, then clipped to
        the action space."""
        unknown = sorted(set(actions) - set(names), key=str)
        if unknown:
            raise EnvError(f"cosim.env: actions has {unknown[0]!r}, which is not a live agent; live: {list(names)}")
        missing = [a for a in names if a not in actions]
        if missing:
            raise EnvError(f"cosim.env: actions has no action for {missing[0]!r} (every live agent needs one)")
        checked = [(ids[name], self._checked(name, actions[name])) for name in names]  # all, before any is taken
        for i, v in checked:
            self.value[i] = np.clip(v, -self.limit, self.limit)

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

    def __call__(self, agent: Agent, tick: int) -> None:
        """The override: after the agent's control tick, put its action in force."""
        v = self.value[agent.id]
        if self.mode == "velocity":
            agent.velocity[:] = v
        elif v[0] != 0.0:
            h = agent.heard()
            agent.velocity[:] += control.offset_velocity(agent.position, h.used[h.link], float(v[0]),
                                                         self._control)
