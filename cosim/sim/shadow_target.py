"""With shadowing, the optimum a link's seeker can see: ``r*_seen`` (``radio.shadowing.seen``).

The shadowing of a link is a field of both ends' positions (:mod:`radios.shadowing`), so J
from packets at spacing ``x`` is, with the fast fading averaged out,

    J_S(x) = g(x) exp(-c x^nu_p 10^(-S(x)/10)),

S(x) the link's shadowing (dB) with its ends at ``x`` apart on the line through their
current places, about their midpoint (both ends carry the link's dither, with the same
frequency and phase: :func:`cosim.model.tick.link_omega`, so the dither stretches the link
about its midpoint). The seeker correlates J with ``sin`` of its dither (or, for the
``regress`` and ``normalised`` seekers, regresses J on the spacing over the dither's swing):
it stops where ``<J_S(r + a sin th) sin th>_th = 0``, and by parts

    <J_S(r + a sin th) sin th>_th = a <J_S'(r + a sin th) cos^2 th>_th = (d/dr) int J_S(r + y) w_a(y) dy

with ``w_a(y) = (2 / (pi a^2)) sqrt(a^2 - y^2)``, the semicircle over the swing [-a, a]: a
link held still converges to the argmax of J averaged over the dither's swing with the
semicircle's weights. The estimator's memory adds nothing to that to first order: it
low-passes J and the spacing it is regressed on alike (``j_lag``), the same gain on the first
harmonic of both, so their ratio, the gradient's sign, and its zero are the same. But a link
is not held still: its ends also carry the dithers of their other links (other frequencies)
and the team's drift, which move its midpoint, and the field with it (1 m of each end moves
S by 0.44 sigma at d_corr = 20 m); the seeker's integrator averages the gradients of the
places it visits. So the target is

    r*_seen(t) = argmax_r  mean over the samples k in (t - W, t] of (J_S,k * w_a)(r),

J_S,k the link's J along its line at sample k, W = :data:`WINDOW_S` (2 s, the window of the
dither-free tail means: 6 periods of a 20 rad/s dither): **the optimum of J averaged over
the dither's swing and over the places the link visited in the last 2 s**, which this module
computes from the run's true field. Without shadowing (S = 0) r*_seen = r*; with S constant
along the line and in time, the link's own optimum (:func:`cosim.sim.summary.own_optimum`).

Measured over time: at the samples of the last third of the run (at most
:data:`MAX_SAMPLES` of them, evenly strided, and the last), each link (ordered pair: both
ends' estimates) against ``r*_seen`` at that sample; per link the median of
``|r_hat - r*_seen| / r*_seen`` over its samples there, then the median and the largest
over the links alive and sought at the end.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.sim.metrics import TAIL_S
from radios.channel import ChannelParams, shape

MAX_SAMPLES = 200  #: samples of the last third the target is computed at (strided), at most
STEP_M = 0.1  #: the grid of spacings J_S is evaluated on, m
GRID_M = (20.0, 160.0)  #: the spacings J_S is evaluated over, m (r* of any link within, by far)
#: the places a link's target is averaged over: those of the last WINDOW_S s (the window of
#: the dither-free tail means, :data:`cosim.sim.metrics.TAIL_S`)
WINDOW_S = TAIL_S

#: S (dB) of links i[k]-j[k] with ends at pa[k], pb[k] (:meth:`radios.ShadowField.db`)
ShadowDb = Callable[[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64],
                     npt.NDArray[np.float64]], npt.NDArray[np.float64]]


def semicircle(a: float, step: float = STEP_M) -> npt.NDArray[np.float64]:
    """The weights w_a(y) of the dither's swing on the grid y = -a..a of ``step`` (m), summing to 1."""
    half = round(a / step)
    y = np.arange(-half, half + 1) * step
    w = np.sqrt(np.clip(a * a - y * y, 0.0, None))
    if w.sum() == 0.0:  # no dither (a = 0): J at the spacing itself
        w = np.ones(1)
    return w / w.sum()


def swing_curves(ch: ChannelParams, s_db: npt.NDArray[np.float64], x: npt.NDArray[np.float64],
                 a: float) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """J_S of each row of ``s_db`` ((L, X) shadowing, dB, of L links at the spacings ``x``: m,
    a grid of step :data:`STEP_M`) averaged over the dither's swing of amplitude ``a`` (m,
    :func:`semicircle`): (L, X') curves (J in the channel's ``g`` units) at the spacings ``xs``
    (m, the grid less ``a`` at each end)."""
    j = shape(x, ch)[None, :] * np.exp(-ch.outage_coeff * x[None, :] ** ch.nu_p * 10.0 ** (-s_db / 10.0))
    w = semicircle(a, float(x[1] - x[0]))
    h = w.size // 2
    sm = np.apply_along_axis(np.convolve, 1, j, w, mode="valid")  # sm[:, m] centred at x[m + h]
    return sm, x[h:h + sm.shape[1]]


