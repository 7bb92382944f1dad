"""Formation controllers: from an agent's :class:`~cosim.model.observe.Observation` to
its velocity command (m/s).

One interface (:class:`Controller`): ``command(obs) -> (ux, uy)``. A controller that
is numba-compatible may instead set the class attribute ``jit = True`` and give a
static ``law(t, own, nbrs, p) -> (ux, uy)`` on the observation's arrays and its own
float64 parameter vector ``p`` (an attribute of the instance): the registry compiles
``law`` once per class (:mod:`cosim.model.components`).

* ``paper``: eq. (10) (:mod:`cosim.model.control`). The built-in one is computed inside
  the agents' compiled tick, as it always was; :class:`Paper` is the same law written
  against the observation, in plain Python, for reference and for the benchmark of a
  user-written controller (its runs equal the built-in ones).
* ``potential``: :class:`Potential`, a gradient law on a potential that preserves
  connectivity, after M. Ji and M. Egerstedt, "Distributed coordination control of
  multiagent systems while preserving connectedness", IEEE Trans. Robotics 23(4),
  693-703, 2007: their edge tension ``||l_ij||^2 / (Delta - ||l_ij||)`` in its distance
  form about the commanded spacing ``r_c`` (the seeker's ``r_hat`` plus the dither),
  ``V(r) = (Delta - r_c) (r - r_c)^2 / (2 (Delta - r))``, whose gradient grows without
  bound as a link stretches to the connectivity range ``Delta``. Scaled so that near
  ``r_c`` each link pulls as in eq. (10) (``V'(r) ~ r - r_c``), so that the seeker's
  tuning and its phase compensation carry over.
"""

from __future__ import annotations

import math
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from cosim.jit import jit
from cosim.model import control as C
from cosim.model.observe import Nbr, Observation, OwnCol

Array = npt.NDArray[np.float64]


@runtime_checkable
class Controller(Protocol):
    """A formation controller (see the module's docstring)."""

    def command(self, obs: Observation) -> tuple[float, float]:
        """The velocity command (m/s) of the observing agent."""
        ...


class Paper:
    """Eq. (10) on the observation, in plain Python (the built-in ``paper`` runs the same
    law compiled, inside the tick): ``mu / (1 + |N_i|) sum_j (1 - r_c / r_ij) (x_j - x_i)``."""

    def __init__(self, mu: float = C.ControlParams.mu) -> None:
        self.mu = float(mu)  #: gain, 1/s

    def command(self, obs: Observation) -> tuple[float, float]:
        xi, yi = obs.own[OwnCol.X], obs.own[OwnCol.Y]
        ux = uy = 0.0
        n = 0
        for row in obs.nbrs:
            if row[Nbr.LINK] == 0.0:
                continue
            n += 1
            px, py = C.link_pull(xi, yi, row[Nbr.PX], row[Nbr.PY], row[Nbr.R_CMD])
            ux += px
            uy += py
        g = C.gain(self.mu, n)
        return g * ux, g * uy


@jit
def potential_pull(r: float, r_c: float, delta: float) -> float:
    """-dV/dr of :class:`Potential`'s edge tension at spacing ``r`` (m), cut to
    ``+- delta`` (m) where the tension becomes steep (at ``r`` near ``delta``)."""
    if r_c >= delta:
        return r - r_c
    if r >= delta:
        return delta
    f = (r - r_c) * (2.0 * delta - r - r_c) * (delta - r_c) / (2.0 * (delta - r) ** 2)
    return min(max(f, -delta), delta)


@jit
def potential_law(t: float, own: np.ndarray, nbrs: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    """:class:`Potential`'s command; ``p = (mu, delta)``."""
    xi, yi = own[0], own[1]
    ux = 0.0
    uy = 0.0
    n = 0
    for q in range(nbrs.shape[0]):
        if nbrs[q, Nbr.LINK] == 0.0:
            continue
        n += 1
        dx = nbrs[q, Nbr.PX] - xi
        dy = nbrs[q, Nbr.PY] - yi
        r = max(math.sqrt(dx * dx + dy * dy), 1e-9)
        f = potential_pull(r, nbrs[q, Nbr.R_CMD], p[1])
        ux += f * dx / r
        uy += f * dy / r
    g = p[0] / (1.0 + n)
    return g * ux, g * uy


class Potential:
    """Ji and Egerstedt's connectedness-preserving gradient law, in distance form about
    the commanded spacing (the module's docstring). ``mu``: gain, 1/s (each link weighted
    ``1 / (1 + |N_i|)`` as in eq. (10)); ``range``: the connectivity range Delta, m."""

    jit: ClassVar[bool] = True
    law = staticmethod(potential_law)

    def __init__(self, mu: float = C.ControlParams.mu, range: float = 100.0) -> None:
        if not (mu > 0 and range > 0):
            raise ValueError(f"potential controller: mu and range must be > 0, got {mu!r}, {range!r}")
        self.p = np.array([float(mu), float(range)])

    def command(self, obs: Observation) -> tuple[float, float]:
        return potential_law(obs.t, obs.own, obs.nbrs, self.p)  # type: ignore[no-any-return]


def pulls(law: str, r: Array, r_c: float, delta: float = math.inf) -> Array:
    """Each link's signed pull (m) at spacings ``r`` (m) towards ``r_c`` (m): ``paper``
    ``r - r_c``; ``potential`` Ji and Egerstedt's (``delta``: the range, m)."""
    if law == "paper":
        return np.asarray(r - r_c)
    return np.array([potential_pull(float(x), r_c, delta) for x in r])
