"""Cooperative control law of eq. (10), as a pure function.

    u_i = mu * sum_j d_ij (1 - (r_hat_ij + a sin(omega0 t)) / r_ij) (x_j - x_i)
    d_ij = 1 / (1 + |N_i|)     (s_ii = 1: the agent counts itself; alpha = 1)

Attractive when the spacing exceeds the commanded one, repulsive inside it.
Positions in m, velocities in m/s. :func:`link_pull` and :func:`gain` are the
compiled pieces the agents' tick uses; :func:`velocity` is the array form.
The true spacing follows the commanded one through a first-order lag of
bandwidth about ``mu (d_ij + d_ji) ~ 2 mu / (1 + |N_i|)`` rad/s (:func:`bandwidth`),
which is what the extremum seeker's automatic phase compensates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from cosim.jit import jit

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ControlParams:
    mu: float = 50.0  #: gain, 1/s


@jit
def gain(mu: float, links: int) -> float:
    """mu d_ij = mu / (1 + |N_i|), 1/s: the weight of each link's pull."""
    return mu / (1.0 + links)


@jit
def bandwidth(mu: float, links: int) -> float:
    """About 2 mu / (1 + |N_i|), rad/s: how fast a link's spacing follows its command."""
    return 2.0 * mu / (1.0 + links)


@jit
def link_pull_3d(xi: float, yi: float, zi: float, xj: float, yj: float, zj: float, r_cmd: float
                 ) -> tuple[float, float, float]:
    """(1 - r_cmd / r_ij) (x_j - x_i): one link's term in space, m. The law is a vector
    law: in the plane (``zi = zj = 0``) it is :func:`link_pull`, bit for bit."""
    dx = xj - xi
    dy = yj - yi
    dz = zj - zi
    r = math.sqrt(dx * dx + dy * dy + dz * dz)
    if r < 1e-9:
        r = 1e-9
    w = 1.0 - r_cmd / r
    return w * dx, w * dy, w * dz


@jit
def link_pull(xi: float, yi: float, xj: float, yj: float, r_cmd: float) -> tuple[float, float]:
    """(1 - r_cmd / r_ij) (x_j - x_i): one link's term in the plane, m."""
    px, py, _ = link_pull_3d(xi, yi, 0.0, xj, yj, 0.0, r_cmd)
    return px, py


def velocity(x_i: Array, x_nbrs: Array, r_cmd: Array, p: ControlParams) -> Array:
    """u_i (m/s) for agent at ``x_i`` (2,) with neighbours ``x_nbrs`` (k, 2) and
    commanded spacings ``r_cmd`` (k,) = r_hat + dither, m."""
    k = x_nbrs.shape[0]
    ux = uy = 0.0
    for q in range(k):
        px, py = link_pull(float(x_i[0]), float(x_i[1]), float(x_nbrs[q, 0]), float(x_nbrs[q, 1]),
                           float(r_cmd[q]))
        ux += px
        uy += py
    g = gain(p.mu, k)
    return np.array([g * ux, g * uy])


def offset_velocity(x_i: Array, x_nbrs: Array, offset: float, p: ControlParams, links: int | None = None) -> Array:
    """What adding ``offset`` (m) to the commanded spacing of the links to ``x_nbrs`` (k, 2)
    adds to u_i (m/s), for agent at ``x_i`` (2,) with ``links`` links in all (default k; a
    link the seeker does not run on, ``neighbours.seek``, is commanded at its spacing and
    carries no offset, but counts in the gain): eq. (10) is linear in the command, so it is
    ``-mu d_ij offset sum_j (x_j - x_i) / r_ij``."""
    k = x_nbrs.shape[0]
    if k == 0:
        return np.zeros(2)
    d = x_nbrs - x_i
    r = np.maximum(np.sqrt((d * d).sum(axis=1)), 1e-9)
    return np.asarray(-gain(p.mu, k if links is None else links) * offset * (d / r[:, None]).sum(axis=0))
