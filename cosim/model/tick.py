"""Compiled control tick of one agent (see :mod:`cosim.sim.agent` for what it does).

All of one agent's state lives in a few float64 arrays, so that a tick is a few
compiled calls; every column has a name, declared once in :mod:`cosim.model.layout`
(and importable from here):

* ``G[len(Own)]``: the agent's own scalars (:class:`Own`: position, velocity, counters);
* ``S[cap, SLOT_WIDTH]``: one row per sender it has heard (a *slot*, :class:`Slot`),
  with the latest beacon, the link flag and, from :attr:`Slot.ESC`, the link's
  extremum-seeker state (:class:`cosim.model.esc.Field`);
* ``Ob[cap, ROW]`` and ``W[cap, window]``: the outage observer of each slot
  (:mod:`radios.kernels`);
* ``slot_of[n_agents]``: sender id -> slot (-1 if never heard);
* ``allowed[n_agents]`` (uint8): with the fixed neighbour rule, per possible neighbour
  whether the rule allows the link (1); empty with any other rule;
* ``pa[len(Param)]``: the parameter vector (:class:`Param`, built by name from
  :class:`cosim.model.params.AgentParams`);
* inbox rows: beacons, columns :class:`cosim.model.beacon.Col`.

A tick is :func:`deliveries`, :func:`candidates`, :func:`select_neighbours`,
:func:`births_and_deaths` and :func:`control_and_seek`, in that order (:func:`tick`).
J, the control law, its gain and the seeker's step are the compiled functions of
:mod:`radios.channel`, :mod:`cosim.model.control` and :mod:`cosim.model.esc`.
"""

from __future__ import annotations

import math

import numpy as np

from cosim.jit import jit
from cosim.model import coherence as CO
from cosim.model import control as C
from cosim.model import esc as ES
from cosim.model.beacon import Col
from cosim.model.graph import select_neighbours
from cosim.model.layout import ETA, LEVEL, R_HAT, Own, Param, Slot, Source
from cosim.model.layout import (
    J_SOURCES as J_SOURCES,  # re-exported: the layouts are importable from here
)
from cosim.model.layout import RULES as RULES
from cosim.model.layout import SEEKS as SEEKS
from cosim.model.layout import SLOT_WIDTH as SLOT_WIDTH
from cosim.model.layout import Rule as Rule
from cosim.model.layout import Seek as Seek
from radios import kernels as E
from radios.channel import index_at, shape_at


@jit
def index_j(r: float, pa: np.ndarray) -> float:
    """J(r) of eq. (8) times the J scale, ``r`` in m (at least 1e-9 m)."""
    if r < 1e-9:
        r = 1e-9
    return index_at(r, pa[Param.OUTAGE_C], pa[Param.NU_P], pa[Param.R_MIN], pa[Param.R_X], pa[Param.NU_S],
                    pa[Param.J_SCALE])


@jit
def link_omega(me: int, j: int, pa: np.ndarray) -> float:
    """The dither frequency (rad/s) of the link between ``me`` and ``j``:
    :func:`cosim.model.params.link_frequencies`' ``[j]``, by the same operations."""
    omega0 = pa[Param.OMEGA0]
    spread = pa[Param.SPREAD]
    if spread == 0.0:
        return omega0
    n = int(pa[Param.N_AGENTS])
    lo = min(me, j)
    hi = max(me, j)
    frac = ((lo * n + hi) * 0.6180339887498949) % 1.0
    return omega0 * (1.0 + spread * (2.0 * frac - 1.0))


