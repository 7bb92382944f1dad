"""Compiled search of the pairs a beacon reaches: every candidate receiver within the
medium's cutoff (m) of a beacon's true position, the sender excluded, in (beacon,
candidate) order: by testing every candidate (:func:`all_pairs`) or, in a large team,
through a grid of cells (:func:`grid_pairs`), both through the one distance test
:func:`pair_distance` (planar, or in space with the altitudes of :func:`altitudes`).
"""

from __future__ import annotations

import math

import numpy as np

from cosim.jit import jit
from cosim.model.beacon import Col

_TZ = int(Col.TZ)

#: above this many candidate receivers a grid of cells finds those within the cutoff (:func:`grid_pairs`)
GRID_MIN = 64


@jit
def altitudes(rows: np.ndarray, b: int, pos: np.ndarray, c: int) -> float:
    """The difference in altitude (m) of candidate ``c`` at ``pos[c]`` and beacon ``rows[b]``:
    0 in a planar run (positions (k, 2), rows without the altitude columns)."""
    if pos.shape[1] < 3:
        return 0.0
    return pos[c, 2] - rows[b, _TZ]


@jit
def pair_distance(sender: float, bx: float, by: float, r: int, px: float, py: float, cutoff: float,
                  dz: float = 0.0) -> float:
    """The distance (m, at least 1e-9) of candidate ``r`` at (``px``, ``py``) from a beacon
    whose sender column is ``sender`` and true position (``bx``, ``by``), ``dz`` (m) apart in
    altitude (0: in the plane); -1 if ``r`` is the sender or is not within ``cutoff`` (m).
    The one distance test every pair goes through, with or without a spatial index.
    Scalars only: a helper that wrote into the caller's arrays was not inlined and cost
    some 30 ns a pair."""
    if r == int(sender):
        return -1.0
    dx = px - bx
    dy = py - by
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    if d <= cutoff:
        return d if d > 1e-9 else 1e-9
    return -1.0


@jit
def all_pairs(rows: np.ndarray, cand: np.ndarray, pos: np.ndarray, at: np.ndarray, cutoff: float,
              out_b: np.ndarray, out_r: np.ndarray, out_d: np.ndarray) -> int:
    """Every (beacon, candidate) pair within ``cutoff`` (m), the sender excluded,
    in (beacon, candidate) order; beacon ``b``'s candidates are at ``pos[at[b]]``
    (``pos``: (T, k, 2)). Returns how many were written."""
    q = 0
    for b in range(rows.shape[0]):
        pb = pos[at[b]]
        for c in range(cand.shape[0]):
            d = pair_distance(rows[b, Col.SENDER], rows[b, Col.TX], rows[b, Col.TY], cand[c], pb[c, 0], pb[c, 1], cutoff,
                              altitudes(rows, b, pb, c))
            if d >= 0.0:
                out_b[q] = b
                out_r[q] = cand[c]
                out_d[q] = d
                q += 1
    return q


