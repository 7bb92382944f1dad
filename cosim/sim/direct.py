# long: the yardstick's step is one loop of numpy calls on preallocated buffers, timed as written (no call per part)
"""Direct integration: the paper's own simulation, for cross-checks and as a yardstick.

All agents are stepped at once with numpy on their true positions (ideal
communication: every agent knows every position at every step, no packets).
Same control law (eq. 10), extremum seeker (eq. 11, forward Euler, same bounds),
link birth and death rules and J sources ``model`` and ``oracle`` as the kernel;
neighbour rules ``range`` and ``fixed``. The kernel differs only by its
one-tick visibility rule: a beacon sent at t is seen at t + dt, so the kernel
uses neighbour positions one tick old and its links are born one tick later.

It is the yardstick the kernel is timed against (``experiments/bench/bench_numpy.py``),
written to be as fast as numpy allows: some 30 numpy calls a step, in place, in buffers
allocated when the links change. Here both ends of a link see the same spacing (x_j -
x_i is exactly -(x_i - x_j)) and are born together, so their seekers take the same
steps bit for bit: each link is kept once, as an unordered pair i < j, and j's pull
towards i is exactly minus i's towards j. The pairs are an edge list (:class:`_Pairs`),
the live links first in (i, j) order; every per-link quantity (command, J, the seeker's
states) is an array of the live links only, and each agent's sum of pulls is one
``np.bincount`` in neighbour order, the order of the n x n sum (``einsum``) it replaced:
the results are the same bits (``tests/cosim/test_direct.py``). With the rule ``fixed``
or at most :data:`ALL_PAIRS` agents the candidate pairs are fixed (the given links, or
every pair); beyond, they are the pairs within the range plus a skin of :data:`SKIN`
times the range, found again with a k-d tree once an agent has moved nearly half the
skin (a Verlet list: no other pair can have come within range since).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim import config
from cosim.config import build
from cosim.config.runspec import RunSpec
from cosim.model import control
from radios import channel

Cfg = dict[str, dict[str, Any]]
Vec = npt.NDArray[np.float64]
Idx = npt.NDArray[np.intp]

ALL_PAIRS = 32  #: up to this many agents every pair is a candidate link
SKIN = 0.1  #: beyond, the candidates are the pairs within (1 + SKIN) * range (m / m)


def integrate(run: RunSpec | Cfg, sample_every: int | None = None) -> dict[str, npt.NDArray[Any]]:
    """Run the configuration's scenario; returns ``t``, ``positions`` (S, n, 2),
    ``r_hat`` and ``link`` (S, n, n: r_hat[i, j] and whether j is i's neighbour),
    and ``wall_s``."""
    s = config.spec(run)
    ap = build.agent(s.table)
    if ap.j_source not in ("model", "oracle"):
        raise ValueError(f"direct integration supports esc.j_source model or oracle, got {ap.j_source!r}")
    if ap.nbr.rule not in ("range", "fixed"):
        raise ValueError(f"direct integration supports neighbours.rule range or fixed, got {ap.nbr.rule!r}")
    X = np.ascontiguousarray(np.array(s.team.positions, dtype=np.float64).T)  # (2, n)
    Xf = X.reshape(-1)  # x coordinates, then y coordinates
    dt, steps = ap.dt, s.time.total_ticks
    every = sample_every or s.time.sample_ticks
    e, model = ap.esc, ap.j_source == "model"
    net = _Pairs(X, ap, (dt * e.k, dt * e.omega_h))
    j_of = channel.index_kernel(ap.channel)
    ranged, verlet, R = not net.fixed, net.verlet, net.range
    # constants as 0-d arrays: a ufunc converts a Python float at every call
    floor, one, c_xi, c_dt = (np.array(v) for v in (1e-9, 1.0, dt * e.omega_l, dt))
    lo_b, hi_b = e.rhat_min, e.rhat_max
    low = not lo_b - abs(e.a) > 1e-9  # whether r_hat + d may need J's floor of 1e-9 m
    add, sub, mul, div, neg, sqrt, mx = np.add, np.subtract, np.multiply, np.divide, np.negative, np.sqrt, np.maximum
    bincount = np.bincount

    ts, ps, rs, ls = [], [], [], []
    t0 = time.perf_counter()
    for k in range(steps + 1):
        t = k * dt
        moved = verlet and net.moved()
        ij, XIJ, XI, XJ, de, sq, sqx, sqy, r, r_l, r_nl, m, nl, dx, dy, S, rh, eta, B, xi, t1, kB, P, rcmd, src, jv, \
            rm, w, F, Fx, Fy, Fpos, Fneg, to, g2, u, t2 = net.hot
        # the candidates' spacings, x_j - x_i per coordinate as in the n x n form
        Xf.take(ij, None, XIJ, "clip")
        sub(XJ, XI, de)
        mul(de, de, sq)
        add(sqx, sqy, r)
        sqrt(r, r)
        born = None
        # a link dies beyond the range, a pair within it is born: the longest and the shortest
        if k == 0 or moved or (ranged and ((m and r_l.item(r_l.argmax()) > R)
                                           or (nl and r_nl.item(r_nl.argmin()) <= R))):
            born = net.relink()
            ij, XIJ, XI, XJ, de, sq, sqx, sqy, r, r_l, r_nl, m, nl, dx, dy, S, rh, eta, B, xi, t1, kB, P, rcmd, src, \
                jv, rm, w, F, Fx, Fy, Fpos, Fneg, to, g2, u, t2 = net.hot
        d = e.a * math.sin(e.omega0 * t)
        add(rh, d, rcmd)  # the commanded spacings r_hat + d
        mx(r_l, floor, out=rm)
        if model and (born is not None or low):
            mx(rcmd, floor, out=src)
            j_of(src, jv)
        elif model:  # r_hat within its bounds: r_hat + d > 1e-9 already
            j_of(rcmd, jv)
        else:
            j_of(rm, jv)
        if born is not None:
            eta[born] = jv[born]
        if k % every == 0 or k == steps:
            ts.append(t)
            ps.append(X.T.copy())
            rs.append(net.square(rh, np.nan))
            ls.append(net.square(True, False))
        if k == steps:
            break
        # eq. (10): u_i = gain_i sum_j (1 - r_cmd_ij / r_ij) (x_j - x_i), times dt
        div(rcmd, rm, w)
        sub(one, w, w)
        mul(w, dx, Fx)  # i's pull towards j
        mul(w, dy, Fy)
        neg(Fpos, Fneg)  # j's towards i
        mul(g2, bincount(to, F, u.shape[0]), u)
        mul(u, c_dt, u)
        # eq. (11), forward Euler; S = [r_hat | eta] and B = [xi | j - eta] side by side, so
        # that r_hat += dt k xi (the old xi) and eta += dt omega_h (j - eta) are one call each
        sub(jv, eta, t1)
        mul(B, kB, P)
        add(S, P, S)
        mul(t1, d, t2)
        sub(t2, xi, t2)
        mul(t2, c_xi, t2)
        add(xi, t2, xi)
        if m and (rh.item(rh.argmin()) < lo_b or rh.item(rh.argmax()) > hi_b):
            lo, hi = rh < lo_b, rh > hi_b
            xi[(lo & (xi < 0)) | (hi & (xi > 0))] = 0.0
            np.clip(rh, lo_b, hi_b, out=rh)
        add(Xf, u, Xf)
    wall = time.perf_counter() - t0
    return {"t": np.array(ts), "positions": np.array(ps), "r_hat": np.array(rs),
            "link": np.array(ls), "wall_s": np.array(wall)}


class _Pairs:
    """The candidate links (pairs i < j), the live ones first with their seekers' states
    (``rh``, ``xi``, ``eta``); ``hot`` is the tuple of arrays a step uses. ``seek``: the
    factors of xi in r_hat's step and of j - eta in eta's (dt k, dt omega_h)."""

    def __init__(self, X: Vec, ap: Any, seek: tuple[float, float]) -> None:
        self.X, self.n, self.mu, self.seek = X, X.shape[1], ap.control.mu, seek
        self.fixed, self.range = ap.nbr.rule == "fixed", ap.nbr.range
        self.verlet = not self.fixed and self.n > ALL_PAIRS
        self.m, self.key = 0, np.zeros(0, dtype=np.intp)
        self.rh, self.xi, self.eta = np.zeros(0), np.zeros(0), np.zeros(0)
        self.hot: tuple[Any, ...] = ()
        if self.fixed:
            a = np.array(sorted(ap.nbr.links), dtype=np.intp).reshape(-1, 2)  # each (min, max)
            self._candidates(a[:, 0], a[:, 1])
        elif self.verlet:
            self.X_ref, self.delta = X.copy(), np.empty(X.size)
            self.limit = SKIN * self.range / (2.0 * math.sqrt(2.0)) * 0.99
            self._gather()
        else:
            self._candidates(*np.triu_indices(self.n, 1))

    def _gather(self) -> None:
        """The Verlet list: every pair within (1 + SKIN) * range now."""
        from scipy.spatial import cKDTree  # imported here: only large teams need it

        p = cKDTree(self.X.T).query_pairs((1.0 + SKIN) * self.range, output_type="ndarray")
        self.X_ref[:] = self.X
        self._candidates(p[:, 0], p[:, 1])

    def moved(self) -> bool:
        """Whether an agent has moved nearly half the skin since the candidates were found;
        if so they are found again (in any order: the caller relinks)."""
        np.subtract(self.X.reshape(-1), self.X_ref.reshape(-1), self.delta)
        np.abs(self.delta, self.delta)
        if self.delta.item(self.delta.argmax()) < self.limit:  # Euclidean <= sqrt(2) * this
            return False
        self._gather()
        return True

    def _candidates(self, i: Idx, j: Idx) -> None:
        c = i.shape[0]
        self.ci, self.cj, self.c = i.astype(np.intp), j.astype(np.intp), c
        self.XIJ, self.de, self.sq, self.r = np.empty(4 * c), np.empty(2 * c), np.empty(2 * c), np.empty(c)
        self._buffers()

    def relink(self) -> Idx:
        """The links of the spacings just computed (``r``, ``de``): the candidates put in
        order (live first, each part by (i, j)), the survivors' states carried over, a new
        link's started (r_hat = r, xi = 0; the caller sets eta to its first J). Returns the
        new links' indices."""
        c = self.c
        live = np.ones(c, dtype=bool) if self.fixed else self.r <= self.range
        p = np.lexsort((self.ci * self.n + self.cj, ~live))
        self.ci, self.cj, self.r[:] = self.ci[p], self.cj[p], self.r[p]
        self.de[:c], self.de[c:] = self.de[:c][p], self.de[c:][p]
        m = int(live.sum())
        key = self.ci[:m] * self.n + self.cj[:m]
        pos = np.minimum(np.searchsorted(self.key, key), self.m - 1)
        kept = self.key[pos] == key if self.m else np.zeros(m, dtype=bool)
        self.rh = np.where(kept, self.rh[pos] if self.m else 0.0, self.r[:m])
        self.xi = np.where(kept, self.xi[pos] if self.m else 0.0, 0.0)
        self.eta = np.where(kept, self.eta[pos] if self.m else 0.0, 0.0)
        self.m, self.key = m, key
        self._buffers()
        return np.flatnonzero(~kept)

    def _buffers(self) -> None:
        """The step's arrays, each 1-D and contiguous (a ufunc call on 2-D views costs
        several times more). The pulls ``F``: x then y of j's towards i for every live
        link, then of i's towards j, summed by agent (``to``): for agent a its links (i, a)
        by i, then (a, j) by j, in neighbour order."""
        n, m, c = self.n, self.m, self.c
        i, j = self.ci[:m], self.cj[:m]
        F = np.empty(4 * m)
        deg: Any = np.bincount(np.concatenate([i, j]), minlength=n)
        gain = np.asarray(control.gain(self.mu, deg), dtype=np.float64)
        S, B = np.concatenate([self.rh, self.eta]), np.concatenate([self.xi, np.empty(m)])
        self.rh, self.eta, self.xi = S[:m], S[m:], B[:m]
        kB = np.repeat(np.array(self.seek), m)
        self.hot = (np.concatenate([self.ci, self.ci + n, self.cj, self.cj + n]), self.XIJ,
                    self.XIJ[:2 * c], self.XIJ[2 * c:], self.de, self.sq, self.sq[:c], self.sq[c:], self.r,
                    self.r[:m], self.r[m:], m, c - m, self.de[:m], self.de[c:c + m], S, self.rh, self.eta,
                    B, self.xi, B[m:], kB, np.empty(2 * m), *(np.empty(m) for _ in range(5)),
                    F, F[2 * m:3 * m], F[3 * m:], F[2 * m:], F[:2 * m], np.concatenate([j, j + n, i, i + n]),
                    np.concatenate([gain, gain]), np.empty(2 * n), np.empty(m))

    def square(self, on: Any, off: Any) -> npt.NDArray[Any]:
        """An n x n array: ``on`` at the live links (both ways), ``off`` elsewhere."""
        a = np.full((self.n, self.n), off)
        i, j = self.ci[:self.m], self.cj[:self.m]
        a[i, j] = on
        a[j, i] = on
        return a
