"""Compiled control tick of one agent (see :mod:`cosim.agent` for what it does).

All of one agent's state lives in a few float64 arrays so that a tick is one
compiled call:

* ``G[GN]``: the agent's own scalars (position, velocity, counters);
* ``S[cap, SN]``: one row per sender it has heard (slot), with the latest beacon,
  the link flag and the extremum seeker's state;
* ``Ob[cap, ROW]`` and ``W[cap, window]``: the outage observer of each slot
  (:mod:`radios._est_kernel`);
* ``slot_of[n_agents]``: sender id -> slot (-1 if never heard);
* ``allowed[n_agents]``: links of the fixed rule (1.0 allowed).

The pure steps (:func:`cosim.esc.step_link`, :func:`cosim.control.link_pull`)
and the estimators are the same compiled functions the rest of the code uses.
"""

from __future__ import annotations

import math

import numpy as np

from cosim import esc as ES
from cosim.control import link_pull
from radios import _est_kernel as E
from radios._kernels import jit

# G: own scalars
GX, GY, GUX, GUY, NSLOTS, RECEIVED, STALE, BORN, DIED, NLINKS = range(10)
GN = 10
# S: per-slot fields, then the link's extremum-seeker state (cosim.esc.FIELDS) from E0
(SID, HAS, BSEQ, BT, BX, BY, BVX, BVY, BTX, BTY, LINK, JV, DIST, CAND, PX, PY, NEWL,
 OMEGA) = range(18)
E0 = 18
RHAT = E0 + ES.R_HAT
SN = E0 + ES.NE
# inbox rows: the beacon fields, in this order
PSENDER, PSEQ, PTICK, PTSEND, PXX, PYY, PVX, PVY, PTX, PTY = range(10)
PN = 10
# parameter vector
(A_DT, A_MU, A_OMEGA0, A_A, A_PHASE, A_C, A_NUP, A_RMIN, A_RX, A_NUS, A_JS,
 A_RULE, A_RANGE, A_KNN, A_TIMEOUT, A_JSRC, A_INTERVAL, A_MAXDELAY, A_EXTRAP) = range(19)
AN = 19
RULES = {"range": 0, "knn": 1, "gabriel": 2, "fixed": 3}
JSOURCES = {"model": 0, "oracle": 1, "packets": 2}


@jit
def shape(r: float, r_min: float, r_x: float, nu_s: float) -> float:
    """g(r): the first two factors of eq. (8)."""
    return -math.expm1(-((r / r_min) ** nu_s)) * math.exp(-((r / r_x) ** nu_s))


@jit
def index_j(r: float, pa: np.ndarray) -> float:
    """J(r) of eq. (8) times the J scale."""
    if r < 1e-9:
        r = 1e-9
    return pa[A_JS] * shape(r, pa[A_RMIN], pa[A_RX], pa[A_NUS]) * math.exp(-pa[A_C] * r ** pa[A_NUP])


@jit
def new_slots_needed(slot_of: np.ndarray, inbox: np.ndarray) -> int:
    need = 0
    for q in range(inbox.shape[0]):
        if slot_of[int(inbox[q, PSENDER])] < 0:
            need += 1
    return need


@jit
def _measure(S: np.ndarray, Ob: np.ndarray, s: int, G: np.ndarray, pa: np.ndarray,
             ep: np.ndarray, d: float) -> float:
    """J of the link in slot ``s``; ``d``: its dither now (m)."""
    src = int(pa[A_JSRC])
    if src == 0:
        return index_j(S[s, RHAT] + d, pa)
    if src == 1:
        dx = S[s, BTX] - G[GX]
        dy = S[s, BTY] - G[GY]
        return index_j(math.sqrt(dx * dx + dy * dy), pa)
    r = S[s, DIST]
    if r < 1e-9:
        r = 1e-9
    p_out = E.est_value(Ob[s], ep)
    return pa[A_JS] * shape(r, pa[A_RMIN], pa[A_RX], pa[A_NUS]) * (1.0 - p_out)


