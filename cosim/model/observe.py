"""What a component may know: an agent's :class:`Observation` at one control tick.

Built only from what the agent has from its own sensors and from the packets it
received: its own position, velocity and body state; per sender heard within the hold,
the last beacon's reported position and velocity and that beacon's age; the agent's own
estimates of the link (outage estimate, J, the seeker's ``r_hat`` and the commanded
spacing ``r_hat + a sin(omega t)``, the link flag); the time.

The contract is enforced, not advised: :func:`observe` copies the allowed columns of the
agent's slot table (never :attr:`cosim.model.tick.Slot.TX` / ``TY``, the true positions
that beacon rows carry for the emulation alone) into fresh arrays marked read-only; the
:class:`Observation` is frozen and slotted and holds nothing else, so a component
receives no reference to the agent, its tables, the medium or the simulation.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import numpy.typing as npt

from cosim.jit import jit
from cosim.model import tick as K
from cosim.model.tick import Own, Slot
from radios import kernels as E

Array = npt.NDArray[np.float64]


class Nbr(IntEnum):
    """Columns of :attr:`Observation.nbrs`, one row per sender heard within the hold."""

    SENDER = 0  #: its id
    X = 1  #: position reported in its last beacon, m
    Y = 2
    VX = 3  #: velocity reported in its last beacon, m/s
    VY = 4
    AGE = 5  #: that beacon's age, t - its send time, s (the sender's clock)
    PX = 6  #: where the agent places it now (extrapolated by its velocity if control.extrapolate), m
    PY = 7
    DIST = 8  #: distance to (PX, PY), m
    LINK = 9  #: 1 while it is a neighbour, else 0
    OUTAGE = 10  #: the link's outage estimate
    J = 11  #: the link's last measured J
    R_HAT = 12  #: the seeker's estimate of the optimal spacing, m
    R_CMD = 13  #: a link's commanded spacing this tick, r_hat + a sin(omega t), m (r_hat before the seeker's step: what eq. 10 steers to); r_hat if not a link
    FRESH = 14  #: 1: heard within the timeout; 0: a link held through a fade


NBR_WIDTH = len(Nbr)


class OwnCol(IntEnum):
    """Columns of :attr:`Observation.own`."""

    X = 0  #: its position, m
    Y = 1
    VX = 2  #: its velocity, m/s
    VY = 3


@jit
def nbr_rows(G: np.ndarray, S: np.ndarray, Ob: np.ndarray, pa: np.ndarray, ep: np.ndarray,
             t: float) -> np.ndarray:
    """The observation's table: the allowed columns of the slots heard within the hold."""
    ns = int(G[Own.SLOTS])
    k = 0
    for s in range(ns):
        if S[s, Slot.CANDIDATE] > 0:
            k += 1
    out = np.empty((k, NBR_WIDTH))
    q = 0
    for s in range(ns):
        if S[s, Slot.CANDIDATE] == 0:
            continue
        out[q, Nbr.SENDER] = S[s, Slot.SENDER]
        out[q, Nbr.X] = S[s, Slot.X]
        out[q, Nbr.Y] = S[s, Slot.Y]
        out[q, Nbr.VX] = S[s, Slot.VX]
        out[q, Nbr.VY] = S[s, Slot.VY]
        out[q, Nbr.AGE] = t - S[s, Slot.T_SEND]
        out[q, Nbr.PX] = S[s, Slot.PX]
        out[q, Nbr.PY] = S[s, Slot.PY]
        out[q, Nbr.DIST] = S[s, Slot.DIST]
        link = S[s, Slot.LINK] > 0
        out[q, Nbr.LINK] = 1.0 if link else 0.0
        out[q, Nbr.OUTAGE] = E.est_value(Ob[s], ep)
        out[q, Nbr.J] = S[s, Slot.J]
        out[q, Nbr.R_HAT] = S[s, K.R_HAT]
        out[q, Nbr.R_CMD] = S[s, Slot.R_CMD] if link else S[s, K.R_HAT]
        out[q, Nbr.FRESH] = 1.0 if S[s, Slot.CANDIDATE] == 1.0 else 0.0
        q += 1
    return out


def _frozen(a: Array) -> Array:
    a.setflags(write=False)
    return a


@dataclass(frozen=True, slots=True)
class Observation:
    """One agent's view at time ``t`` (s): ``own`` (:class:`OwnCol`: its position, m, and
    velocity, m/s), ``state`` (its body's state vector, :mod:`cosim.model.dynamics`; its
    position alone for ``single``), ``nbrs`` (:class:`Nbr`, one row per sender heard,
    in the order first heard), ``agent`` (its own id). Every array is a read-only copy."""

    t: float
    agent: int
    own: Array
    state: Array
    nbrs: Array

    @property
    def links(self) -> Array:
        """The rows of ``nbrs`` that are neighbours now (a read-only copy)."""
        return _frozen(self.nbrs[self.nbrs[:, Nbr.LINK] > 0])

    @property
    def position(self) -> Array:
        """Its own position (2,), m."""
        return self.own[OwnCol.X:OwnCol.Y + 1]


def observe(agent: int, G: Array, S: Array, Ob: Array, pa: Array, ep: Array, t: float,
            own: tuple[float, float, float, float], state: Array) -> Observation:
    """The :class:`Observation` of the agent whose tables are ``G, S, Ob`` at ``t`` (s),
    after its tick; ``own``: its position (m) and velocity (m/s); ``state``: its body's."""
    return Observation(t=float(t), agent=int(agent), own=_frozen(np.array(own, dtype=np.float64)),
                       state=_frozen(np.array(state, dtype=np.float64)), nbrs=_frozen(nbr_rows(G, S, Ob, pa, ep, t)))
