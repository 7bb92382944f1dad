"""Compiled helpers of :mod:`cosim.net.access`: which beacon rows can be offered to the
MAC and the store of those offered (:func:`offer_rows`), the rows of the frames it
finalised (:func:`take_rows`), their frame-level counters and the channel's busy time
(:func:`count_frames`), and the last tick before each became final (:func:`final_ticks`)."""

from __future__ import annotations

import math

import numpy as np

from cosim.jit import jit
from cosim.model.beacon import ORIGIN, Col
from radios.kernels import send_jitter_ns
from radios.ticks import first_tick, ticks_in

_TICK, _SEQ, _TX, _TY = int(Col.TICK), int(Col.SEQ), int(Col.TX), int(Col.TY)
#: slots of the ``cnt`` array of :func:`frame_counts`
QUEUE_DROPPED, SENT, DELAY_SUM, DELAY_MAX, EXPIRED, OV_SENSED, OV_HIDDEN, OV_SLOT = range(8)
#: slots of an Access's ``am`` array: rows in its store, beacons offered (by its hosted agents),
#: busy time accounted (ns) and up to when (ns), transmissions not yet accounted
AM_ROWS, AM_OFFERED, AM_BUSY, AM_ACC, AM_IV = range(5)
#: the busy time is accounted once this many transmissions wait for it
IV_BATCH = 256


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
def frame_counts(frames: tuple, own: np.ndarray, rule: tuple, airtime_ns: np.ndarray, cnt: np.ndarray,
                 iv_s: np.ndarray, iv_e: np.ndarray) -> int:
    """Add the ``frames`` (:func:`count_frames`) of the agents ``own`` to ``cnt`` (slots above)
    and ``airtime_ns`` (per agent, ns): dropped, sent, MAC delay (offer to end, ns: sum and
    largest), expired (delay above ``lifetime_ns``), on the air with another (tdma: the same
    slot; csma: every other sender within ``sqrt(sense2)`` m, or one beyond: hidden; ``rule =
    (tdma, sense2, lifetime_ns)``). Every transmitted frame's [start, end) (ns) goes to
    ``iv_s``, ``iv_e``; returns how many."""
    sender, t_offer, start, end, dropped, x, y, ov_ptr, ov_x, ov_y = frames
    tdma, sense2, lifetime_ns = rule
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


