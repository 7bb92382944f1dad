"""The measures every run reports (SPEC 4), computed from its time series."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial import ConvexHull, QhullError

CONVERGED = 0.02  #: relative band of the convergence time
#: lambda2 at or below this is a disconnected graph: LAPACK returns its zero eigenvalue
#: as rounding noise of either sign (about 1e-15 for ten agents, moving with the CPU's BLAS
#: kernel), while a connected graph of n agents has lambda2 >= 4 / n^2 (Mohar 1991)
LAMBDA2_ZERO = 1e-9
TAIL_S = 2.0  #: window of the dither-free tail means, s (3 periods of a 10 rad/s dither)

_LAPACK = "LAPACK's symmetric eigensolver (numpy.linalg.eigvalsh), through the BLAS kernel picked for the CPU at run time"
_QHULL = "Qhull (scipy.spatial.ConvexHull), scipy's bundled copy"
_BRENT = "scipy.optimize.brentq, the root of d log J / dr (radios.channel.r_star)"
_OF_R_STAR = "relative to r*, which scipy.optimize.brentq computes"
#: summary figures computed by library numerics, each with the routine: their last bits may
#: move with the library's version or the CPU it picks kernels for, so results contracts
#: (``cosim.testing.Fingerprint``) compare them within a tolerance, every other output exactly
LIBRARY_FIGURES: dict[str, str] = {
    "lambda2_min": _LAPACK, "lambda2_final": _LAPACK,
    "hull_area_initial": _QHULL, "hull_area_final": _QHULL,
    "r_star": _BRENT, "r_star_own_min": _BRENT, "r_star_own_median": _BRENT, "r_star_own_max": _BRENT,
    "estimate_error_median": _OF_R_STAR, "estimate_error_max": _OF_R_STAR,
    "spacing_error_median": _OF_R_STAR, "estimate_error_median_tail": _OF_R_STAR,
    "spacing_error_median_tail": _OF_R_STAR, "convergence_time_s": _OF_R_STAR,
    "estimate_error_own_median": _OF_R_STAR, "estimate_error_own_max": _OF_R_STAR,
}


def hull_area(pos: npt.NDArray[np.float64]) -> float:
    """Convex-hull area of the agents, m^2 (0 when collinear); in space, of their footprint
    on the ground (x, y)."""
    pos = pos[:, :2]
    p = pos[np.all(np.isfinite(pos), axis=1)]
    if p.shape[0] < 3:
        return 0.0
    try:
        return float(ConvexHull(p).volume)
    except QhullError:
        return 0.0


def lambda2(n: int, i: npt.NDArray[np.int64], j: npt.NDArray[np.int64]) -> float:
    """Algebraic connectivity of the undirected graph with an edge where i hears j or j hears i;
    exactly 0 when the graph is disconnected (see :data:`LAMBDA2_ZERO`)."""
    if n < 2:
        return 0.0
    a = np.zeros((n, n))
    a[i, j] = 1.0
    a = np.maximum(a, a.T)
    lap = np.diag(a.sum(axis=1)) - a
    ev = np.linalg.eigvalsh(lap)
    return float(ev[1]) if ev[1] > LAMBDA2_ZERO else 0.0


def connected(n: int, i: npt.NDArray[np.int64], j: npt.NDArray[np.int64]) -> bool:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    g = coo_matrix((np.ones(i.size), (i, j)), shape=(n, n))
    return bool(connected_components(g, directed=True, connection="weak")[0] == 1)


def links_sought(ts: Mapping[str, npt.NDArray[Any]]) -> npt.NDArray[np.bool_]:
    """Per link row, whether the seeker ran on it (the series ``link_sought``, which a run
    whose seeker runs on every link of the law, ``neighbours.seek = "all"``, has not)."""
    if "link_sought" in ts:
        return np.asarray(ts["link_sought"], dtype=bool)
    return np.ones(ts["r_hat"].shape, dtype=bool)


def tail_means(ts: dict[str, npt.NDArray[Any]], tail_s: float) -> tuple[Any, Any]:
    """Per link alive (and sought) at the last sample, the means of ``r_hat`` and of the true
    spacing (m) over the samples of the last ``tail_s`` seconds in which it lived and was
    sought: the dither-free figures (an instant of a dithered spacing carries the dither)."""
    t, s_idx = ts["t"], ts["link_sample"]
    last = len(t) - 1
    n = ts["positions"].shape[1]
    key = ts["link_i"].astype(np.int64) * n + ts["link_j"].astype(np.int64)
    sought = links_sought(ts)
    alive = np.unique(key[(s_idx == last) & sought])
    k0 = int(np.searchsorted(t, t[last] - tail_s)) if last >= 0 else 0
    m = (s_idx >= k0) & np.isin(key, alive) & sought
    _, inv = np.unique(key[m], return_inverse=True)
    cnt = np.bincount(inv, minlength=alive.size).astype(np.float64)
    r_hat = np.bincount(inv, ts["r_hat"][m], alive.size) / np.maximum(cnt, 1.0)
    spacing = np.bincount(inv, ts["spacing"][m], alive.size) / np.maximum(cnt, 1.0)
    return r_hat, spacing


def summarize(ts: dict[str, npt.NDArray[Any]], r_star: float, settle_s: float,
              lambda2_max_n: int = 300, tail_s: float = TAIL_S) -> dict[str, Any]:
    """Link, spacing, connectivity and coverage measures of a run's time series.

    ``settle_s``: samples before this time (the first beacons in flight) are not
    judged for connectivity. The ``*_tail`` figures are over the means of the last
    ``tail_s`` seconds (see :func:`tail_means`).
    """
    out: dict[str, Any] = {"r_star": r_star}
    out.update(_estimates(ts, r_star, tail_s))
    out["convergence_time_s"] = convergence_time(ts, r_star)
    out.update(_spacings(ts))
    out.update(_connectivity(ts, settle_s, lambda2_max_n))
    pos, t = ts["positions"], ts["t"]
    out["hull_area_initial"] = hull_area(pos[0]) if len(t) else None
    out["hull_area_final"] = hull_area(pos[len(t) - 1]) if len(t) else None
    out.update(outage_errors(ts))
    return out


def outage_errors(ts: dict[str, npt.NDArray[Any]]) -> dict[str, float | None]:
    """How far the links' outage estimates are from the true outage at their true
    spacing, over every (link, sample) row with both: ``e = P_hat - P_out``.

    * ``outage_estimate_error``: mean |e|, pooled over all rows (for Gaussian noise
      about 0.8 of the RMS: it mixes bias and noise);
    * ``outage_estimate_bias``, ``outage_estimate_rms``: mean e and sqrt(mean e^2),
      pooled over all rows;
    * ``outage_estimate_bias_link_median`` and ``_max``: per link (ordered pair i -> j,
      every life pooled) its mean e, then the median over links and the largest |.|
      (with its sign);
    * ``outage_estimate_rms_link_median`` and ``_max``: per link its RMS, median and
      largest over links.
    """
    est, true = ts["outage_est"], ts["outage_true"]
    ok = np.isfinite(est) & np.isfinite(true)
    names = ("outage_estimate_error", "outage_estimate_bias", "outage_estimate_rms",
             "outage_estimate_bias_link_median", "outage_estimate_bias_link_max",
             "outage_estimate_rms_link_median", "outage_estimate_rms_link_max")
    if not ok.any():
        return dict.fromkeys(names)
    e = est[ok] - true[ok]
    n = int(ts["positions"].shape[1])
    key = ts["link_i"][ok].astype(np.int64) * n + ts["link_j"][ok].astype(np.int64)
    _, inv = np.unique(key, return_inverse=True)
    cnt = np.bincount(inv).astype(np.float64)
    bias = np.bincount(inv, e) / cnt
    rms = np.sqrt(np.bincount(inv, e * e) / cnt)
    worst = bias[int(np.argmax(np.abs(bias)))]
    values = (np.mean(np.abs(e)), np.mean(e), math.sqrt(float(np.mean(e * e))), np.median(bias), worst,
              np.median(rms), np.max(rms))
    return {k: _f(v) for k, v in zip(names, values, strict=True)}


def _estimates(ts: dict[str, npt.NDArray[Any]], r_star: float, tail_s: float) -> dict[str, Any]:
    """Errors of the links alive at the last sample: of the estimates and of the spacings,
    at that instant and over the last ``tail_s`` s (the dither-free figures), against r*.
    Where the seeker runs on a sparser graph than the law (``neighbours.seek``), over the
    links it runs on (``links_sought_final`` of them): a link it does not run on has no
    estimate of r* (its r_hat rests at its spacing) and its spacing is the geometry's, not
    a target of the seeker."""
    last = len(ts["t"]) - 1
    fin = ts["link_sample"] == last
    out: dict[str, Any] = {"links_final": int(fin.sum())}
    if "link_sought" in ts:
        fin &= links_sought(ts)
        out["links_sought_final"] = int(fin.sum())
    err = np.abs(ts["r_hat"][fin] - r_star) / r_star
    out["estimate_error_median"] = _f(np.median(err)) if fin.any() else None
    out["estimate_error_max"] = _f(np.max(err)) if fin.any() else None
    sp_err = np.abs(ts["spacing"][fin] - r_star) / r_star
    out["spacing_error_median"] = _f(np.median(sp_err)) if fin.any() else None
    out["tail_s"] = tail_s
    if fin.any():
        rh_m, sp_m = tail_means(ts, tail_s)
        out["estimate_error_median_tail"] = _f(np.median(np.abs(rh_m - r_star)) / r_star)
        out["spacing_error_median_tail"] = _f(np.median(np.abs(sp_m - r_star)) / r_star)
    else:
        out["estimate_error_median_tail"] = out["spacing_error_median_tail"] = None
    return out


def convergence_time(ts: dict[str, npt.NDArray[Any]], r_star: float) -> float | None:
    """The first time (s) after which the median |r_hat - r*| / r* over live links (the
    sought ones, :func:`_estimates`) stays within :data:`CONVERGED`; None if it is outside
    at the last sample."""
    t = ts["t"]
    sought = links_sought(ts)
    s_idx = ts["link_sample"][sought]
    last = len(t) - 1
    err = np.abs(ts["r_hat"][sought] - r_star) / r_star
    med = np.full(len(t), np.inf)
    if s_idx.size:
        order = np.argsort(s_idx, kind="stable")
        bounds = np.searchsorted(s_idx[order], np.arange(len(t) + 1))
        for k in range(len(t)):
            e = err[order[bounds[k]:bounds[k + 1]]]
            if e.size:
                med[k] = np.median(e)
    bad = np.flatnonzero(med > CONVERGED)
    if bad.size == 0:
        return float(t[0]) if len(t) else None
    if bad[-1] == last:
        return None
    return float(t[bad[-1] + 1])


def _spacings(ts: dict[str, npt.NDArray[Any]]) -> dict[str, Any]:
    """Spacing of the live links at the end (each unordered pair once), m."""
    last = len(ts["t"]) - 1
    fin = ts["link_sample"] == last
    ii, jj = ts["link_i"][fin], ts["link_j"][fin]
    pairs = {(min(a, b), max(a, b)) for a, b in zip(ii.tolist(), jj.tolist(), strict=True)}
    if not pairs:
        return {"spacing_min": None, "spacing_median": None, "spacing_max": None}
    pa = np.array(sorted(pairs))
    pos = ts["positions"]
    d = np.linalg.norm(pos[last, pa[:, 0]] - pos[last, pa[:, 1]], axis=1)
    return {"spacing_min": _f(d.min()), "spacing_median": _f(np.median(d)), "spacing_max": _f(d.max())}


def _connectivity(ts: dict[str, npt.NDArray[Any]], settle_s: float, lambda2_max_n: int) -> dict[str, Any]:
    """Connectivity over the samples from ``settle_s`` on: throughout, and lambda2's least
    and last values (lambda2 only up to ``lambda2_max_n`` agents)."""
    t, s_idx = ts["t"], ts["link_sample"]
    n = ts["positions"].shape[1]
    judged = np.flatnonzero(t >= settle_s)
    l2: list[float] = []
    conn = True
    for k in judged.tolist():
        m = s_idx == k
        if n <= lambda2_max_n:
            v = lambda2(n, ts["link_i"][m], ts["link_j"][m])
            l2.append(v)
            conn = conn and v > 0.0
        else:
            conn = conn and connected(n, ts["link_i"][m], ts["link_j"][m])
    return {"connected_throughout": bool(conn) if judged.size else None,
            "lambda2_min": _f(min(l2)) if l2 else None, "lambda2_final": _f(l2[-1]) if l2 else None}


def _f(x: Any) -> float | None:
    v = float(x)
    return v if math.isfinite(v) else None
