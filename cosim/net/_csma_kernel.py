""":meth:`cosim.net.medium.Medium.deliver` through a ``csma`` MAC in one compiled call
(:func:`csma_deliver`): the Access's steps (:mod:`cosim.net._access_kernel`), the MAC's own
(:func:`radios.kernels.csma_advance` and the others), the pairs, their reception and the
radio's decision, in the order and with the arithmetic of the staged path
(:meth:`cosim.net.medium.Medium._mac_fates` and the receivers' checks), which it is tested
against (tests/cosim/test_mac_one_pass.py)."""

from __future__ import annotations

import math

import numpy as np

from cosim.jit import jit
from cosim.model.beacon import ORIGIN, RX_WIDTH, Col
from cosim.net._access_kernel import count_frames, final_ticks, offer_rows, take_rows
from cosim.net._medium_kernel import CHECKS, Par, fates, index_of, received
from cosim.net._pairs_kernel import all_pairs, grid_pairs
from radios.kernels import CAUSE_NAMES, csma_advance, csma_offer, mac_receive
from radios.mac import COLLIDED, HALF_DUPLEX, QUEUE_DROPPED

_SENDER, _TICK, _SEQ, _T_SEND = int(Col.SENDER), int(Col.TICK), int(Col.SEQ), int(Col.T_SEND)
#: slots of a medium's tally of :func:`csma_deliver` (added to its counters when they are read):
#: pairs sent (within the cutoff), decided by the radio, rows refused as frames, the MAC's losses,
#: then the radio's causes (from ``T_CAUSE``, by code) and the receivers' checks (from ``T_CHECK``,
#: by code, 1 + index in ``cosim.net._medium_kernel.CHECKS``)
T_SENT, T_DECIDED, T_FRAME, T_COLLIDED, T_HALF_DUPLEX, T_QUEUE_DROPPED, T_EXPIRED = range(7)
T_CAUSE = 7
T_CHECK = T_CAUSE + len(CAUSE_NAMES)
T_LEN = T_CHECK + 1 + len(CHECKS)  # the checks' codes from 1 (slot T_CHECK itself unused)


@jit
def _before(a: float, b: float) -> bool:
    """``a`` sorts before ``b`` as NumPy sorts floats (NaN last)."""
    return a < b or (b != b and a == a)


@jit
def _pair_before(frows: np.ndarray, rec: np.ndarray, fb: np.ndarray, i: int, j: int) -> bool:
    """Pair ``i`` sorts before pair ``j`` by (sender, seq, receiver) (``np.lexsort``'s keys)."""
    si = frows[fb[i], _SENDER]
    sj = frows[fb[j], _SENDER]
    if _before(si, sj):
        return True
    if _before(sj, si):
        return False
    qi = frows[fb[i], _SEQ]
    qj = frows[fb[j], _SEQ]
    if _before(qi, qj):
        return True
    if _before(qj, qi):
        return False
    return rec[i] < rec[j]