@jit
def measure(S: np.ndarray, Ob: np.ndarray, s: int, G: np.ndarray, pa: np.ndarray,
            ep: np.ndarray, d: float) -> float:
    """J of the link in slot ``s``; ``d``: its dither now (m)."""
    src = int(pa[Param.J_SOURCE])
    if src == Source.MODEL:
        return index_j(S[s, R_HAT] + d, pa)
    if src == Source.ORACLE:
        dx = S[s, Slot.TX] - G[Own.X]
        dy = S[s, Slot.TY] - G[Own.Y]
        dz = S[s, Slot.TZ] - G[Own.Z]
        return index_j(math.sqrt(dx * dx + dy * dy + dz * dz), pa)
    if src != Source.PACKETS:
        raise ValueError("tick measure: unknown J source code")
    r = S[s, Slot.R_LAG] if pa[Param.J_LAG] > 0.0 else S[s, Slot.DIST]
    if r < 1e-9:
        r = 1e-9
    p_out = E.est_value(Ob[s], ep)
    return pa[Param.J_SCALE] * shape_at(r, pa[Param.R_MIN], pa[Param.R_X], pa[Param.NU_S]) * (1.0 - p_out)


@jit
def deliveries(G: np.ndarray, S: np.ndarray, Ob: np.ndarray, W: np.ndarray, slot_of: np.ndarray,
               inbox: np.ndarray, ep: np.ndarray, interval: float = 0.0) -> None:
    """Take the beacons first visible now: a slot per new sender, the outage observer's
    account of each (with the SNR it was received with, which only the ``snr``
    estimator reads), the latest state per sender (stale ones counted). A beacon of a
    sender's new life (a higher life in its sequence number) ends its link; the gap since
    a sender's last beacon counts in its mean silence (:func:`silence`; ``interval``: the
    beacon interval, s). Rows of a planar run have no altitude columns: their altitudes are 0."""
    spatial = inbox.shape[1] > Col.TZ
    for q in range(inbox.shape[0]):
        snd = int(inbox[q, Col.SENDER])
        s = slot_of[snd]
        new = s < 0
        if new:
            s = int(G[Own.SLOTS])
            G[Own.SLOTS] += 1.0
            slot_of[snd] = s
            S[s, :] = 0.0
            S[s, Slot.SENDER] = snd
            S[s, Slot.SEQ] = -1.0
            S[s, Slot.T_DIED] = -math.inf
        if not new and math.floor(inbox[q, Col.SEQ] / E.EPOCH) > math.floor(S[s, Slot.SEQ] / E.EPOCH):
            if S[s, Slot.LINK] > 0:
                S[s, Slot.LINK] = 0.0
                G[Own.DIED] += 1.0
            S[s, Slot.T_DIED] = -math.inf  # a new life: nothing of the old link to resume
        snr = inbox[q, Col.SNR] if inbox.shape[1] > Col.SNR else math.nan
        E.observe_packet_snr(Ob[s], W[s], ep, new, inbox[q, Col.SEQ], inbox[q, Col.T_SEND], snr)
        if inbox[q, Col.SEQ] > S[s, Slot.SEQ]:
            gap = inbox[q, Col.T_SEND] - S[s, Slot.T_SEND] if S[s, Slot.HEARD] > 0 else -1.0
            if gap >= 0.0:
                silence(S, s, gap, interval)
            CO.packet(S[s], snr, gap, interval)
            S[s, Slot.HEARD] = 1.0
            S[s, Slot.SEQ] = inbox[q, Col.SEQ]
            S[s, Slot.T_SEND] = inbox[q, Col.T_SEND]
            S[s, Slot.X] = inbox[q, Col.X]
            S[s, Slot.Y] = inbox[q, Col.Y]
            S[s, Slot.VX] = inbox[q, Col.VX]
            S[s, Slot.VY] = inbox[q, Col.VY]
            S[s, Slot.TX] = inbox[q, Col.TX]
            S[s, Slot.TY] = inbox[q, Col.TY]
            if spatial:
                S[s, Slot.Z] = inbox[q, Col.Z]
                S[s, Slot.VZ] = inbox[q, Col.VZ]
                S[s, Slot.TZ] = inbox[q, Col.TZ]
            G[Own.RECEIVED] += 1.0
        else:
            G[Own.STALE] += 1.0


FADE_WEIGHT = 0.05  #: the mean silence (Slot.FADE) forgets with this weight per silence (about the last 20)


