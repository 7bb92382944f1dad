"""Compiled helpers of :mod:`cosim.net.access`: which beacon rows can be offered to the
MAC, and the frame-level counters of the frames it finalised."""

from __future__ import annotations

import math

import numpy as np

from cosim.model.beacon import ORIGIN, Col
from radios.kernels import jit

_TICK, _SEQ, _TX, _TY = int(Col.TICK), int(Col.SEQ), int(Col.TX), int(Col.TY)
#: slots of the ``cnt`` array of :func:`frame_counts`
QUEUE_DROPPED, SENT, DELAY_SUM, DELAY_MAX, EXPIRED, OV_SENSED, OV_HIDDEN, OV_SLOT = range(8)


@jit
def offer_filter(rows: np.ndarray, start: int, end: int, n: int, last_seq: np.ndarray, keep: np.ndarray) -> int:
    """``keep[k]``: whether beacon row ``k`` can be a frame (origin an agent, a whole send
    tick in ``[start, end)``, a finite position, a whole sequence number in [0, 2^52) above
    the last one offered by its origin, which it then becomes), in the order given;
    returns how many. NaN fails every comparison, so it is never kept."""
    kept = 0
    for k in range(rows.shape[0]):
        o = rows[k, ORIGIN]
        t = rows[k, _TICK]
        s = rows[k, _SEQ]
        ok = (0 <= o < n and o == math.floor(o) and start <= t < end and t == math.floor(t)
              and math.isfinite(rows[k, _TX]) and math.isfinite(rows[k, _TY])
              and 0 <= s < 4503599627370496.0 and s == math.floor(s))
        if ok:
            oi = int(o)
            si = np.int64(s)
            if si <= last_seq[oi]:
                ok = False
            else:
                last_seq[oi] = si
        keep[k] = ok
        if ok:
            kept += 1
    return kept


@jit
def frame_counts(sender: np.ndarray, t_offer: np.ndarray, start: np.ndarray, end: np.ndarray,
                 dropped: np.ndarray, x: np.ndarray, y: np.ndarray, ov_ptr: np.ndarray, ov_x: np.ndarray,
                 ov_y: np.ndarray, own: np.ndarray, tdma: bool, sense2: float, lifetime_ns: int,
                 airtime_ns: np.ndarray, cnt: np.ndarray, iv_s: np.ndarray, iv_e: np.ndarray) -> int:
    """Add the frames of the agents ``own`` to ``cnt`` (slots above) and ``airtime_ns``
    (per agent, ns): dropped, sent, MAC delay (offer to end, ns: sum and largest),
    expired (delay above ``lifetime_ns``), on the air with another (tdma: the same slot;
    csma: every other sender within ``sqrt(sense2)`` m, or one beyond: hidden). Every
    transmitted frame's [start, end) (ns) goes to ``iv_s``, ``iv_e``; returns how many."""
    m = 0
    for k in range(sender.shape[0]):
        if dropped[k]:
            if own[sender[k]]:
                cnt[QUEUE_DROPPED] += 1
            continue
        s_ns = np.int64(round(start[k] * 1e9))
        e_ns = np.int64(round(end[k] * 1e9))
        iv_s[m] = s_ns
        iv_e[m] = e_ns
        m += 1
        if not own[sender[k]]:
            continue
        cnt[SENT] += 1
        airtime_ns[sender[k]] += e_ns - s_ns
        d = e_ns - np.int64(round(t_offer[k] * 1e9))
        cnt[DELAY_SUM] += d
        if d > cnt[DELAY_MAX]:
            cnt[DELAY_MAX] = d
        if d > lifetime_ns:
            cnt[EXPIRED] += 1
        if ov_ptr[k + 1] == ov_ptr[k]:
            continue
        if tdma:
            cnt[OV_SLOT] += 1
            continue
        hidden = False
        for j in range(ov_ptr[k], ov_ptr[k + 1]):
            if (ov_x[j] - x[k]) ** 2 + (ov_y[j] - y[k]) ** 2 > sense2:
                hidden = True
        if hidden:
            cnt[OV_HIDDEN] += 1
        else:
            cnt[OV_SENSED] += 1
    return m