def argmax_refined(curves: npt.NDArray[np.float64], xs: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """The argmax (m) of each row of ``curves`` over the grid ``xs``, refined by a parabola
    through its three grid points."""
    k = np.clip(np.argmax(curves, axis=1), 1, curves.shape[1] - 2)
    rows = np.arange(curves.shape[0])
    y0, y1, y2 = curves[rows, k - 1], curves[rows, k], curves[rows, k + 1]
    den = y0 - 2.0 * y1 + y2
    off = np.where(den < 0.0, 0.5 * (y0 - y2) / np.where(den < 0.0, den, -1.0), 0.0)
    return np.asarray(xs[k] + np.clip(off, -1.0, 1.0) * (xs[1] - xs[0]), dtype=np.float64)


def seen_optima(ch: ChannelParams, s_db: npt.NDArray[np.float64], x: npt.NDArray[np.float64],
                a: float) -> npt.NDArray[np.float64]:
    """r*_seen (m) of links held still: the argmax of :func:`swing_curves`."""
    return argmax_refined(*swing_curves(ch, s_db, x, a))


def line_shadow(db: ShadowDb, i: npt.NDArray[np.int64], j: npt.NDArray[np.int64], pi: npt.NDArray[np.float64],
                pj: npt.NDArray[np.float64], x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """(L, X) shadowing (dB) of links i-j (ends now at ``pi``, ``pj``: (L, d) arrays, m) with
    their ends moved to ``x`` m apart on their line, about their midpoint."""
    mid = 0.5 * (pi + pj)
    u = pi - pj
    u = u / np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-12)
    ends_i = mid[:, None, :] + 0.5 * x[None, :, None] * u[:, None, :]
    ends_j = mid[:, None, :] - 0.5 * x[None, :, None] * u[:, None, :]
    d = pi.shape[1]
    return db(np.repeat(i, x.size), np.repeat(j, x.size), np.ascontiguousarray(ends_i.reshape(-1, d)),
              np.ascontiguousarray(ends_j.reshape(-1, d))).reshape(i.size, x.size)


def tail_samples(t: npt.NDArray[np.float64], window_s: float = 0.0,
                 max_samples: int = MAX_SAMPLES) -> npt.NDArray[np.int64]:
    """The samples of the last third of ``t`` the target is computed at, strided to at most
    ``max_samples`` (the last one always in), with those of the ``window_s`` s before them
    at the same stride."""
    if not len(t):
        return np.zeros(0, dtype=np.int64)
    last = len(t) - 1
    k0 = int(np.searchsorted(t, t[last] * 2.0 / 3.0))
    stride = max(1, -(-(last - k0 + 1) // max_samples))
    k_w = int(np.searchsorted(t, t[k0] - window_s))
    return np.unique(np.r_[np.arange(last, k_w - 1, -stride), last]).astype(np.int64)


def series(db: ShadowDb, ch: ChannelParams, a: float, ts: Mapping[str, npt.NDArray[Any]],
           window_s: float = WINDOW_S) -> npt.NDArray[np.float64]:
    """``r_star_seen`` (m) per link row of ``ts`` at the samples of the last third of
    :func:`tail_samples`, NaN at the others: the argmax of the link's :func:`swing_curves`
    averaged over its samples of the ``window_s`` s up to that one; the time series of the
    same name."""
    out = np.full(ts["r_hat"].shape, np.nan)
    x = np.arange(GRID_M[0], GRID_M[1] + STEP_M / 2, STEP_M)
    t, s_idx = ts["t"], ts["link_sample"]
    ks = tail_samples(t, window_s)
    k0 = int(np.searchsorted(t, t[-1] * 2.0 / 3.0)) if len(t) else 0
    n = int(ts["positions"].shape[1])
    lo_all = np.minimum(ts["link_i"], ts["link_j"]).astype(np.int64)
    key_all = lo_all * n + np.maximum(ts["link_i"], ts["link_j"]).astype(np.int64)
    past: dict[int, list[tuple[float, npt.NDArray[np.float64]]]] = {}
    for k in ks.tolist():
        rows = np.flatnonzero(s_idx == k)
        if not rows.size:
            continue
        keys, inv = np.unique(key_all[rows], return_inverse=True)
        pos = np.asarray(ts["positions"][k], dtype=np.float64)
        i, j = keys // n, keys % n
        curves, xs = swing_curves(ch, line_shadow(db, i, j, pos[i], pos[j], x), x, a)
        mean = np.empty_like(curves)
        for q, key in enumerate(keys.tolist()):
            kept = [(tq, c) for tq, c in past.get(key, []) if tq > t[k] - window_s] + [(float(t[k]), curves[q])]
            past[key] = kept
            mean[q] = np.mean([c for _, c in kept], axis=0)
        if k >= k0:
            out[rows] = argmax_refined(mean, xs)[inv.reshape(-1)]
    return out


def figures(ts: Mapping[str, npt.NDArray[Any]], sought: npt.NDArray[np.bool_]) -> dict[str, Any]:
    """``estimate_error_seen_median`` and ``_max`` (per link the median over its samples of
    ``|r_hat - r*_seen| / r*_seen``; median and largest over the links ``sought`` and alive at
    the last sample), ``r_star_seen_median`` / ``_min`` / ``_max`` (m, those links at the last
    sample) and ``seen_from_s`` (the first sample's time, s); {} with no such link."""
    seen = ts["r_star_seen"]
    last = len(ts["t"]) - 1
    n = int(ts["positions"].shape[1])
    key = ts["link_i"].astype(np.int64) * n + ts["link_j"].astype(np.int64)
    fin = (ts["link_sample"] == last) & sought & np.isfinite(seen)
    if not fin.any():
        return {}
    m = np.isin(key, key[fin]) & sought & np.isfinite(seen)
    err = np.abs(ts["r_hat"][m] - seen[m]) / seen[m]
    _, inv = np.unique(key[m], return_inverse=True)
    per_link = np.array([np.median(err[inv == q]) for q in range(int(inv.max()) + 1)])
    first = int(ts["link_sample"][m].min())
    return {"estimate_error_seen_median": float(np.median(per_link)), "estimate_error_seen_max": float(per_link.max()),
            "r_star_seen_median": float(np.median(seen[fin])), "r_star_seen_min": float(seen[fin].min()),
            "r_star_seen_max": float(seen[fin].max()), "seen_from_s": float(ts["t"][first])}
