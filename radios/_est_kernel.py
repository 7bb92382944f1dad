"""Compiled outage estimators and link observer (one implementation, used by
:mod:`radios.estimators`, :mod:`radios.observer` and the co-simulation agents).

A link's state is one float64 row (fields below) plus, for the sliding window,
one row of ``window`` past samples. Estimator parameters are one float64 array
``ep = (kind, alpha, window, forgetting, prior_success, prior_loss)``.
"""

from __future__ import annotations

import math

import numpy as np

from radios._jit import jit

# estimator kinds
RAW, EWMA, WINDOW, BETA = 0, 1, 2, 3
KINDS = {"raw": RAW, "ewma": EWMA, "window": WINDOW, "beta": BETA}

# fields of a link row
LAST_SEQ, LAST_T, ACCOUNTED, RECEIVED, MISSED, N, T_SAMPLE, P, A, B, WSUM, WPOS, WLEN = range(13)
ROW = 13

# arrival classes returned by observe_packet
NEW_LINK, IN_ORDER, AFTER_GAP, STALE = 0, 1, 2, 3


@jit
def est_reset(row: np.ndarray, ep: np.ndarray) -> None:
    row[N] = 0.0
    row[T_SAMPLE] = math.nan
    row[P] = 0.0
    row[A] = ep[4]
    row[B] = ep[5]
    row[WSUM] = 0.0
    row[WPOS] = 0.0
    row[WLEN] = 0.0


@jit
def est_update(row: np.ndarray, win: np.ndarray, ep: np.ndarray, x: float, t: float) -> None:
    """One sample x (1 received, 0 missed) referring to send time t (s)."""
    kind = int(ep[0])
    row[N] += 1.0
    row[T_SAMPLE] = t
    loss = 1.0 - x
    if kind == RAW:
        row[P] = loss
    elif kind == EWMA:
        if row[N] == 1.0:
            row[P] = loss
        else:
            row[P] += ep[1] * (loss - row[P])
    elif kind == WINDOW:
        w = int(ep[2])
        pos = int(row[WPOS])
        if row[WLEN] >= w:
            row[WSUM] -= win[pos]
        else:
            row[WLEN] += 1.0
        win[pos] = loss
        row[WSUM] += loss
        row[WPOS] = float((pos + 1) % w)
    else:
        lam = ep[3]
        row[A] = lam * row[A] + x
        row[B] = lam * row[B] + loss


@jit
def est_value(row: np.ndarray, ep: np.ndarray) -> float:
    """Estimated outage probability of the link."""
    kind = int(ep[0])
    if kind == RAW or kind == EWMA:
        return row[P]
    if kind == WINDOW:
        return row[WSUM] / row[WLEN] if row[WLEN] > 0 else 0.0
    return row[B] / (row[A] + row[B])


#: a sequence number counts lives (epochs) in its high part: epoch * EPOCH + seq
EPOCH = 4294967296.0


@jit
def observe_packet(row: np.ndarray, win: np.ndarray, ep: np.ndarray, new: bool,
                   seq: float, t_send: float) -> int:
    """Account for a packet (seq, t_send) of the link; returns its arrival class.
    A packet of a later life of the sender (a higher epoch) starts the link anew."""
    if not new and math.floor(seq / EPOCH) > math.floor(row[LAST_SEQ] / EPOCH):
        new = True
    if new:
        row[LAST_SEQ] = seq
        row[LAST_T] = t_send
        row[ACCOUNTED] = seq
        row[RECEIVED] = 1.0
        row[MISSED] = 0.0
        est_reset(row, ep)
        est_update(row, win, ep, 1.0, t_send)
        return NEW_LINK
    if seq <= row[ACCOUNTED]:
        if seq > row[LAST_SEQ]:  # counted missed for silence, but it came after all
            row[LAST_SEQ] = seq
            row[LAST_T] = t_send
        return STALE
    gap = seq - row[ACCOUNTED] - 1.0
    if gap > 0:
        s0 = row[LAST_SEQ]
        t0 = row[LAST_T]
        step = (t_send - t0) / (seq - s0)
        k = row[ACCOUNTED] + 1.0
        while k < seq:
            est_update(row, win, ep, 0.0, t0 + step * (k - s0))
            k += 1.0
        row[MISSED] += gap
    est_update(row, win, ep, 1.0, t_send)
    row[RECEIVED] += 1.0
    row[LAST_SEQ] = seq
    row[LAST_T] = t_send
    row[ACCOUNTED] = seq
    return AFTER_GAP if gap > 0 else IN_ORDER


@jit
def observe_silence(row: np.ndarray, win: np.ndarray, ep: np.ndarray, now: float,
                    interval: float, max_delay: float) -> int:
    """Count beacons due by ``now`` (s) that did not come; returns how many."""
    due = math.floor((now - max_delay - row[LAST_T]) / interval + 1e-9)
    expected = row[LAST_SEQ] + due
    count = 0
    while row[ACCOUNTED] < expected:
        row[ACCOUNTED] += 1.0
        est_update(row, win, ep, 0.0, row[LAST_T] + (row[ACCOUNTED] - row[LAST_SEQ]) * interval)
        row[MISSED] += 1.0
        count += 1
    return count