@jit
def silence(S: np.ndarray, s: int, gap: float, interval: float) -> None:
    """Count in slot ``s``'s mean silence (:attr:`Slot.FADE`, s) the beacons missed before
    one sent ``gap`` s after the last heard (``interval``: the beacon interval, s): a
    gap of more than 1.5 intervals is a silence of ``gap - interval``. The mean of the
    first silences, then an average forgetting with :data:`FADE_WEIGHT` per silence."""
    if gap <= 1.5 * interval:
        return
    n = S[s, Slot.FADES] + 1.0
    S[s, Slot.FADE] += max(1.0 / n, FADE_WEIGHT) * ((gap - interval) - S[s, Slot.FADE])
    S[s, Slot.FADES] = n


@jit
def candidates(G: np.ndarray, S: np.ndarray, Ob: np.ndarray, W: np.ndarray, pa: np.ndarray,
               ep: np.ndarray, t: float) -> int:
    """Count the beacons of silent senders as missed (with ``Param.MEMORY_FADES``, each slot's
    estimator forgetting over the memory its measured coherence time sets), and mark as candidates the senders
    heard within the timeout (and, held, the neighbours heard within the hold, or within
    ``FADE_HOLD`` times their mean silence up to ``HOLD_MAX``), with their known position
    and distance; returns the number of slots in use."""
    ns = int(G[Own.SLOTS])
    horizon = t - pa[Param.TIMEOUT]
    held = t - pa[Param.HOLD]
    xi0 = G[Own.X]
    yi0 = G[Own.Y]
    zi0 = G[Own.Z]
    for s in range(ns):
        if pa[Param.MEMORY_FADES] > 0.0:  # the estimator's memory from the coherence time the slot measures
            Ob[s, E.TAU] = CO.memory_s(S[s], pa)
        E.observe_silence(Ob[s], W[s], ep, t, pa[Param.INTERVAL], pa[Param.MAX_DELAY])
        S[s, Slot.CANDIDATE] = 0.0
        S[s, Slot.SELECTED] = 0.0
        fresh = S[s, Slot.T_SEND] >= horizon
        kept = held
        if pa[Param.FADE_HOLD] > 0.0:  # a link outlives the fades its sender's silences have shown
            kept = min(held, t - min(pa[Param.FADE_HOLD] * S[s, Slot.FADE], pa[Param.HOLD_MAX]))
        if S[s, Slot.HEARD] > 0 and (fresh or (S[s, Slot.LINK] > 0 and S[s, Slot.T_SEND] >= kept)):
            px = S[s, Slot.X]
            py = S[s, Slot.Y]
            pz = S[s, Slot.Z]
            if pa[Param.EXTRAPOLATE] > 0:
                px += S[s, Slot.VX] * (t - S[s, Slot.T_SEND])
                py += S[s, Slot.VY] * (t - S[s, Slot.T_SEND])
                pz += S[s, Slot.VZ] * (t - S[s, Slot.T_SEND])
            S[s, Slot.PX] = px
            S[s, Slot.PY] = py
            S[s, Slot.PZ] = pz
            S[s, Slot.DIST] = math.sqrt((px - xi0) ** 2 + (py - yi0) ** 2 + (pz - zi0) ** 2)
            S[s, Slot.CANDIDATE] = 1.0 if fresh else 2.0
    return ns


