"""Channel model of the paper: outage probability (eq. 6, corrected) and index J (eq. 8).

Outage of a link of length ``r`` (m) under Rayleigh block fading, ``|h|^2 ~ Exp(1)``::

    P_out(r) = 1 - exp(-(2**delta - 1) / snr0 * (r / r0) ** nu_p)

The printed eq. (6) omits the ``1 -`` (it is the success probability); see SPEC 1.
The performance index of eq. (8), with the shape exponent ``nu_s`` kept apart from
the path-loss exponent ``nu_p``::

    J(r) = j_scale * [1 - exp(-(r/r_min)**nu_s)] * exp(-(r/r_x)**nu_s) * (1 - P_out(r))

``g(r)``, the first two factors, is the designer's trade-off between proximity and
range; it is known exactly. Only the last factor is a property of the channel and
has to be measured (Remark 2).

Each formula is written once, as a compiled scalar function (:func:`outage_at`,
:func:`shape_at`, :func:`index_at`) that the co-simulation's compiled tick calls;
the array functions (:func:`outage`, :func:`shape`, :func:`index`) apply the same
compiled code element by element, so every caller gets the same bits.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import numpy.typing as npt

from radios import _validate as v
from radios._jit import jit

ArrayLike = float | npt.NDArray[np.float64]


@dataclass(frozen=True)
class ChannelParams:
    """Parameters of eqs. (6)-(8). Distances in m, rates in bit/s/Hz.

    Defaults are the paper's Fig. 1 and Fig. 2 (r_min = 50), with J in percent
    (``j_scale = 100``: the reading that reproduces Fig. 5, SPEC 2.1).
    """

    delta: float = 2.0  #: rate threshold delta of the outage event, bit/s/Hz
    nu_p: float = 3.0  #: path-loss exponent of eq. (6)
    r0: float = 1.0  #: reference distance, m
    snr0: float = 1e7  #: SNR P0/sigma^2 at the reference distance (linear)
    r_min: float = 50.0  #: minimum preferred spacing of eq. (8), m
    r_x: float = 150.0  #: spacing of the worst tolerable outage, m
    nu_s: float = 4.0  #: shape exponent of eq. (8)
    j_scale: float = 100.0  #: scale factor on J (SPEC 2.1): 100 = J in percent, the project's reading; 1 = as printed

    def __post_init__(self) -> None:
        v.non_negative("channel.delta", self.delta)
        v.positive("channel.nu_p", self.nu_p)
        v.positive("channel.r0", self.r0)
        v.positive("channel.snr0", self.snr0)
        v.positive("channel.r_min", self.r_min)
        v.positive("channel.r_x", self.r_x)
        v.positive("channel.nu_s", self.nu_s)
        v.positive("channel.j_scale", self.j_scale)

    @property
    def outage_coeff(self) -> float:
        """c in P_out = 1 - exp(-c r^nu_p), with r in m."""
        return (2.0**self.delta - 1.0) / self.snr0 / self.r0**self.nu_p

    @cached_property
    def r_star(self) -> float:
        """argmax of J, m (see :func:`r_star`)."""
        return r_star(self)


def _check_r(r: ArrayLike) -> npt.NDArray[np.float64]:
    a = np.asarray(r, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"distance r must be finite, got {r!r}")
    if np.any(a <= 0.0):
        raise ValueError(f"distance r must be > 0 m, got {r!r}")
    return a


@jit
def outage_at(r: float, c: float, nu_p: float) -> float:
    """P_out(r) of corrected eq. (6) for a distance ``r`` (m) and ``c`` = :attr:`ChannelParams.outage_coeff`."""
    return -math.expm1(-c * r ** nu_p)


@jit
def success_at(r: float, c: float, nu_p: float) -> float:
    """1 - P_out(r): the last factor of eq. (8), ``r`` in m."""
    return math.exp(-c * r ** nu_p)


@jit
def shape_at(r: float, r_min: float, r_x: float, nu_s: float) -> float:
    """g(r): the first two factors of eq. (8), ``r`` in m."""
    return -math.expm1(-((r / r_min) ** nu_s)) * math.exp(-((r / r_x) ** nu_s))


@jit
def index_at(r: float, c: float, nu_p: float, r_min: float, r_x: float, nu_s: float,
             j_scale: float) -> float:
    """J(r) of eq. (8) times ``j_scale``, ``r`` in m."""
    return j_scale * shape_at(r, r_min, r_x, nu_s) * success_at(r, c, nu_p)


@jit
def _outage_array(r: np.ndarray, c: float, nu_p: float, out: np.ndarray) -> None:
    for k in range(r.shape[0]):
        out[k] = outage_at(r[k], c, nu_p)


@jit
def _shape_array(r: np.ndarray, r_min: float, r_x: float, nu_s: float, out: np.ndarray) -> None:
    for k in range(r.shape[0]):
        out[k] = shape_at(r[k], r_min, r_x, nu_s)


@jit
def _index_array(r: np.ndarray, c: float, nu_p: float, r_min: float, r_x: float, nu_s: float,
                 j_scale: float, out: np.ndarray) -> None:
    for k in range(r.shape[0]):
        out[k] = index_at(r[k], c, nu_p, r_min, r_x, nu_s, j_scale)


def _apply(r: ArrayLike, fill: Callable[[np.ndarray, np.ndarray], None]) -> npt.NDArray[np.float64]:
    a = _check_r(r)
    flat = np.ascontiguousarray(a, dtype=np.float64).reshape(-1)
    out = np.empty_like(flat)
    fill(flat, out)
    return out.reshape(a.shape)


def outage(r: ArrayLike, p: ChannelParams) -> npt.NDArray[np.float64]:
    """Outage probability P_out(r) of corrected eq. (6); ``r`` in m."""
    return _apply(r, lambda a, out: _outage_array(a, p.outage_coeff, p.nu_p, out))


def shape(r: ArrayLike, p: ChannelParams) -> npt.NDArray[np.float64]:
    """g(r): the first two (known) factors of eq. (8), without the J scale."""
    return _apply(r, lambda a, out: _shape_array(a, p.r_min, p.r_x, p.nu_s, out))


def index(r: ArrayLike, p: ChannelParams) -> npt.NDArray[np.float64]:
    """Performance index J(r) of eq. (8), times ``j_scale``."""
    return _apply(r, lambda a, out: _index_array(a, p.outage_coeff, p.nu_p, p.r_min, p.r_x, p.nu_s,
                                                 p.j_scale, out))


def index_kernel(p: ChannelParams) -> Callable[[npt.NDArray[np.float64], npt.NDArray[np.float64]], None]:
    """``fill(r, out)``: J(r) of eq. (8) times ``j_scale`` for each element of the 1-D
    float64 array ``r`` (m), written into ``out`` (same shape), the same compiled code
    as :func:`index` without its checks and allocations: for loops whose distances are
    known to be finite and > 0."""
    args = (p.outage_coeff, p.nu_p, p.r_min, p.r_x, p.nu_s, p.j_scale)

    def fill(r: npt.NDArray[np.float64], out: npt.NDArray[np.float64]) -> None:
        _index_array(r, *args, out)

    return fill


def _log_j_slope(r: float, p: ChannelParams) -> float:
    """d/dr log J(r): zero at the optimum, decreasing through it."""
    x = (r / p.r_min) ** p.nu_s
    # d/dr log(1 - exp(-x)) = nu_s/r * x/(e^x - 1), written so that it cannot overflow
    prox = p.nu_s / r * x * math.exp(-x) / -math.expm1(-x)
    rng = p.nu_s * (r / p.r_x) ** p.nu_s / r
    out = p.nu_p * p.outage_coeff * r**p.nu_p / r
    return prox - rng - out


def r_star(p: ChannelParams) -> float:
    """argmax of J, m, to 1e-9 m.

    log J is the sum of concave terms in log r on the paper's parameter range; its
    slope is found as the root of d/dr log J by Brent's method, bracketed between
    a point where J rises and one where it falls. When no bracket is found (an
    exotic parameter set) a bounded maximizer of J is used instead.
    """
    from scipy.optimize import brentq, minimize_scalar  # imported here: 0.35 s of CPU

    lo, hi = 1e-6 * p.r_min, 10.0 * max(p.r_x, p.r_min)
    try:
        if _log_j_slope(lo, p) > 0.0 > _log_j_slope(hi, p):
            return float(brentq(_log_j_slope, lo, hi, args=(p,), xtol=1e-12, rtol=1e-15))
    except (OverflowError, ZeroDivisionError):
        pass
    res = minimize_scalar(
        lambda r: -float(index(r, p)), bounds=(lo, hi), method="bounded", options={"xatol": 1e-9}
    )
    return float(res.x)


def r_x_from_zeta(zeta: float, p: ChannelParams) -> float:
    """Largest spacing whose outage is at most ``zeta`` (a probability), eq. (7), m."""
    z = v.open_unit("zeta", zeta)
    return float(p.r0 * (-math.log1p(-z) * p.snr0 / (2.0**p.delta - 1.0)) ** (1.0 / p.nu_p))


def index_derivatives(r: float, p: ChannelParams, h: float = 1e-2) -> tuple[float, float, float]:
    """J', J'', J''' at ``r`` by central differences of step ``h`` m (for SPEC 2.6)."""
    f = [float(index(r + k * h, p)) for k in (-2, -1, 0, 1, 2)]
    d1 = (f[3] - f[1]) / (2 * h)
    d2 = (f[3] - 2 * f[2] + f[1]) / h**2
    d3 = (f[4] - 2 * f[3] + 2 * f[1] - f[0]) / (2 * h**3)
    return d1, d2, d3


def es_bias(p: ChannelParams, a_eff: float) -> float:
    """Averaging prediction of the extremum seeker's offset r_hat - r*, m (SPEC 2.6)."""
    _, d2, d3 = index_derivatives(p.r_star, p)
    return -d3 * a_eff**2 / (8.0 * d2)
