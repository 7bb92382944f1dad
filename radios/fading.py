"""Clarke fading: a complex gain per link that is a pure function of ``(seed, link, t)``.

The gain of the unordered link {a, b} at time ``t`` (s) is ``h(t) = Y_I(t) + j Y_Q(t)``
with ``Y = g(X)``, ``X`` an improved Jakes sum of sinusoids (Zheng and Xiao, IEEE Comm.
Letters 6(6), 2002) of ``M`` terms per quadrature,

    X_I(t) = M^(-1/2) sum_m cos(2 pi (f_D cos(alpha_m) t + phi_m)),
    X_Q(t) = M^(-1/2) sum_m cos(2 pi (f_D sin(alpha_m) t + psi_m)),
    alpha_m = (2 pi m - pi + theta) / (4 M),  m = 1..M,

(phases in turns) with ``theta`` uniform on [-pi, pi) and ``phi_m``, ``psi_m`` uniform
on [0, 1), all drawn per link from :mod:`radios.rng`, and ``g`` the map that takes
the law of ``X`` (a normalised sum of M arcsine variables, of variance 1/2) to the
normal law of variance 1/2 (:func:`gaussian_map`).

So ``E[h(t + tau) h*(t)] = J0(2 pi f_D tau)`` over the links at any lag ``tau`` in
seconds, whatever the beacon rate, and ``|h|^2`` is Exp(1) at every instant (the
outage probability is ``P_out(r)`` at every distance); ``h_ab = h_ba``; no state (a
link's terms are tabled on first use, from the same draws in any order). The
derivation, the limits and the tests: ``radios/FADING.md``. Cost: 2 M cosines per
(packet, receiver) pair, compiled to vector code (:func:`radios._fading_kernel.cos_turns`),
and a table of 4 M numbers per link. M = 16 by default (at least 8).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import numpy.typing as npt
from scipy.special import j0, ndtri

from radios import _fading_kernel as FK
from radios import _validate as v
from radios import rng

#: intervals of the table of :func:`gaussian_map` over [0, sqrt(M)]
MAP_INTERVALS = 8192
#: smallest tail probability mapped (the law of X is known to about 1e-16)
MAP_TAIL = 1e-14


@functools.lru_cache(maxsize=8)
def gaussian_map(terms: int) -> tuple[npt.NDArray[np.float64], float]:
    """``(g, ginv)``: the normal quantile (variance 1/2) of ``X = M^(-1/2) sum_m
    cos(2 pi U_m)`` (``U_m`` iid uniform, M = ``terms``) at ``x = i / ginv``, i = 0 ..
    :data:`MAP_INTERVALS`, over the support [0, sqrt(M)] (``g`` is odd).

    The law of X has the characteristic function ``J0(s / sqrt(M))^M`` and the support
    [-sqrt(M), sqrt(M)], so with any period ``P >= 2 sqrt(M)`` its Fourier series is
    exact: ``P(X > x) = 1/2 - x/P - sum_k J0(2 pi k / (P sqrt(M)))^M sin(2 pi k x/P)/(pi
    k)``, summed by one FFT until the terms are below 1e-17 (they fall as
    ``k^(-M/2)``). Tail probabilities below :data:`MAP_TAIL` are mapped as that.
    """
    m = v.positive_int("fading.terms", terms)
    half = math.sqrt(m)
    period = 2.5 * half
    # |J0(y)| <= sqrt(2 / (pi y)): the terms are below 1e-17 from y = (2/pi) 10^(34/M)
    y_max = max((2.0 / math.pi) * 10.0 ** (34.0 / m), 50.0)
    k_max = math.ceil(y_max * period * half / (2.0 * math.pi))
    step = max(1, math.ceil(2 * (k_max + 1) / (2.5 * MAP_INTERVALS)))
    n_fft = round(2.5 * MAP_INTERVALS) * step  # x_j = j period / n_fft; the table takes every step-th
    k = np.arange(1, n_fft // 2)
    coef = np.zeros(n_fft)
    coef[1 : n_fft // 2] = j0(2.0 * math.pi * k / (period * half)) ** m / (math.pi * k)
    series = np.fft.ifft(coef).imag[: MAP_INTERVALS * step + 1 : step] * n_fft  # sum_k c_k sin(2 pi k j / n)
    x = np.arange(MAP_INTERVALS + 1) * (half / MAP_INTERVALS)
    tail = np.maximum(0.5 - x / period - series, MAP_TAIL)
    g = np.maximum.accumulate(-ndtri(np.minimum(tail, 0.5)) / math.sqrt(2.0))
    g[0] = 0.0
    return np.ascontiguousarray(g), MAP_INTERVALS / half


#: ``fd`` of a radio without Clarke fading (no links: never evaluated)
NO_FADING = (np.zeros(2), np.zeros((0, 4, 8)), np.zeros(0, dtype=np.uint8), np.zeros(2), np.zeros((2, 8)))


class FadingField:
    """The Clarke fading of every link of ``n_agents`` agents under one seed:
    ``doppler_hz`` (Hz), ``terms`` sinusoids per quadrature (see the module)."""

    def __init__(self, doppler_hz: float, terms: int, seed: int, n_agents: int) -> None:
        v.non_negative("fading.doppler_hz", doppler_hz)
        v.positive_int("n_agents", n_agents)
        g, ginv = gaussian_map(terms)
        links = max(n_agents * (n_agents - 1) // 2, 1)
        self.prefix = rng.prefix_table(seed, n_agents)
        # zeros are committed lazily: a large team pays for the links it uses
        self._fd = (np.array([float(doppler_hz), ginv]), np.zeros((links, 4, terms)),
                    np.zeros(links, dtype=np.uint8), g, np.empty((2, terms)))

    @property
    def kernel_args(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.uint8],
                                   npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """``fd`` of :func:`radios._fading_kernel.fading_gain` (tables filled in place), with
        :attr:`prefix` (those of the radio of the same seed)."""
        return self._fd

    def gain(self, a: npt.ArrayLike, b: npt.ArrayLike, t: npt.ArrayLike) -> npt.NDArray[np.complex128]:
        """Complex gain of each link ``a[k]``-``b[k]`` at time ``t[k]`` (s); arguments
        broadcast. ``E|h|^2 = 1``; the same for (a, b) and (b, a)."""
        aa, bb, tt = np.broadcast_arrays(np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64),
                                         np.asarray(t, dtype=np.float64))
        out = np.empty((aa.size, 2))
        FK.fading_gains(self.prefix, self._fd, np.ascontiguousarray(aa.ravel()),
                       np.ascontiguousarray(bb.ravel()), np.ascontiguousarray(tt.ravel()), out)
        return (out[:, 0] + 1j * out[:, 1]).reshape(aa.shape)