@jit
def births_and_deaths(G: np.ndarray, S: np.ndarray, Ob: np.ndarray, pa: np.ndarray,
                      ep: np.ndarray, pe: np.ndarray, t: float, ns: int) -> int:
    """A selected sender without a link gets one (SPEC 2.3: ``r_hat`` at its spacing,
    ``eta`` = J now, its dither amplitude ``Param.A`` or, under ``esc.dither = "measured"``,
    the law's from the coherence time its slot has measured,
    :func:`cosim.model.coherence.dither_of`; or, born again within ``RESUME`` of its death,
    with the estimate and the gain's age it died with, its filters started afresh); a link no
    longer selected dies. A link that has been a neighbour for less than ``Param.SEEK_AGE`` since it was last
    born new (:attr:`Slot.LIVED`, its resumed lives counted; with ``Param.SEEK_LIFE``, since its
    last birth, new or resumed) is not sought this tick
    (``SELECTED = 2``, as :func:`control_and_seek` reads it). Returns the number of links."""
    nl = 0
    team = inherited(S, ns) if pa[Param.INHERIT] > 0.0 else math.nan
    for s in range(ns):
        if S[s, Slot.SELECTED] > 0:
            nl += 1
            if S[s, Slot.LINK] == 0.0:
                S[s, Slot.LINK] = 1.0
                S[s, Slot.OMEGA] = link_omega(int(G[Own.ID]), int(S[s, Slot.SENDER]), pa)
                S[s, Slot.R_LAG] = S[s, Slot.DIST]
                S[s, Slot.A] = CO.dither_of(S[s], pa)  # Param.A, or under esc.dither = "measured" the law's
                d = S[s, Slot.A] * math.sin(S[s, Slot.OMEGA] * t)
                if t - S[s, Slot.T_DIED] <= pa[Param.RESUME]:
                    ES.resumed_at(S[s, Slot.ESC:], S[s, Slot.DIST], 0.0)
                    if pa[Param.SEEK_LIFE] > 0.0:  # neighbours.seek_clock = "life": a resumed life is young too
                        S[s, Slot.LIVED] = 0.0
                else:
                    ES.born_at(S[s, Slot.ESC:], S[s, Slot.DIST], 0.0, pe)
                    S[s, Slot.LIVED] = 0.0
                    if team == team:  # not NaN: esc.birth_inherit, and links sought before this tick
                        S[s, R_HAT] = team
                S[s, ETA] = measure(S, Ob, s, G, pa, ep, d)
                S[s, LEVEL] = S[s, ETA]
                G[Own.BORN] += 1.0
            if S[s, Slot.LIVED] < pa[Param.SEEK_AGE] and S[s, Slot.SELECTED] == 1.0:
                S[s, Slot.SELECTED] = 3.0 if pa[Param.YOUNG_HOLD] > 0.0 else 2.0  # young (neighbours.seek_age): not sought
            S[s, Slot.LIVED] += pa[Param.DT]
        elif S[s, Slot.LINK] > 0:
            S[s, Slot.LINK] = 0.0
            S[s, Slot.T_DIED] = t
            G[Own.DIED] += 1.0
    G[Own.LINKS] = nl
    return nl


@jit
def j_lag(ob: np.ndarray, pa: np.ndarray) -> float:
    """The lag (s) by which J from packets and its spacing are lagged alike on the link whose outage
    observer is ``ob``: ``Param.J_LAG``, or with ``Param.MEMORY_FADES`` the mean lag of its own
    memory ``tau`` (``lam / (1 - lam) T``, ``lam = exp(-T / tau)``, as
    :meth:`radios.estimators.EstimatorParams.lag_s`)."""
    if pa[Param.MEMORY_FADES] <= 0.0 or ob[E.TAU] <= 0.0:
        return pa[Param.J_LAG]
    lam = math.exp(-pa[Param.INTERVAL] / ob[E.TAU])
    return lam / (1.0 - lam) * pa[Param.INTERVAL]


@jit
def inherited(S: np.ndarray, ns: int) -> float:
    """The estimate (m) a link born new this tick starts with under ``esc.birth_inherit``:
    the median of ``r_hat`` over the agent's links (of the first ``ns`` slots) alive before
    this tick's births and still sought; NaN when there is none (the link starts at its
    spacing, SPEC 2.3: so do the links born together at the start). Where every link seeks
    the same optimum, a link born long (a Gabriel witness gone) starts near the agent's estimate."""
    vals = np.empty(ns)
    m = 0
    for q in range(ns):
        if S[q, Slot.LINK] > 0.0 and S[q, Slot.SELECTED] == 1.0:
            vals[m] = S[q, R_HAT]
            m += 1
    return float(np.median(vals[:m])) if m else math.nan


