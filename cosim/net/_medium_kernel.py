"""Compiled helpers of :mod:`cosim.net.medium`: the fates of the pairs within range
(found by :mod:`cosim.net._pairs_kernel`), visibility ticks and the receivers' checks; the delivery ring's grouping by receiver. The medium's kernels take its
parameter vector (:class:`Par`) and the radio's arrays (:func:`link`) rather than their
scalars one by one."""

from __future__ import annotations

import math
from enum import IntEnum
from typing import Any

import numpy as np

from cosim.jit import jit
from cosim.model.beacon import ORIGIN, SNR, Col
from cosim.net._pairs_kernel import all_pairs
from radios.kernels import EPOCH, decide_link, quantise_db, snr_link
from radios.shadowing import shadow_db
from radios.ticks import visible_tick


class Par(IntEnum):
    """Entries of a medium's parameter vector (:meth:`cosim.net.medium.Medium.params`), the scalars
    its compiled kernels take, each as a float64 (codes, counts and flags are exact in it); the
    arrays they take are the radio's (:func:`link`). The tick's ``Param`` is the same style."""

    CUTOFF = 0  #: the radio's range cutoff, m
    DT = 1  #: the control tick, s
    OUTAGE_C = 2  #: c of P_out = 1 - exp(-c r^nu_p) (:meth:`radios.Radio.link_args`)
    NU_P = 3  #: the outage's path-loss exponent
    USE_OUTAGE = 4  #: 1: the Rayleigh outage is drawn
    P_EXTRA = 5  #: the probability of an extra, independent loss
    DELAY_CODE = 6  #: the delay model's code
    FIFO = 7  #: 1: each link delivers in order
    SNR_ON = 8  #: 1: the received SNR is measured (the medium has a report)
    FADED = 9  #: 1: a fading field (:meth:`radios.Radio.snr_args`)
    SNR0_DB = 10  #: the SNR at ``R0``, dB
    R0 = 11  #: the SNR's reference distance, m
    REPORT_STEP = 12  #: the reported SNR's step, dB (:class:`radios.SnrReport`)
    REPORT_MIN = 13  #: dB
    REPORT_MAX = 14  #: dB
    N_AGENTS = 15  #: agents in the team
    ORIGIN_COL = 16  #: the column of who really sent a row as received (< 0: none)
    ARENA = 17  #: |x|, |y| bound of the receivers' checks, m (:class:`cosim.net.medium.Defence`)
    MAX_DELAY = 18  #: the largest delay the checks allow, s
    TOLERANCE = 19  #: the checks' slack on send times, s
    BEACON_TICKS = 20  #: a sender's beacon period, ticks
    SH_ON = 21  #: 1: every link is shadowed (:class:`radios.ShadowField`)
    SH_SIGMA = 22  #: the shadowing's standard deviation, dB
    SH_INV_D = 23  #: 1 / its decorrelation distance, 1/m


NPAR = len(Par)
#: the shadow record of a medium without shadowing (:func:`link`)
NO_SHADOW = (0, np.zeros((1, 1, 5)), np.zeros(1, dtype=np.bool_))


def link(radio: Any, shadow: Any = None) -> tuple[Any, ...]:
    """The arrays the kernels take beside :class:`Par`: the radio's ``(prefix, dp, last_arrival,
    mem, fd)`` of :meth:`radios.Radio.link_args` and :meth:`radios.Radio.snr_args` (updated in
    place by the kernels; ``mem`` None: no loss model with memory, compiled away), then the
    shadow field's ``(seed, table, ready)`` (:class:`radios.ShadowField`; None: none)."""
    prefix, _, _, _, _, _, dp, _, last_arrival, mem = radio.link_args()
    sh = NO_SHADOW if shadow is None else (shadow.seed, shadow._table, shadow._ready)
    return prefix, dp, last_arrival, mem, radio.snr_args()[0], sh


@jit
def visible(cause: np.ndarray, arrival: np.ndarray, b: np.ndarray, rec: np.ndarray,
            rows: np.ndarray, dt: float, counts: np.ndarray, out: tuple) -> int:
    """Count causes into ``counts`` and write the delivered pairs into ``out`` = (receiver,
    first visible tick, beacon index); returns how many were delivered."""
    out_r, out_t, out_b = out
    q = 0
    for k in range(cause.shape[0]):
        c = cause[k]
        counts[c] += 1
        if c == 0:
            out_t[q] = visible_tick(arrival[k], rows[b[k], Col.TICK], dt)
            out_r[q] = rec[k]
            out_b[q] = b[k]
            q += 1
    return q