@jit
def offer_rows(rows: np.ndarray, span: tuple, own: np.ndarray, store: tuple, keyed: tuple
               ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The rows of ``rows`` sent in ticks ``[start, end)`` that can be frames
    (:func:`offer_filter`), their origin, seq, offer time ``tick dt`` (ns; plus the frame's
    send jitter below ``jitter_ns``, :func:`radios.kernels.send_jitter_ns`), true x, y (m), and
    how many were refused (``span = (start, end, horizon)``, ``keyed = (dt, n, seed,
    jitter_ns)``); each kept row stored by key ``seq n + origin`` in ``store = (last_seq,
    keys, krows, am)`` (``keys``, ``krows`` hold ``am[AM_ROWS]``, sorted, room for these), its
    origin counted in ``am[AM_OFFERED]`` if ``own``. If an offer time is before ``horizon``
    (ns) nothing is stored and the refused count is -1 (the caller raises)."""
    start, end, horizon = span
    last_seq, keys, krows, am = store
    dt, n, seed, jitter_ns = keyed
    m = rows.shape[0]
    keep = np.empty(m, dtype=np.bool_)
    kept = offer_filter(rows, start, end, n, last_seq, keep)
    o = np.empty(kept, dtype=np.int64)
    q = np.empty(kept, dtype=np.int64)
    t = np.empty(kept, dtype=np.int64)
    x = np.empty(kept, dtype=np.float64)
    y = np.empty(kept, dtype=np.float64)
    w = 0
    for k in range(m):
        if keep[k]:
            o[w] = np.int64(rows[k, ORIGIN])
            q[w] = np.int64(rows[k, _SEQ])
            t[w] = np.int64(round(rows[k, _TICK] * dt * 1e9)) + send_jitter_ns(seed, o[w], q[w], jitter_ns)
            x[w] = rows[k, _TX]
            y[w] = rows[k, _TY]
            w += 1
    for k in range(kept):
        if t[k] < horizon:
            return -1, o, q, t, x, y
    c = am[AM_ROWS]
    for k in range(m):
        if not keep[k]:
            continue
        key = np.int64(rows[k, _SEQ]) * n + np.int64(rows[k, ORIGIN])
        j = c
        while j > 0 and keys[j - 1] > key:
            keys[j] = keys[j - 1]
            for col in range(krows.shape[1]):
                krows[j, col] = krows[j - 1, col]
            j -= 1
        keys[j] = key
        for col in range(krows.shape[1]):
            krows[j, col] = rows[k, col]
        c += 1
    am[AM_ROWS] = c
    for k in range(kept):
        if own[o[k]]:
            am[AM_OFFERED] += 1
    return m - kept, o, q, t, x, y


@jit
def take_rows(keys: np.ndarray, krows: np.ndarray, am: np.ndarray, n: int, sender: np.ndarray,
              seq: np.ndarray) -> np.ndarray:
    """The stored rows of the frames (``sender``, ``seq``), in their order, taken out of the store."""
    k = sender.shape[0]
    c = am[AM_ROWS]
    out = np.empty((k, krows.shape[1]))
    gone = np.zeros(c, dtype=np.bool_)
    for w in range(k):
        key = seq[w] * n + sender[w]
        lo = 0
        hi = c
        while lo < hi:  # the first at or above key (np.searchsorted, side="left")
            mid = (lo + hi) // 2
            if keys[mid] < key:
                lo = mid + 1
            else:
                hi = mid
        gone[lo] = True
        for col in range(krows.shape[1]):
            out[w, col] = krows[lo, col]
    j = 0
    for i in range(c):
        if gone[i]:
            continue
        if j < i:
            keys[j] = keys[i]
            for col in range(krows.shape[1]):
                krows[j, col] = krows[i, col]
        j += 1
    am[AM_ROWS] = j
    return out


@jit
def union_ns(start: np.ndarray, end: np.ndarray, lo: int, hi: int) -> int:
    """Length of the union of the intervals ``[start, end)`` within ``[lo, hi)``, ns."""
    m = start.shape[0]
    s = np.empty(m, dtype=np.int64)
    e = np.empty(m, dtype=np.int64)
    k = 0
    for i in range(m):
        a = min(max(start[i], lo), hi)
        b = min(max(end[i], lo), hi)
        if b <= a:
            continue
        j = k  # insertion by start (they come nearly sorted)
        while j > 0 and s[j - 1] > a:
            s[j] = s[j - 1]
            e[j] = e[j - 1]
            j -= 1
        s[j] = a
        e[j] = b
        k += 1
    total = 0
    i = 0
    while i < k:
        a = s[i]
        reach = e[i]
        i += 1
        while i < k and s[i] <= reach:
            reach = max(reach, e[i])
            i += 1
        total += reach - a
    return total


@jit
def count_frames(frames: tuple, own: np.ndarray, rule: tuple, counters: tuple, cut: int) -> None:
    """:func:`frame_counts` of final ``frames`` = (sender, offer time, start, end (s), dropped,
    x, y (m), ``ov_ptr``, the overlaps' x, y: :class:`radios.mac.Transmissions`) with ``rule``,
    into ``counters = (airtime_ns, cnt, iv_s, iv_e, am)``: their transmissions added to those
    not yet accounted (``iv_s``, ``iv_e`` hold ``am[AM_IV]``, room for these); once there are
    :data:`IV_BATCH`, the busy time before ``cut`` (ns: where a transmission not yet final
    may have begun) is accounted into ``am[AM_BUSY]`` and they are dropped but those
    ending after it (the busy time is the same whenever it is accounted)."""
    airtime_ns, cnt, iv_s, iv_e, am = counters
    c = am[AM_IV]
    m = frame_counts(frames, own, rule, airtime_ns, cnt, iv_s[c:], iv_e[c:])
    c += m
    if c >= IV_BATCH and cut > am[AM_ACC]:
        am[AM_BUSY] += union_ns(iv_s[:c], iv_e[:c], am[AM_ACC], cut)
        am[AM_ACC] = cut
        j = 0
        for i in range(c):
            if iv_e[i] > cut:
                iv_s[j] = iv_s[i]
                iv_e[j] = iv_e[i]
                j += 1
        c = j
    am[AM_IV] = c


@jit
def final_ticks(rows: np.ndarray, t: np.ndarray, dropped: np.ndarray, dt: float, csma: bool, offset: float,
                out: np.ndarray) -> None:
    """The last tick before each frame became final, where its receivers are taken
    (``rows``: their beacon rows): csma ``ceil(end / dt) - 1`` (``t``: the end of each
    transmission, s), tdma ``floor(slot start / dt)`` (``t``: the start of each, ``offset``
    s into its slot), a dropped frame its send tick; never before the send tick."""
    for k in range(rows.shape[0]):
        sent = np.int64(rows[k, _TICK])
        if dropped[k]:
            out[k] = sent
            continue
        if csma:
            p = first_tick(t[k], dt) - 1
        else:
            p = ticks_in(t[k] - offset, dt)
        out[k] = max(np.int64(p), sent)