@jit
def select_neighbours(S: np.ndarray, ns: int, xi0: float, yi0: float, pa: np.ndarray,
                      linkp: np.ndarray) -> None:
    """Set S[:, NEWL] = 1 for the candidates (S[:, CAND] = 1, positions PX, PY at
    distance DIST) that pass the neighbour rule of ``pa`` (see :mod:`cosim.neighbours`)."""
    for s in range(ns):
        S[s, NEWL] = 0.0
    rule = int(pa[A_RULE])
    if rule == 0 or rule == 2:
        for s in range(ns):
            if S[s, CAND] > 0 and S[s, DIST] <= pa[A_RANGE]:
                S[s, NEWL] = 1.0
        if rule == 2:  # Gabriel: drop j when a witness lies inside the circle on (i, j)
            for s in range(ns):
                if S[s, NEWL] == 0.0:
                    continue
                cx = 0.5 * (S[s, PX] + xi0)
                cy = 0.5 * (S[s, PY] + yi0)
                rad2 = 0.25 * S[s, DIST] * S[s, DIST] * (1.0 - 1e-12)
                for m in range(ns):
                    if m == s or S[m, CAND] == 0.0 or S[m, DIST] > pa[A_RANGE]:
                        continue
                    if (S[m, PX] - cx) ** 2 + (S[m, PY] - cy) ** 2 < rad2:
                        S[s, NEWL] = -1.0  # excluded, but still a witness for others
                        break
            for s in range(ns):
                if S[s, NEWL] < 0:
                    S[s, NEWL] = 0.0
    elif rule == 1:  # k nearest, ties by sender id
        kk = int(pa[A_KNN])
        for _ in range(kk):
            best = -1
            for s in range(ns):
                if S[s, CAND] > 0 and S[s, NEWL] == 0.0:
                    if best < 0 or S[s, DIST] < S[best, DIST] or (
                            S[s, DIST] == S[best, DIST] and S[s, SID] < S[best, SID]):
                        best = s
            if best < 0:
                break
            S[best, NEWL] = 1.0
    else:
        for s in range(ns):
            if S[s, CAND] > 0 and linkp[int(S[s, SID]), 0] > 0:
                S[s, NEWL] = 1.0