@jit
def fates(rows: np.ndarray, cand: np.ndarray, pos: np.ndarray, at: np.ndarray, pairs: tuple,
          par: np.ndarray, lk: tuple, counts: np.ndarray, out: tuple) -> int:
    """The radio's decision of each pair (:func:`radios.kernels.decide_link`: a one-pass radio,
    its loss models with memory included) and :func:`visible`, in one pass and in pair order,
    with the medium's parameters ``par`` (:class:`Par`) and arrays ``lk`` (:func:`link`): of
    ``pairs`` = (beacon index, receiver, distance (m)) found before (:func:`grid_pairs`, a MAC's
    frames), or if they are empty of those of :func:`all_pairs` (beacon ``b``'s candidates
    ``cand``, sorted, at ``pos[at[b]]``). Each pair is decided at the distance of its link's
    shadowing (with ``Par.SH_ON``: :func:`radios.shadowing.shadow_db` of the link of the agent
    that really sent it, at its true position, and the receiver;
    :meth:`radios.ShadowField.effective_distance`), its delay counted from the beacon's send
    time. The causes are counted into ``counts`` (``counts[0]``: delivered) and the delivered
    pairs written into ``out`` = (receiver, first visible tick, beacon index, reported SNR (dB,
    with ``Par.SNR_ON``: :func:`radios.kernels.snr_link`, :func:`radios.kernels.quantise_db`)).
    Returns how many were delivered."""
    pb, pr, pd = pairs
    if pb.shape[0] == 0:
        n = rows.shape[0] * cand.shape[0]
        pb = np.empty(n, dtype=np.int64)
        pr = np.empty(n, dtype=np.int64)
        pd = np.empty(n)
        n = all_pairs(rows, cand, pos, at, par[Par.CUTOFF], pb, pr, pd)
        pb, pr, pd = pb[:n], pr[:n], pd[:n]
    prefix, dp, last_arrival, mem, fd, (seed, table, ready) = lk
    out_r, out_t, out_b, out_s = out
    outage_c, nu_p, use_outage, p_extra = par[Par.OUTAGE_C], par[Par.NU_P], par[Par.USE_OUTAGE] != 0.0, par[Par.P_EXTRA]
    delay_code, fifo, dt = int(par[Par.DELAY_CODE]), par[Par.FIFO] != 0.0, par[Par.DT]
    snr_on, faded, snr0_db, r0 = par[Par.SNR_ON] != 0.0, par[Par.FADED] != 0.0, par[Par.SNR0_DB], par[Par.R0]
    sh_on, n_agents, sigma, inv_d = par[Par.SH_ON] != 0.0, int(par[Par.N_AGENTS]), par[Par.SH_SIGMA], par[Par.SH_INV_D]
    one_a = np.empty(1, dtype=np.int64)
    one_b = np.empty(1, dtype=np.int64)
    pa = np.empty((1, 2))
    pp = np.empty((1, 2))
    s_out = np.empty(1)
    q = 0
    for k in range(pb.shape[0]):
        b = pb[k]
        r = pr[k]
        d = pd[k]
        if sh_on:
            one_a[0] = np.int64(rows[b, ORIGIN])
            one_b[0] = r
            pa[0, 0] = rows[b, Col.TX]
            pa[0, 1] = rows[b, Col.TY]
            c = index_of(cand, r)
            pp[0, 0] = pos[at[b], c, 0]
            pp[0, 1] = pos[at[b], c, 1]
            shadow_db(seed, n_agents, table, ready, sigma, inv_d, one_a, one_b, pa, pp, s_out)
            d = d * 10.0 ** (-s_out[0] / (10.0 * nu_p))
        snd = np.int64(rows[b, Col.SENDER])
        seq = np.int64(rows[b, Col.SEQ])
        t_send = rows[b, Col.T_SEND]
        cause, arrival = decide_link(prefix, snd, seq, t_send, r, d, 0, outage_c, nu_p, use_outage, p_extra,
                                     delay_code, dp, fifo, last_arrival, mem)
        counts[cause] += 1
        if cause != 0:
            continue
        out_t[q] = visible_tick(arrival, rows[b, Col.TICK], dt)
        out_r[q] = r
        out_b[q] = b
        if snr_on:
            db = snr_link(prefix, fd, faded, snd, seq, r, t_send, d, snr0_db, r0, nu_p, use_outage)
            out_s[q] = quantise_db(db, par[Par.REPORT_STEP], par[Par.REPORT_MIN], par[Par.REPORT_MAX])
        q += 1
    return q


@jit
def index_of(cand: np.ndarray, r: int) -> int:
    """Where agent ``r`` is among the sorted ``cand`` (np.searchsorted, side="left")."""
    lo = 0
    hi = cand.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if cand[mid] < r:
            lo = mid + 1
        else:
            hi = mid
    return lo