@jit
def rest_at_spacing(S: np.ndarray, Ob: np.ndarray, s: int, G: np.ndarray, pa: np.ndarray, ep: np.ndarray,
                    move: bool = True) -> None:
    """The seeker of a link not sought (``Param.SEEK``) rests at its spacing: ``r_hat`` at the
    spacing low-passed by its washout filter (m; not the dither, so a link that stops being sought
    for a tick or two keeps its place), its filters afresh at the spacing and J now, the gain's
    age kept, as :func:`cosim.model.esc.resumed_at`. Sought again, it starts where the geometry
    has put it instead of at a spacing it had long ago. Without ``move`` (a young link held,
    ``Param.YOUNG_HOLD``) ``r_hat`` stays where it is, its filters afresh all the same."""
    if move:
        S[s, R_HAT] = S[s, Slot.ESC + ES.R_LP]
    S[s, Slot.R_LAG] = S[s, Slot.DIST]
    ES.resumed_at(S[s, Slot.ESC:], S[s, Slot.DIST], 0.0)
    S[s, ETA] = measure(S, Ob, s, G, pa, ep, 0.0)
    S[s, LEVEL] = S[s, ETA]


@jit
def control_and_seek(G: np.ndarray, S: np.ndarray, Ob: np.ndarray, pa: np.ndarray, ep: np.ndarray,
                     pe: np.ndarray, t: float, ns: int, nl: int) -> None:
    """Measure J on every link, step its extremum seeker, and set the velocity command
    of eq. (10) from the links' pulls (with ``r_hat`` before the step); each link dithers by its own
    amplitude (:attr:`Slot.A`), under ``esc.dither = "measured"`` low-passed over ``DITHER_TAU`` towards
    the law's from the coherence time it measures."""
    bw = C.bandwidth(pa[Param.MU], nl)
    xi0 = G[Own.X]
    yi0 = G[Own.Y]
    zi0 = G[Own.Z]
    ux = 0.0
    uy = 0.0
    uz = 0.0
    for s in range(ns):
        if S[s, Slot.LINK] == 0.0:
            continue
        if S[s, Slot.SELECTED] > 2.0:  # young, held (Param.YOUNG_HOLD): pulled to its r_hat, its seeker not run
            S[s, Slot.R_CMD] = S[s, R_HAT]
            px, py, pz = C.link_pull_3d(xi0, yi0, zi0, S[s, Slot.PX], S[s, Slot.PY], S[s, Slot.PZ], S[s, Slot.R_CMD])
            ux += px
            uy += py
            uz += pz
            rest_at_spacing(S, Ob, s, G, pa, ep, False)
            continue
        if S[s, Slot.SELECTED] > 1.0:  # not sought (Param.SEEK): commanded at its spacing, it pulls not
            S[s, Slot.R_CMD] = S[s, Slot.DIST]
            rest_at_spacing(S, Ob, s, G, pa, ep)
            continue
        w = S[s, Slot.OMEGA]
        if pa[Param.DITHER_T0] > 0.0:  # esc.dither = "measured": towards the law, low-passed (no step)
            S[s, Slot.A] += min(pa[Param.DT] / pa[Param.DITHER_TAU], 1.0) * (CO.dither_of(S[s], pa) - S[s, Slot.A])
        a = S[s, Slot.A]
        d = a * math.sin(w * t)
        S[s, Slot.R_CMD] = S[s, R_HAT] + d
        px, py, pz = C.link_pull_3d(xi0, yi0, zi0, S[s, Slot.PX], S[s, Slot.PY], S[s, Slot.PZ], S[s, Slot.R_CMD])
        ux += px
        uy += py
        uz += pz
        if S[s, Slot.CANDIDATE] > 1.0:
            continue  # held through a silence: J says nothing of the spacing, the seeker stands still
        r = S[s, Slot.DIST]
        if pa[Param.J_LAG] > 0.0:  # the spacing as the outage estimate sees it
            S[s, Slot.R_LAG] += min(pa[Param.DT] / j_lag(Ob[s], pa), 1.0) * (r - S[s, Slot.R_LAG])
            r = S[s, Slot.R_LAG]
        j = measure(S, Ob, s, G, pa, ep, d)
        S[s, Slot.J] = j
        phi = pa[Param.PHASE] if pa[Param.PHASE] >= 0.0 else ES.auto_phase(w, bw, pe[ES.P_WH])
        ES.step_row(S[s, Slot.ESC:], j, r, math.sin(w * t - phi), pa[Param.DT], pe, a)
    g = C.gain(pa[Param.MU], nl)
    G[Own.UX] = g * ux
    G[Own.UY] = g * uy
    G[Own.UZ] = g * uz


