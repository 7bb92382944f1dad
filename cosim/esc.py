"""Per-link extremum seeker of eq. (11), as a pure step function.

State per link: the estimate ``r_hat`` (m), the filtered gradient ``xi`` and the
mean ``eta`` of J. With the dither ``d(t) = a sin(omega0 t)`` (m)::

    r_hat' = k xi
    xi'    = -omega_l xi + omega_l (J - eta) d(t)
    eta'   = -omega_h eta + omega_h J

stepped by forward Euler over ``dt``. ``r_hat`` is kept within
``[rhat_min, rhat_max]`` (anti-windup: ``xi`` may not push it further against a
bound). The step knows nothing of the network or of SimPy; :func:`step_link` is
the compiled scalar form the agents use, :func:`step` the array form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from radios._kernels import jit

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class EscParams:
    omega0: float = 400.0  #: dither frequency, rad/s
    a: float = 0.5  #: dither amplitude, m
    k: float = 55.0  #: integrator gain, m / (s * J)
    omega_l: float = 4.0  #: gradient low-pass corner, rad/s
    omega_h: float = 25.0  #: mean filter corner, rad/s
    rhat_min: float = 1.0  #: m
    rhat_max: float = 450.0  #: m

    def dither(self, t: float) -> float:
        """a sin(omega0 t), m, at time ``t`` (s)."""
        return self.a * math.sin(self.omega0 * t)

    def array(self) -> Array:
        return np.array([self.omega0, self.a, self.k, self.omega_l, self.omega_h,
                         self.rhat_min, self.rhat_max], dtype=np.float64)


@dataclass(frozen=True)
class EscState:
    r_hat: Array
    xi: Array
    eta: Array


@jit
def step_link(r_hat: float, xi: float, eta: float, j: float, d: float, dt: float,
              k: float, omega_l: float, omega_h: float, lo: float, hi: float
              ) -> tuple[float, float, float]:
    """One Euler step of one link; ``d`` = a sin(omega0 t) is the demodulating dither (m)."""
    xi_n = xi + dt * omega_l * ((j - eta) * d - xi)
    eta_n = eta + dt * omega_h * (j - eta)
    r_n = r_hat + dt * k * xi
    if r_n < lo:
        r_n = lo
        if xi_n < 0.0:
            xi_n = 0.0
    elif r_n > hi:
        r_n = hi
        if xi_n > 0.0:
            xi_n = 0.0
    return r_n, xi_n, eta_n


def born(r: Array, j: Array) -> EscState:
    """State of links born now at spacing ``r`` (m) with index ``j`` (SPEC 2.3)."""
    r = np.asarray(r, dtype=np.float64)
    return EscState(r.copy(), np.zeros_like(r), np.asarray(j, dtype=np.float64).copy())


def step(s: EscState, j: Array, t: float, dt: float, p: EscParams) -> EscState:
    """Advance every link by ``dt`` (s) given the measured index ``j`` at time ``t`` (s)."""
    d = p.dither(t)
    out = [step_link(float(r), float(x), float(e), float(jj), d, dt, p.k, p.omega_l, p.omega_h,
                     p.rhat_min, p.rhat_max)
           for r, x, e, jj in zip(s.r_hat, s.xi, s.eta, np.asarray(j, dtype=np.float64), strict=True)]
    if not out:
        return EscState(np.zeros(0), np.zeros(0), np.zeros(0))
    a = np.array(out)
    return EscState(a[:, 0], a[:, 1], a[:, 2])