#: reasons of :func:`check`, in the order they are tested (code = 1 + index)
CHECKS = ("nonfinite", "arena", "sender", "time", "seq")


@jit
def check(ticks: np.ndarray, prow: np.ndarray, par: np.ndarray, codes: np.ndarray) -> int:
    """The receivers' checks of :meth:`cosim.net.medium.Medium.deliver`, per delivered pair
    (row ``prow[k]`` first visible at ``ticks[k]``), with the parameters ``par``
    (:class:`Par`: the team's size, the origin column, the tick and the
    :class:`cosim.net.medium.Defence`): ``codes[k]`` = 0 if it passes, else 1 + the index
    in :data:`CHECKS` of the first that fails. Returns how many failed. The same comparisons as the NumPy
    reference ``_check_numpy`` of ``tests/cosim/test_medium.py``, NaN included (a comparison with
    NaN is false)."""
    n_agents = int(par[Par.N_AGENTS])
    origin_col = int(par[Par.ORIGIN_COL])
    dt = par[Par.DT]
    arena = par[Par.ARENA]
    tolerance = par[Par.TOLERANCE]
    beacon_ticks = int(par[Par.BEACON_TICKS])
    bad = 0
    late = par[Par.MAX_DELAY] + dt + tolerance
    for k in range(prow.shape[0]):
        c = 0
        if not (math.isfinite(prow[k, Col.T_SEND]) and math.isfinite(prow[k, Col.X]) and math.isfinite(prow[k, Col.Y])
                and math.isfinite(prow[k, Col.VX]) and math.isfinite(prow[k, Col.VY])):
            c = 1
        elif abs(prow[k, Col.X]) > arena or abs(prow[k, Col.Y]) > arena:
            c = 2
        else:
            s = prow[k, Col.SENDER]
            if s < 0 or s >= n_agents or s != math.floor(s) or (origin_col >= 0 and s != prow[k, origin_col]):
                c = 3
            else:
                t = float(ticks[k])
                age = t * dt - prow[k, Col.T_SEND]
                if age < -tolerance or age > late or abs(prow[k, Col.T_SEND] - prow[k, Col.TICK] * dt) > tolerance:
                    c = 4
                else:
                    q = prow[k, Col.SEQ]
                    if q < 0:
                        c = 5
                    elif math.isfinite(q) and q % EPOCH > t / beacon_ticks + 2:
                        c = 5
        codes[k] = c
        if c:
            bad += 1
    return bad