@jit
def seek_inputs(rows: np.ndarray, G: np.ndarray, S3: np.ndarray, pa: np.ndarray, pe: np.ndarray, t: float,
                at: np.ndarray, out: np.ndarray) -> int:
    """What :func:`control_and_seek` at ``t`` (s) gave the seeker of each link it measured J
    on (a user's seeker: would have given), by the same operations, for the agents of rows
    ``rows`` (of ``G`` and ``S3``): ``at[m] = (row, slot)`` and ``out[m] = (j, r, s)``, ``r`` the
    spacing (m), ``s`` the demodulating ``sin(w t - phi)``; returns how many links."""
    m = 0
    for q in range(rows.size):
        k = rows[q]
        S = S3[k]
        bw = C.bandwidth(pa[Param.MU], int(G[k, Own.LINKS]))
        for s in range(int(G[k, Own.SLOTS])):
            if S[s, Slot.LINK] == 0.0 or S[s, Slot.CANDIDATE] > 1.0 or S[s, Slot.SELECTED] > 1.0:
                continue
            w = S[s, Slot.OMEGA]
            phi = pa[Param.PHASE] if pa[Param.PHASE] >= 0.0 else ES.auto_phase(w, bw, pe[ES.P_WH])
            at[m, 0] = k
            at[m, 1] = s
            out[m, 0] = S[s, Slot.J]
            out[m, 1] = S[s, Slot.R_LAG] if pa[Param.J_LAG] > 0.0 else S[s, Slot.DIST]
            out[m, 2] = math.sin(w * t - phi)
            m += 1
    return m


@jit
def tick(G: np.ndarray, S: np.ndarray, Ob: np.ndarray, W: np.ndarray, slot_of: np.ndarray,
         allowed: np.ndarray, inbox: np.ndarray, pa: np.ndarray, ep: np.ndarray, pe: np.ndarray,
         t: float) -> None:
    """One control tick at time ``t`` (s) with the beacons ``inbox`` first visible now.

    The caller guarantees room for new slots (a slot per inbox row is always enough)."""
    deliveries(G, S, Ob, W, slot_of, inbox, ep, pa[Param.INTERVAL])
    ns = candidates(G, S, Ob, W, pa, ep, t)
    select_neighbours(S, ns, G[Own.X], G[Own.Y], pa, allowed, G[Own.Z])
    nl = births_and_deaths(G, S, Ob, pa, ep, pe, t, ns)
    control_and_seek(G, S, Ob, pa, ep, pe, t, ns, nl)


@jit
def slot_estimates(Ob: np.ndarray, ns: int, ep: np.ndarray) -> np.ndarray:
    """The estimated outage of the sender in each of the first ``ns`` slots."""
    out = np.empty(ns)
    for s in range(ns):
        out[s] = E.est_value(Ob[s], ep)
    return out


@jit
def link_rows(S: np.ndarray, Ob: np.ndarray, G: np.ndarray, ep: np.ndarray) -> np.ndarray:
    """(k, 3): sender id, r_hat (m), estimated outage of each current link, by slot."""
    ns = int(G[Own.SLOTS])
    out = np.empty((int(G[Own.LINKS]), 3))
    q = 0
    for s in range(ns):
        if S[s, Slot.LINK] > 0:
            out[q, 0] = S[s, Slot.SENDER]
            out[q, 1] = S[s, R_HAT]
            out[q, 2] = E.est_value(Ob[s], ep)
            q += 1
    return out