@jit
def csma_deliver(rows: np.ndarray, span: tuple, cand: np.ndarray, pos: np.ndarray, grid: bool, access: tuple,
                 par: np.ndarray, lk: tuple, tally: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, int]:
    """:meth:`cosim.net.medium.Medium.deliver` of the beacons ``rows`` sent in ticks
    ``[start, end)`` through a csma MAC advanced from ``reached`` to ``horizon`` (ns, ``end dt``;
    ``span = (start, end, reached, horizon)``), for the receivers ``cand`` (sorted) at ``pos``
    ((T, k, 2): at ticks ``end - T .. end - 1``), with no faults on the medium and a one-pass
    radio; ``access``: the Access's state, its MAC's and its reception's
    (:meth:`cosim.net.access.Access.kernel_args`); ``par``, ``lk``: the medium's parameters and
    the radio's arrays (:class:`cosim.net._medium_kernel.Par`, :func:`cosim.net._medium_kernel.link`).
    In order: :func:`offer_rows`, the MAC (:func:`radios.kernels.csma_offer`,
    :func:`radios.kernels.csma_advance`), :func:`take_rows`, :func:`count_frames`,
    :func:`final_ticks`; then the pairs within the cutoff of each final frame (``grid``: through
    the grid of cells), the MAC's reception (:func:`radios.kernels.mac_receive`), the expired
    ones, the shadowing, the radio's decision from the end of the transmission (and the SNR,
    :func:`cosim.net._medium_kernel.fates`), ordered by (sender, seq, receiver), then the
    receivers' checks (:func:`received`). Counts go to ``tally`` (slots ``T_*``). Returns how
    many pairs were delivered and passed, their receiver, first visible tick and row as
    received, and an offer time before the horizon (ns) if there was one (nothing done then),
    else -1."""
    start, end, reached, horizon = span
    (n, dt, lifetime_ns, count_sense2, last_seq, keys, krows, am, cnt, airtime_ns, iv_s, iv_e, own, jitter_ns,
     seed, mac, rx_link, rx_shadow) = access
    (airtime, _slot, _difs, _eifs, _std_freeze, _idle_access, _cw, _qcap, _sense2, fi, ff, meta, _sta, _pos,
     _q_buf, _sensed, _hi, _hf, _h_ptr) = mac  # radios.mac.CsmaMac.kernel_args, advanced by csma_advance
    cutoff = par[Par.CUTOFF]
    snr_on = par[Par.SNR_ON] != 0.0
    for i in range(n):
        own[i] = False
    for c in range(cand.shape[0]):
        own[cand[c]] = True
    z = np.empty(0, dtype=np.int64)
    none = np.empty((0, RX_WIDTH))
    if rows.shape[0]:
        refused, o_snd, o_seq, o_t, o_x, o_y = offer_rows(rows, (start, end, reached), own,
                                                          (last_seq, keys, krows, am), (dt, n, seed, jitter_ns))
        if refused < 0:
            return 0, z, z, none, o_t.min()
        tally[T_FRAME] += refused
        csma_offer(fi, ff, meta, o_snd, o_seq, o_t, o_x, o_y)
    snd, seq, t_ns, fx, fy, s_ns, e_ns, ov_ptr, ov_s, ov_q, ov_x, ov_y, _ = csma_advance(seed, horizon, mac)
    k = snd.shape[0]
    if k == 0:
        return 0, z, z, none, -1
    frows = take_rows(keys, krows, am, n, snd, seq)
    dropped = np.empty(k, dtype=np.bool_)
    t_offer = np.empty(k)
    t_start = np.empty(k)
    t_end = np.empty(k)
    for f in range(k):
        dropped[f] = s_ns[f] < 0
        t_offer[f] = np.float64(t_ns[f]) * 1e-9
        t_start[f] = math.nan if dropped[f] else np.float64(s_ns[f]) * 1e-9
        t_end[f] = math.nan if dropped[f] else np.float64(e_ns[f]) * 1e-9
    count_frames((snd, t_offer, t_start, t_end, dropped, fx, fy, ov_ptr, ov_x, ov_y), own,
                 (False, count_sense2, lifetime_ns), (airtime_ns, cnt, iv_s, iv_e, am), horizon - airtime)
    nc = cand.shape[0]
    if nc == 0:
        return 0, z, z, none, -1
    last = np.empty(k, dtype=np.int64)
    final_ticks(frows, t_end, dropped, dt, True, 0.0, last)
    n_t = pos.shape[0]
    at = np.empty(k, dtype=np.int64)
    for f in range(k):
        at[f] = min(max(last[f] - (end - n_t), 0), n_t - 1)
    # the pairs within the cutoff, but the agent that really sent the frame
    if grid:
        pb, pr, pd = _grid_pairs_at(frows, cand, pos, at, cutoff)
    else:
        pb = np.empty(k * nc, dtype=np.int64)
        pr = np.empty(k * nc, dtype=np.int64)
        pd = np.empty(k * nc)
        m = all_pairs(frows, cand, pos, at, cutoff, pb, pr, pd)
        pb, pr, pd = pb[:m], pr[:m], pd[:m]
    m = 0
    for p in range(pb.shape[0]):
        if pr[p] != np.int64(frows[pb[p], ORIGIN]):
            pb[m] = pb[p]
            pr[m] = pr[p]
            pd[m] = pd[p]
            m += 1
    pb, pr, pd = pb[:m], pr[:m], pd[:m]
    rx_x = np.empty(m)
    rx_y = np.empty(m)
    for p in range(m):
        c = index_of(cand, pr[p])
        rx_x[p] = pos[at[pb[p]], c, 0]
        rx_y[p] = pos[at[pb[p]], c, 1]
    cause = np.empty(m, dtype=np.int8)
    sir = np.empty(m)
    mac_receive(rx_link, rx_shadow, (snd, seq, fx, fy, dropped), (ov_ptr, ov_s, ov_q, ov_x, ov_y), (pb, pr, rx_x, rx_y),
                (cause, sir))
    tally[T_SENT] += m
    kb = np.empty(m, dtype=np.int64)  # the pairs the radio decides
    kr = np.empty(m, dtype=np.int64)
    kd = np.empty(m)
    kept = 0
    for p in range(m):
        c = cause[p]
        if c == COLLIDED:
            tally[T_COLLIDED] += 1
            continue
        if c == HALF_DUPLEX:
            tally[T_HALF_DUPLEX] += 1
            continue
        if c == QUEUE_DROPPED:
            tally[T_QUEUE_DROPPED] += 1
            continue
        f = pb[p]
        if not dropped[f] and round((t_end[f] - t_offer[f]) * 1e9) > lifetime_ns:
            tally[T_EXPIRED] += 1
            continue
        kb[kept] = f
        kr[kept] = pr[p]
        kd[kept] = pd[p]
        kept += 1
    tally[T_DECIDED] += kept
    out_r = np.empty(kept, dtype=np.int64)
    out_t = np.empty(kept, dtype=np.int64)
    out_b = np.empty(kept, dtype=np.int64)
    out_s = np.empty(kept if snr_on else 0)
    q = 0
    if kept:
        drows = frows.copy()  # the delay model counts from the end of the transmission
        for f in range(k):
            drows[f, _T_SEND] = t_end[f]
        q = fates(drows, cand, pos, at, (kb[:kept], kr[:kept], kd[:kept]), par, lk, tally[T_CAUSE:],
                  (out_r, out_t, out_b, out_s))
        for i in range(q):
            if out_t[i] < end:
                out_t[i] = end
    # by (sender, seq, receiver), stably (an insertion sort: the frames come in few runs)
    order = np.empty(q, dtype=np.int64)
    for i in range(q):
        j = i
        while j > 0 and _pair_before(frows, out_r, out_b, i, order[j - 1]):
            order[j] = order[j - 1]
            j -= 1
        order[j] = i
    s_r = np.empty(q, dtype=np.int64)
    s_t = np.empty(q, dtype=np.int64)
    s_b = np.empty(q, dtype=np.int64)
    s_s = np.empty(q if snr_on else 0)
    for i in range(q):
        s_r[i] = out_r[order[i]]
        s_t[i] = out_t[order[i]]
        s_b[i] = out_b[order[i]]
        if snr_on:
            s_s[i] = out_s[order[i]]
    out_rows = np.empty((q, RX_WIDTH))
    kept = received(frows, q, (s_r, s_t, s_b, s_s), par, tally[T_CHECK:], out_rows)
    return kept, s_r, s_t, out_rows, -1


@jit
def _grid_pairs_at(frows: np.ndarray, cand: np.ndarray, pos: np.ndarray, at: np.ndarray, cutoff: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`cosim.net._medium_kernel.grid_pairs` of each run of frames whose receivers are
    taken at the same tick (``pos[at[f]]``), as :meth:`cosim.net.medium.Medium._indexed_pairs`."""
    k = frows.shape[0]
    total = 0
    parts_b = []
    parts_r = []
    parts_d = []
    a = 0
    while a < k:
        b = a + 1
        while b < k and at[b] == at[a]:
            b += 1
        ob, orr, od = grid_pairs(frows[a:b], cand, pos[at[a]], cutoff)
        parts_b.append(ob + a)
        parts_r.append(orr)
        parts_d.append(od)
        total += ob.shape[0]
        a = b
    out_b = np.empty(total, dtype=np.int64)
    out_r = np.empty(total, dtype=np.int64)
    out_d = np.empty(total)
    w = 0
    for i in range(len(parts_b)):
        for j in range(parts_b[i].shape[0]):
            out_b[w] = parts_b[i][j]
            out_r[w] = parts_r[i][j]
            out_d[w] = parts_d[i][j]
            w += 1
    return out_b, out_r, out_d