@jit
def by_receiver(rec: np.ndarray, order: np.ndarray, ids: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> int:
    """``order``: the stable argsort of ``rec`` (as ``np.argsort(rec, kind="stable")``);
    ``ids[i]``, ``[lo[i], hi[i])``: each receiver and its run in that order, by
    increasing receiver. Returns how many receivers. A counting sort: receivers are
    agent ids, a short range (and numba compiles NumPy's sorts in a second)."""
    m = rec.shape[0]
    if m == 0:
        return 0
    low = rec[0]
    top = rec[0]
    for j in range(m):
        low = min(low, rec[j])
        top = max(top, rec[j])
    at = np.zeros(top - low + 1, dtype=np.int64)  # per receiver: its count, then the next place of its run
    for j in range(m):
        at[rec[j] - low] += 1
    k = 0
    start = 0
    for v in range(top - low + 1):
        if at[v]:
            ids[k] = v + low
            lo[k] = start
            start += at[v]
            hi[k] = start
            at[v] = lo[k]
            k += 1
    for j in range(m):
        v = rec[j] - low
        order[at[v]] = j
        at[v] += 1
    return k


@jit
def received(rows: np.ndarray, q: int, out: tuple, par: np.ndarray, rejected: np.ndarray,
             out_rows: np.ndarray) -> int:
    """The ``q`` delivered pairs ``out`` = (receiver, tick, beacon index, SNR; as :func:`fates`
    writes them) as received: each one's row (the beacon's columns, with its reported SNR
    or NaN in column :data:`cosim.model.beacon.SNR`) into ``out_rows``, then the receivers'
    :func:`check`; the pairs that fail one are counted into ``rejected`` (by code) and
    dropped (receivers and ticks moved up in ``out``). Returns how many are left."""
    out_r, out_t, out_b, out_s = out
    snr_on = par[Par.SNR_ON] != 0.0
    w = rows.shape[1]  # the SNR's column is the last of a planar row, before the altitudes of a row in space
    for k in range(q):
        b = out_b[k]
        for c in range(w):
            out_rows[k, c] = rows[b, c]
        out_rows[k, SNR] = out_s[k] if snr_on else math.nan
    codes = np.empty(q, dtype=np.int8)
    if check(out_t[:q], out_rows[:q], par, codes) == 0:
        return q
    k = 0
    for j in range(q):
        if codes[j]:
            rejected[codes[j]] += 1
            continue
        if k < j:
            out_r[k] = out_r[j]
            out_t[k] = out_t[j]
            for c in range(out_rows.shape[1]):  # not a slice: that compiles numba's shape checks, a second
                out_rows[k, c] = out_rows[j, c]
        k += 1
    return k


@jit
def deliver(rows: np.ndarray, cand: np.ndarray, pos: np.ndarray, at: np.ndarray, pairs: tuple,
            par: np.ndarray, lk: tuple, counts: np.ndarray, out: tuple) -> int:
    """:meth:`cosim.net.medium.Medium.deliver` of a medium without a MAC, faults or shadowing,
    in one pass: :func:`fates` (the same arguments), then :func:`received`. ``out`` =
    (receiver, first visible tick, row as received, the receivers' rejections by code), with
    room for every pair: written with the pairs delivered and passing the checks; returns how
    many."""
    out_r, out_t, out_rows, rejected = out
    m = out_r.shape[0]
    found = (out_r, out_t, np.empty(m, dtype=np.int64), np.empty(m if par[Par.SNR_ON] != 0.0 else 0))
    q = fates(rows, cand, pos, at, pairs, par, lk, counts, found)
    return received(rows, q, found, par, rejected, out_rows)


@jit
def open_count(taken: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> int:
    """Rows of the open receivers not taken yet: the sum of ``hi - lo`` where not ``taken``."""
    n = 0
    for i in range(taken.size):
        if not taken[i]:
            n += hi[i] - lo[i]
    return n


@jit
def window_rows(local: np.ndarray, remote: np.ndarray, ocol: int, start: int, out: np.ndarray, at: np.ndarray
                ) -> None:
    """The beacon rows of ``local`` then ``remote`` into ``out`` sorted by (tick, origin (column
    ``ocol``), seq), stable (as ``np.lexsort`` of their concatenation), and each one's send tick
    less ``start`` into ``at``."""
    n1 = local.shape[0]
    n = n1 + remote.shape[0]
    w = local.shape[1]
    cat = np.empty((n, w))
    for i in range(n1):
        for c in range(w):
            cat[i, c] = local[i, c]
    for i in range(n - n1):
        for c in range(w):
            cat[n1 + i, c] = remote[i, c]
    key = np.empty(n)
    for i in range(n):
        key[i] = cat[i, Col.SEQ]
    order = np.argsort(key, kind="mergesort")  # stable sorts by seq, then origin, then tick: lexsort's order
    for i in range(n):
        key[i] = cat[order[i], ocol]
    order = order[np.argsort(key, kind="mergesort")]
    for i in range(n):
        key[i] = cat[order[i], Col.TICK]
    order = order[np.argsort(key, kind="mergesort")]
    for i in range(n):
        k = order[i]
        for c in range(w):
            out[i, c] = cat[k, c]
        at[i] = np.int64(cat[k, Col.TICK]) - start


@jit
def ordered(rows: np.ndarray, tcol: int, ocol: int) -> bool:
    """Whether ``rows`` are in (column ``tcol``, column ``ocol``) order (ties allowed)."""
    for i in range(1, rows.shape[0]):
        t0, t1 = rows[i - 1, tcol], rows[i, tcol]
        if t1 < t0 or (t1 == t0 and rows[i, ocol] < rows[i - 1, ocol]):
            return False
    return True


@jit
def take_spans(ids: np.ndarray, lo: np.ndarray, hi: np.ndarray, taken: np.ndarray,
               receivers: np.ndarray, out_lo: np.ndarray, out_hi: np.ndarray) -> None:
    """Per receiver of ``receivers`` (ascending), the span ``lo:hi`` of the open receivers
    ``ids`` (ascending) it has and has not taken yet (marked taken now), into ``out_lo``,
    ``out_hi``; ``0:0`` if none."""
    out_lo[:] = 0
    out_hi[:] = 0
    i = 0
    for q in range(receivers.shape[0]):
        r = receivers[q]
        while i < ids.shape[0] and ids[i] < r:
            i += 1
        if i < ids.shape[0] and ids[i] == r and not taken[i]:
            taken[i] = True
            out_lo[q] = lo[i]
            out_hi[q] = hi[i]


@jit
def by_receiver_at(rec: np.ndarray, ticks: np.ndarray, tick: int, order: np.ndarray, ids: np.ndarray,
                   lo: np.ndarray, hi: np.ndarray) -> int:
    """:func:`by_receiver` of pairs that are all first visible at ``tick``; -1 (nothing
    written) if one is not."""
    for j in range(ticks.shape[0]):
        if ticks[j] != tick:
            return -1
    return by_receiver(rec, order, ids, lo, hi)