@jit
def grid_pairs(rows: np.ndarray, cand: np.ndarray, pos: np.ndarray, cutoff: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`all_pairs` of the beacons ``rows`` and candidates at ``pos`` (k, 2) through a
    grid of square cells at least ``cutoff / 2`` (m) wide: each beacon tests only the
    candidates of the 5 x 5 cells around its own with :func:`pair_distance` (the same
    test), so the pairs and their (beacon, candidate) order are those of
    :func:`all_pairs`, at a cost that grows with the pairs rather than with
    beacons x candidates. Returns (beacon index, receiver, distance) arrays."""
    nc = cand.shape[0]
    m = rows.shape[0]
    x0 = math.inf
    y0 = math.inf
    x1 = -math.inf
    y1 = -math.inf
    for c in range(nc):
        if math.isfinite(pos[c, 0]) and math.isfinite(pos[c, 1]):
            x0 = min(x0, pos[c, 0])
            y0 = min(y0, pos[c, 1])
            x1 = max(x1, pos[c, 0])
            y1 = max(y1, pos[c, 1])
    cap = max(16, 4 * m)
    out_b = np.empty(cap, dtype=np.int64)
    out_r = np.empty(cap, dtype=np.int64)
    out_d = np.empty(cap)
    if x0 > x1:
        return out_b[:0], out_r[:0], out_d[:0]
    cell = 0.5 * cutoff * (1.0 + 1e-9)  # a pair within the cutoff is at most two cells apart
    side = max(x1 - x0, y1 - y0)
    if side / cell > 2.0 * math.sqrt(nc) + 1.0:  # more cells than candidates: wider cells (any width >= cutoff / 2 works)
        cell = side / (2.0 * math.sqrt(nc) + 1.0)
    near2 = (cutoff * (1.0 + 1e-6)) ** 2  # a squared distance above this is surely out of range
    nx = int((x1 - x0) / cell) + 1
    ny = int((y1 - y0) / cell) + 1
    cell_of = np.full(nc, -1, dtype=np.int64)
    start = np.zeros(nx * ny + 1, dtype=np.int64)
    for c in range(nc):
        if math.isfinite(pos[c, 0]) and math.isfinite(pos[c, 1]):
            k = int((pos[c, 0] - x0) / cell) * ny + int((pos[c, 1] - y0) / cell)
            cell_of[c] = k
            start[k + 1] += 1
    for k in range(nx * ny):
        start[k + 1] += start[k]
    members = np.empty(nc, dtype=np.int64)  # by cell, each cell's in candidate order
    fill = start[:-1].copy()
    for c in range(nc):
        k = cell_of[c]
        if k >= 0:
            members[fill[k]] = c
            fill[k] += 1
    t_b = np.empty(nc, dtype=np.int64)
    t_r = np.empty(nc, dtype=np.int64)
    t_d = np.empty(nc)
    t_c = np.empty(nc, dtype=np.int64)  # the candidate of each pair found
    slot = np.full(nc, -1, dtype=np.int64)
    q = 0
    for b in range(m):
        bx = rows[b, Col.TX]
        by = rows[b, Col.TY]
        if not (math.isfinite(bx) and math.isfinite(by)):
            continue  # never within the cutoff of anyone
        fx = math.floor((bx - x0) / cell)
        fy = math.floor((by - y0) / cell)
        if fx < -2 or fy < -2 or fx > nx + 1 or fy > ny + 1:
            continue  # more than two cells away from every candidate
        ix = int(fx)
        iy = int(fy)
        n_t = 0
        for gx in range(max(ix - 2, 0), min(ix + 3, nx)):
            for gy in range(max(iy - 2, 0), min(iy + 3, ny)):
                k = gx * ny + gy
                for e in range(start[k], start[k + 1]):
                    c = members[e]
                    if (pos[c, 0] - bx) ** 2 + (pos[c, 1] - by) ** 2 <= near2:  # then the exact test
                        d = pair_distance(rows[b, Col.SENDER], bx, by, cand[c], pos[c, 0], pos[c, 1], cutoff,
                                          altitudes(rows, b, pos, c))
                        if d >= 0.0:
                            t_b[n_t] = b
                            t_r[n_t] = cand[c]
                            t_d[n_t] = d
                            t_c[n_t] = c
                            n_t += 1
        if n_t == 0:
            continue
        if q + n_t > out_b.shape[0]:
            cap = max(2 * out_b.shape[0], q + n_t)
            nb = np.empty(cap, dtype=np.int64)
            nr = np.empty(cap, dtype=np.int64)
            nd = np.empty(cap)
            nb[:q] = out_b[:q]
            nr[:q] = out_r[:q]
            nd[:q] = out_d[:q]
            out_b, out_r, out_d = nb, nr, nd
        # in candidate order (candidates are sorted ids: that is receiver order), by a sweep of
        # the candidates' span marked with where each pair was put
        lo = nc
        hi = -1
        for e in range(n_t):
            c = t_c[e]
            slot[c] = e
            lo = min(lo, c)
            hi = max(hi, c)
        for c in range(lo, hi + 1):
            e = slot[c]
            if e >= 0:
                out_b[q] = b
                out_r[q] = t_r[e]
                out_d[q] = t_d[e]
                q += 1
                slot[c] = -1
    return out_b[:q], out_r[:q], out_d[:q]