@jit
def link_sought(S: np.ndarray, G: np.ndarray) -> np.ndarray:
    """(k,) bool, in :func:`link_rows`' order: whether the seeker runs on each current link
    (``Param.SEEK``; a link it does not run on is commanded at its spacing, its r_hat resting there:
    :func:`rest_at_spacing`)."""
    ns = int(G[Own.SLOTS])
    out = np.empty(int(G[Own.LINKS]), dtype=np.bool_)
    q = 0
    for s in range(ns):
        if S[s, Slot.LINK] > 0:
            out[q] = S[s, Slot.SELECTED] <= 1.0
            q += 1
    return out


@jit
def team_tick(due: np.ndarray, G: np.ndarray, S3: np.ndarray, O3: np.ndarray, W3: np.ndarray,
              slot_of2: np.ndarray, allowed2: np.ndarray, inbox: np.ndarray, lo: np.ndarray, hi: np.ndarray,
              pa: np.ndarray, ep: np.ndarray, pe: np.ndarray, t: float, integrate: bool) -> None:
    """:func:`tick` of every agent ``due[q]`` (a row of the team's blocks: ``G``, ``S3``,
    ``O3``, ``W3``, ``slot_of2``, ``allowed2``) at time ``t`` (s), with the beacons
    ``inbox[lo[q]:hi[q]]``; first, with ``integrate``, its position over the last tick
    (``x += dt u``, the altitude too). The agents' ticks are independent given their inboxes, each the very
    computation of its own :func:`tick` on its own rows alone, so threads may share the
    agents among them (the kernel releases the GIL): the result does not depend on it."""
    dt = pa[Param.DT]
    for q in range(due.size):
        k = due[q]
        g = G[k]
        if integrate:
            g[Own.X] += dt * g[Own.UX]
            g[Own.Y] += dt * g[Own.UY]
            g[Own.Z] += dt * g[Own.UZ]
        tick(g, S3[k], O3[k], W3[k], slot_of2[k], allowed2[k], inbox[lo[q]:hi[q]], pa, ep, pe, t)


@jit
def team_due(due: np.ndarray, next_beacon: np.ndarray, crash_tick: np.ndarray, tick: int, period: int,
             out: np.ndarray) -> int:
    """The members ``due`` (rows) that send a beacon at ``tick`` (their next one is due, and they
    do not crash at it), in their order, into ``out``; their next beacon advanced by ``period``
    ticks. Returns how many."""
    m = 0
    for q in range(due.size):
        k = due[q]
        if next_beacon[k] == tick and crash_tick[k] != tick:
            out[m] = k
            m += 1
            next_beacon[k] += period
    return m


@jit
def team_beacons(due: np.ndarray, G: np.ndarray, ids: np.ndarray, seq: np.ndarray, tick: int, dt: float,
                 out: np.ndarray) -> None:
    """The beacon rows (:class:`cosim.model.beacon.Col`, life 0) of the agents ``due`` (rows
    of ``G``; their ids ``ids[k]``, sequence numbers ``seq[k]``, advanced) sent at ``tick``,
    into ``out[q]``: as :meth:`cosim.sim.agent.Agent._beacon` sends them (with the altitude
    columns when ``out`` has them: a 3-D run)."""
    spatial = out.shape[1] > Col.TZ
    t = tick * dt
    for q in range(due.size):
        k = due[q]
        g = G[k]
        x = g[Own.X]
        y = g[Own.Y]
        row = out[q]
        row[Col.SENDER] = ids[k]
        row[Col.SEQ] = seq[k]
        row[Col.TICK] = tick
        row[Col.T_SEND] = t
        row[Col.X] = x
        row[Col.Y] = y
        row[Col.VX] = g[Own.UX]
        row[Col.VY] = g[Own.UY]
        row[Col.TX] = x
        row[Col.TY] = y
        row[Col.ORIGIN] = ids[k]
        if spatial:
            row[Col.SNR] = math.nan
            row[Col.Z] = g[Own.Z]
            row[Col.VZ] = g[Own.UZ]
            row[Col.TZ] = g[Own.Z]
        seq[k] += 1
