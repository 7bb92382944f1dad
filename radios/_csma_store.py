"""Compiled state keeping of the CSMA MAC (:class:`radios.mac.CsmaMac`): its state's
layout, the store of the frames offered and not final (:func:`csma_offer`), and one
advance (:func:`csma_advance`: the event loop :func:`radios._mac_kernel.csma_run`, its
output and the store's compaction in one call). Times are integer nanoseconds."""

from __future__ import annotations

import numpy as np

from radios import _kernels as K
from radios._mac_kernel import csma_run

# rows of a CSMA MAC's station block (int64[N_STA, n]; radios.mac.CsmaMac) and its store
ST, CNT, T_RESUME, T_TX, GAIN, NBUSY, Q_HEAD, Q_LEN, TX_START, POS_KNOWN, LOCK_T, FAILED = range(12)
N_STA = 12
F_SENDER, F_SEQ, F_T = range(3)  #: rows of the store's int64[3, cap] (its float64[2, cap]: x, y)


@K.jit
def csma_offer(fi: np.ndarray, ff: np.ndarray, meta: np.ndarray, sender: np.ndarray, seq: np.ndarray,
               t: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
    """Add offers (sender, seq, time in ns, position in m) to a CSMA MAC's store: ``fi``
    (sender, seq, time) and ``ff`` (x, y) hold ``meta[0]`` frames, room for these too;
    those not yet processed (from ``meta[1]`` on) are kept in (time, sender, seq) order,
    each offer after those equal to it (a stable sort of the store's, then these in the
    order given)."""
    c = meta[0]
    lo = meta[1]
    for k in range(sender.shape[0]):
        j = c
        while j > lo and (fi[F_T, j - 1] > t[k] or (fi[F_T, j - 1] == t[k] and (
                fi[F_SENDER, j - 1] > sender[k] or (fi[F_SENDER, j - 1] == sender[k] and fi[F_SEQ, j - 1] > seq[k])))):
            for r in range(3):
                fi[r, j] = fi[r, j - 1]
            ff[0, j] = ff[0, j - 1]
            ff[1, j] = ff[1, j - 1]
            j -= 1
        fi[F_SENDER, j] = sender[k]
        fi[F_SEQ, j] = seq[k]
        fi[F_T, j] = t[k]
        ff[0, j] = x[k]
        ff[1, j] = y[k]
        c += 1
    meta[0] = c


@K.jit
def csma_advance(seed: int, horizon: int, mac: tuple
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                            np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`csma_run` of a CSMA MAC's record ``mac`` (:meth:`radios.mac.CsmaMac.kernel_args`:
    its times in ns, flags, window, queue length and sensing range squared, then its state: the
    store ``fi, ff, meta`` of
    :func:`csma_offer`; the stations ``sta`` (rows ST..FAILED), their last known
    positions ``pos`` (2, n), queues ``q_buf``, ``sensed``; the recent transmissions ``hi``
    (sender, seq, start), ``hf`` (x, y), ``h_ptr``) up to ``horizon`` (ns), then the final
    frames dropped from the store (the queued ones renumbered). Returns the frames that
    became final, in order: sender, seq, offer time (ns), x, y (m), start, end (ns; -1:
    dropped at its offer), ``ov_ptr`` (k + 1) and their overlaps' sender, seq, x, y and start (ns)."""
    (airtime, slot, difs, eifs, std_freeze, idle_access, cw, qcap, sense2, fi, ff, meta, sta, pos, q_buf, sensed,
     hi, hf, h_ptr) = mac
    n = sta.shape[1]
    count = meta[0]
    hcap = hi.shape[1]
    cap = max(64, count - meta[1] + n * qcap)
    ov_cap = max(4 * hcap, 4 * cap)
    o_frame = np.empty(cap, dtype=np.int64)
    o_start = np.empty(cap, dtype=np.int64)
    o_end = np.empty(cap, dtype=np.int64)
    o_ov = np.empty(cap, dtype=np.int64)
    ov_s = np.empty(ov_cap, dtype=np.int64)
    ov_q = np.empty(ov_cap, dtype=np.int64)
    ov_x = np.empty(ov_cap, dtype=np.float64)
    ov_y = np.empty(ov_cap, dtype=np.float64)
    ov_t = np.empty(ov_cap, dtype=np.int64)
    o_count = np.zeros(2, dtype=np.int64)
    params = (airtime, slot, difs, eifs, std_freeze, idle_access, cw, qcap, sense2)
    frames = (fi[F_SENDER, :count], fi[F_SEQ, :count], fi[F_T, :count], ff[0, :count], ff[1, :count], meta[1:2])
    stations = (sta[ST], sta[CNT], sta[T_RESUME], sta[T_TX], sta[GAIN], sta[NBUSY], q_buf, sta[Q_HEAD], sta[Q_LEN],
                sta[TX_START], pos[0], pos[1], sta[POS_KNOWN], sta[LOCK_T], sta[FAILED], sensed)
    recent = (hi[0], hi[1], hf[0], hf[1], hi[2], h_ptr)
    while not csma_run(seed, horizon, params, frames, stations, recent,
                       (o_frame, o_start, o_end, o_ov, ov_s, ov_q, ov_x, ov_y, ov_t, o_count)):
        # out of room: twice as much, what is written kept, and on from where it stopped
        k, m = o_count[0], o_count[1]
        cap *= 2
        ov_cap = max(4 * hcap, 4 * cap)
        o_frame = _grown_int(o_frame, k, cap)
        o_start = _grown_int(o_start, k, cap)
        o_end = _grown_int(o_end, k, cap)
        o_ov = _grown_int(o_ov, k, cap)
        ov_s = _grown_int(ov_s, m, ov_cap)
        ov_q = _grown_int(ov_q, m, ov_cap)
        ov_x = _grown_float(ov_x, m, ov_cap)
        ov_y = _grown_float(ov_y, m, ov_cap)
        ov_t = _grown_int(ov_t, m, ov_cap)
    k = o_count[0]
    snd = np.empty(k, dtype=np.int64)
    seq = np.empty(k, dtype=np.int64)
    t = np.empty(k, dtype=np.int64)
    x = np.empty(k, dtype=np.float64)
    y = np.empty(k, dtype=np.float64)
    ov_ptr = np.empty(k + 1, dtype=np.int64)
    ov_ptr[0] = 0
    for w in range(k):
        f = o_frame[w]
        snd[w] = fi[F_SENDER, f]
        seq[w] = fi[F_SEQ, f]
        t[w] = fi[F_T, f]
        x[w] = ff[0, f]
        y[w] = ff[1, f]
        ov_ptr[w + 1] = ov_ptr[w] + o_ov[w]
    _csma_compact(fi, ff, meta, sta, q_buf, qcap)
    m = o_count[1]
    return snd, seq, t, x, y, o_start[:k], o_end[:k], ov_ptr, ov_s[:m], ov_q[:m], ov_x[:m], ov_y[:m], ov_t[:m]


@K.jit
def _csma_compact(fi: np.ndarray, ff: np.ndarray, meta: np.ndarray, sta: np.ndarray, q_buf: np.ndarray,
                  qcap: int) -> None:
    """Keep in the store the frames still queued (in their order) and the offers not yet
    processed; renumber the queues."""
    n = sta.shape[1]
    count = meta[0]
    done = meta[1]
    held = np.zeros(count, dtype=np.bool_)
    for i in range(n):
        for c in range(sta[Q_LEN, i]):
            held[q_buf[i, (sta[Q_HEAD, i] + c) % qcap]] = True
    new = np.empty(count, dtype=np.int64)
    w = 0
    kept = 0
    for f in range(count):
        if f < done:
            if not held[f]:
                continue
            kept += 1
        if w < f:
            for r in range(3):
                fi[r, w] = fi[r, f]
            ff[0, w] = ff[0, f]
            ff[1, w] = ff[1, f]
        new[f] = w
        w += 1
    for i in range(n):
        for c in range(sta[Q_LEN, i]):
            s = (sta[Q_HEAD, i] + c) % qcap
            q_buf[i, s] = new[q_buf[i, s]]
    meta[0] = w
    meta[1] = kept


@K.jit
def _grown_int(a: np.ndarray, used: int, cap: int) -> np.ndarray:
    """A new int64 array of ``cap`` holding ``a[:used]``."""
    out = np.empty(cap, dtype=np.int64)
    for i in range(used):
        out[i] = a[i]
    return out


@K.jit
def _grown_float(a: np.ndarray, used: int, cap: int) -> np.ndarray:
    """A new float64 array of ``cap`` holding ``a[:used]``."""
    out = np.empty(cap, dtype=np.float64)
    for i in range(used):
        out[i] = a[i]
    return out
