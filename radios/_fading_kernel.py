"""Clarke fading, compiled: the gain of a link at a time as a sum of sinusoids mapped to
normal quadratures (the model and its equations: :mod:`radios.fading`, ``radios/FADING.md``).

The gain is a pure function of ``(seed, lower id, higher id, t)``; a link's terms are
drawn on its first use into a table, from the same draws in any order.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from radios._draw_kernel import S_FADING_PHASE_I, S_FADING_PHASE_Q, S_FADING_THETA, link_unit
from radios._jit import jit, jit_inline


@jit
def link_index(lo: int, hi: int, n: int) -> int:
    """Row of the unordered link lo < hi among the n (n - 1) / 2 links."""
    return lo * n - lo * (lo + 1) // 2 + (hi - lo - 1)


@jit_inline
def cos_turns(u: float) -> float:
    """cos(2 pi u) for a phase ``u`` in turns, to 1e-12: reduced to a quarter turn and
    a Taylor polynomial of degree 16 there. Unlike a call of the C library's cosine it
    compiles to straight-line code that numba vectorises over the terms of a sum."""
    a = abs(u - math.floor(u + 0.5))  # [0, 1/2]
    flip = a > 0.25
    x = 2.0 * math.pi * (0.5 - a if flip else a)  # [0, pi/2]
    x2 = x * x
    c = 1.0 + x2 * (-1.0 / 2 + x2 * (1.0 / 24 + x2 * (-1.0 / 720 + x2 * (1.0 / 40320 + x2 * (
        -1.0 / 3628800 + x2 * (1.0 / 479001600 + x2 * (-1.0 / 87178291200 + x2 / 20922789888000)))))))
    return -c if flip else c


@jit
def fill_fading_link(zl: np.uint64, rows: np.ndarray) -> None:
    """Terms of the link lo < hi (:func:`fading_gain`) from its hash prefix ``zl``
    (``prefix[lo, hi]``): ``rows`` (4, M) = cos alpha_m, sin alpha_m, the in-phase and
    the quadrature phase (turns) of each term m, with alpha_m = (2 pi (m + 1) - pi +
    theta) / (4 M); theta and the phases are the link's draws (seed, lo, hi, m,
    FADING_*), uniform on [-pi, pi) and [0, 1)."""
    m_terms = rows.shape[1]
    theta = 2.0 * math.pi * link_unit(zl, 0, S_FADING_THETA) - math.pi
    for m in range(m_terms):
        alpha = (2.0 * math.pi * (m + 1) - math.pi + theta) / (4.0 * m_terms)
        rows[0, m] = math.cos(alpha)
        rows[1, m] = math.sin(alpha)
        rows[2, m] = link_unit(zl, m, S_FADING_PHASE_I)
        rows[3, m] = link_unit(zl, m, S_FADING_PHASE_Q)


@jit_inline
def gaussianise(x: float, gmap: np.ndarray, ginv: float) -> float:
    """The normal quantile (variance 1/2) of the sum-of-sinusoids quadrature ``x``:
    ``gmap`` holds it at ``|x| = i / ginv`` (:func:`radios.fading.gaussian_map`), odd."""
    a = abs(x) * ginv
    i = int(a)
    if i >= gmap.shape[0] - 1:
        y = gmap[gmap.shape[0] - 1]
    else:
        y = gmap[i] + (a - i) * (gmap[i + 1] - gmap[i])
    return y if x >= 0.0 else -y


@jit
def fading_gain(prefix: np.ndarray, fd: Any, a: int, b: int, t: float) -> tuple[float, float]:
    """Complex gain (in-phase, quadrature) of the link a-b at time ``t`` (s): Clarke's
    fading as an improved Jakes (Zheng-Xiao) sum of sinusoids, each quadrature mapped
    to its normal quantile (:mod:`radios.fading`). ``prefix``: the hash prefixes
    (:func:`radios.rng.prefix_table`); ``fd`` = (par, table, ready, gmap, scratch):
    ``par`` = (doppler (Hz), 1 / the map's step), ``table`` (links, 4, M) the terms
    of each link, drawn on first use (``ready``), ``gmap`` the normal map, ``scratch``
    (2, M). Reciprocal: a-b and b-a are the same link. An agent to itself has 1."""
    par, table, ready, gmap, buf = fd
    if a == b:
        return 1.0, 0.0
    lo, hi = (a, b) if a < b else (b, a)
    row = link_index(lo, hi, prefix.shape[0])
    if ready[row] == 0:
        fill_fading_link(prefix[lo, hi], table[row])
        ready[row] = 1
    m_terms = table.shape[2]
    ft = par[0] * t
    for m in range(m_terms):  # vectorised: no call, no reduction
        buf[0, m] = cos_turns(table[row, 0, m] * ft + table[row, 2, m])
    for m in range(m_terms):
        buf[1, m] = cos_turns(table[row, 1, m] * ft + table[row, 3, m])
    xi = 0.0
    for m in range(m_terms):
        xi += buf[0, m]
    xq = 0.0
    for m in range(m_terms):
        xq += buf[1, m]
    norm = 1.0 / math.sqrt(m_terms)
    return gaussianise(xi * norm, gmap, par[1]), gaussianise(xq * norm, gmap, par[1])


@jit_inline
def fading_power(prefix: np.ndarray, fd: Any, a: int, b: int, t: float) -> float:
    """|h|^2 of the link a-b at time ``t`` (s) (:func:`fading_gain`): Exp(1)."""
    gi, gq = fading_gain(prefix, fd, a, b, t)
    return gi * gi + gq * gq


@jit
def fading_gains(prefix: np.ndarray, fd: Any, a: np.ndarray, b: np.ndarray, t: np.ndarray,
                 out: np.ndarray) -> None:
    """:func:`fading_gain` of each link a[k]-b[k] at t[k] (s) into ``out`` (k, 2)."""
    for k in range(a.shape[0]):
        out[k, 0], out[k, 1] = fading_gain(prefix, fd, a[k], b[k], t[k])