@jit
def tick(G: np.ndarray, S: np.ndarray, Ob: np.ndarray, W: np.ndarray, slot_of: np.ndarray,
         linkp: np.ndarray, inbox: np.ndarray, pa: np.ndarray, ep: np.ndarray, pe: np.ndarray,
         t: float) -> None:
    """One control tick at time ``t`` (s) with the beacons ``inbox`` first visible now.

    The caller guarantees room for new slots (:func:`new_slots_needed`)."""
    # 1. deliveries
    for q in range(inbox.shape[0]):
        snd = int(inbox[q, PSENDER])
        s = slot_of[snd]
        new = s < 0
        if new:
            s = int(G[NSLOTS])
            G[NSLOTS] += 1.0
            slot_of[snd] = s
            S[s, :] = 0.0
            S[s, SID] = snd
            S[s, BSEQ] = -1.0
        if not new and math.floor(inbox[q, PSEQ] / E.EPOCH) > math.floor(S[s, BSEQ] / E.EPOCH):
            # a new life of the sender: the link starts over
            if S[s, LINK] > 0:
                S[s, LINK] = 0.0
                G[DIED] += 1.0
        E.observe_packet(Ob[s], W[s], ep, new, inbox[q, PSEQ], inbox[q, PTSEND])
        if inbox[q, PSEQ] > S[s, BSEQ]:
            S[s, HAS] = 1.0
            S[s, BSEQ] = inbox[q, PSEQ]
            S[s, BT] = inbox[q, PTSEND]
            S[s, BX] = inbox[q, PXX]
            S[s, BY] = inbox[q, PYY]
            S[s, BVX] = inbox[q, PVX]
            S[s, BVY] = inbox[q, PVY]
            S[s, BTX] = inbox[q, PTX]
            S[s, BTY] = inbox[q, PTY]
            G[RECEIVED] += 1.0
        else:
            G[STALE] += 1.0
    ns = int(G[NSLOTS])
    # 2. silent senders, 3. candidates heard within the timeout
    horizon = t - pa[A_TIMEOUT]
    xi0 = G[GX]
    yi0 = G[GY]
    for s in range(ns):
        E.observe_silence(Ob[s], W[s], ep, t, pa[A_INTERVAL], pa[A_MAXDELAY])
        S[s, CAND] = 0.0
        S[s, NEWL] = 0.0
        if S[s, HAS] > 0 and S[s, BT] >= horizon:
            px = S[s, BX]
            py = S[s, BY]
            if pa[A_EXTRAP] > 0:
                px += S[s, BVX] * (t - S[s, BT])
                py += S[s, BVY] * (t - S[s, BT])
            S[s, PX] = px
            S[s, PY] = py
            S[s, DIST] = math.sqrt((px - xi0) ** 2 + (py - yi0) ** 2)
            S[s, CAND] = 1.0
    # 4. neighbour rule
    select_neighbours(S, ns, xi0, yi0, pa, linkp)
    # 5. births and deaths, 6. J, 7. control and extremum seeking
    nl = 0
    for s in range(ns):
        if S[s, NEWL] > 0:
            nl += 1
            if S[s, LINK] == 0.0:
                S[s, LINK] = 1.0
                S[s, OMEGA] = linkp[int(S[s, SID]), 1]
                d = pa[A_A] * math.sin(S[s, OMEGA] * t)
                ES.born_at(S[s, E0:], S[s, DIST], 0.0, pe)
                S[s, E0 + ES.ETA] = _measure(S, Ob, s, G, pa, ep, d)
                G[BORN] += 1.0
        elif S[s, LINK] > 0:
            S[s, LINK] = 0.0
            G[DIED] += 1.0
    G[NLINKS] = nl
    # the true spacing follows the commanded one through a first-order lag of
    # bandwidth ~ mu (d_ij + d_ji) ~ 2 mu / (1 + |N_i|) (rad/s); the seeker's washout
    # (J - eta) leads by atan(omega_h / w): the demodulator is shifted by the difference
    bw = 2.0 * pa[A_MU] / (1.0 + nl)
    ux = 0.0
    uy = 0.0
    for s in range(ns):
        if S[s, LINK] == 0.0:
            continue
        w = S[s, OMEGA]
        d = pa[A_A] * math.sin(w * t)
        j = _measure(S, Ob, s, G, pa, ep, d)
        S[s, JV] = j
        px, py = link_pull(xi0, yi0, S[s, PX], S[s, PY], S[s, RHAT] + d)
        ux += px
        uy += py
        phi = pa[A_PHASE] if pa[A_PHASE] >= 0.0 else math.atan2(w, bw) - math.atan2(pe[ES.P_WH], w)
        ES.step_row(S[s, E0:], j, S[s, DIST], math.sin(w * t - phi), pa[A_DT], pe)
    g = pa[A_MU] / (1.0 + nl)
    G[GUX] = g * ux
    G[GUY] = g * uy


@jit
def link_rows(S: np.ndarray, Ob: np.ndarray, G: np.ndarray, ep: np.ndarray) -> np.ndarray:
    """(k, 3): sender id, r_hat, estimated outage of each current link, by slot."""
    ns = int(G[NSLOTS])
    out = np.empty((int(G[NLINKS]), 3))
    q = 0
    for s in range(ns):
        if S[s, LINK] > 0:
            out[q, 0] = S[s, SID]
            out[q, 1] = S[s, RHAT]
            out[q, 2] = E.est_value(Ob[s], ep)
            q += 1
    return out
