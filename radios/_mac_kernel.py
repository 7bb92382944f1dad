"""Compiled loops of the MAC models (:mod:`radios.mac`): the CSMA event loop and the
TDMA slot assignment (the per-receiver reception is :mod:`radios._rx_kernel`). Times are
integer nanoseconds, so that ties (two stations ending their backoff in the same slot)
are exact and every evaluation takes the same branches.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from radios import _kernels as K

# station states of the CSMA loop
IDLE = 0  #: no frame
COUNTING = 1  #: backoff counting down, transmission scheduled at t_tx
FROZEN = 2  #: has a frame, medium sensed busy
SENDING = 3  #: transmitting its head frame
POSTING = 4  #: no frame, the backoff drawn after its transmission counting down (idle access)
POST_FROZEN = 5  #: that backoff frozen, medium sensed busy

# outcome codes of a (frame, receiver) pair (radios.mac.MAC_CAUSES)
DELIVERED = 0
COLLIDED = 1
HALF_DUPLEX = 2
QUEUE_DROPPED = 3
OUTAGE = 4

BIG = np.int64(2**62)

S_BACKOFF = 13  # radios.rng.Stream.BACKOFF
S_SEND_JITTER = 23  # radios.rng.Stream.SEND_JITTER


@K.jit
def send_jitter_ns(seed: int, sender: int, seq: int, jitter_ns: int) -> int:
    """How long after its beacon's tick a frame is offered to the MAC, ns: uniform over
    ``0 .. jitter_ns - 1``, keyed (seed, sender, 0, seq, SEND_JITTER); 0 with ``jitter_ns`` 0."""
    if jitter_ns <= 0:
        return 0
    return int(K.to_unit(K.key_hash(seed, sender, 0, seq, S_SEND_JITTER)) * jitter_ns)


@K.jit
def backoff(seed: int, sender: int, seq: int, cw: int) -> int:
    """Backoff slots of a frame, uniform over 0..cw, keyed (seed, sender, 0, seq, BACKOFF)."""
    return int(K.to_unit(K.key_hash(seed, sender, 0, seq, S_BACKOFF)) * (cw + 1))


@K.jit
def post_backoff(seed: int, sender: int, seq: int, cw: int) -> int:
    """Backoff slots drawn after ``sender``'s transmission of frame ``seq`` left its queue
    empty, uniform over 0..cw, keyed (seed, sender, 1, seq, BACKOFF) (a frame's own backoff
    has 0 in the receiver's place)."""
    return int(K.to_unit(K.key_hash(seed, sender, 1, seq, S_BACKOFF)) * (cw + 1))


@K.jit
def _contend(seed: int, i: int, seq: Any, t: Any, cw: int, slot: int, difs: int, st: np.ndarray,
             cnt: np.ndarray, t_resume: np.ndarray, t_tx: np.ndarray, gain: np.ndarray,
             nbusy: np.ndarray) -> None:
    """Station ``i``'s head frame ``seq`` starts contending at ``t`` (ns): a fresh
    backoff, counted down after DIFS of idle medium (frozen while it is busy)."""
    cnt[i] = backoff(seed, i, seq, cw)
    gain[i] = False
    if nbusy[i] > 0:
        st[i] = FROZEN
    else:
        st[i] = COUNTING
        t_resume[i] = t + difs
        t_tx[i] = t_resume[i] + cnt[i] * slot


@K.jit
def csma_run(seed: int, horizon: int, params: tuple, frames: tuple, stations: tuple, recent: tuple,
             out: tuple) -> bool:
    """Run the 802.11 DCF (broadcast) up to, not including, ``horizon`` (ns).

    Its records (tuples, unpacked once):

    * ``params``: ``airtime, slot, difs, eifs`` (ns), ``std_freeze, idle_access``, the
      window ``cw``, the queue length ``qcap`` and the sensing range squared ``sense2`` (m^2);
    * ``frames``: the store, pending offers from ``f_next[0]`` on in time order: ``f_sender,
      f_seq, f_t, f_x, f_y, f_next``;
    * ``stations``: ``st, cnt, t_resume, t_tx, gain, nbusy, q_buf, q_head, q_len, tx_start,
      pos_x, pos_y, pos_known``, ``lock_t`` (start of the frame a station locked onto, ns; -1:
      none, with eifs), ``failed`` (that frame overlapped by a later one: received in error)
      and ``sensed`` (bool[n, n]: station j counted station i's ongoing transmission);
    * ``recent``: the recent transmissions (a ring in start order) ``h_sender, h_seq, h_x,
      h_y, h_start`` and ``h_ptr`` (int64[2]: first entry, count);
    * ``out``: the finalised frames and their overlapping transmissions ``o_frame, o_start,
      o_end, o_ov, ov_sender, ov_seq, ov_x, ov_y, ov_t`` and ``o_count`` (int64[2]: frames,
      overlaps written; ``ov_t``: each overlap's start, ns).

    Returns False when the output buffers are full (call again after growing them),
    True when every event before the horizon is processed. Event order at one
    instant: transmission ends, then offers (in store order), then transmission
    starts (by station). ``eifs`` (ns; 0: none), ``std_freeze`` and ``idle_access`` are
    the options of :class:`radios.mac.Csma`, which has the model.
    """
    airtime, slot, difs, eifs, std_freeze, idle_access, cw, qcap, sense2 = params
    f_sender, f_seq, f_t, f_x, f_y, f_next = frames
    (st, cnt, t_resume, t_tx, gain, nbusy, q_buf, q_head, q_len, tx_start, pos_x, pos_y, pos_known, lock_t, failed,
     sensed) = stations
    h_sender, h_seq, h_x, h_y, h_start, h_ptr = recent
    o_frame, o_start, o_end, o_ov, ov_sender, ov_seq, ov_x, ov_y, ov_t, o_count = out
    n = st.shape[0]
    n_frames = f_sender.shape[0]
    h_cap = h_sender.shape[0]
    while True:
        # room for the worst event: one frame and its overlaps
        if o_count[0] + 1 > o_frame.shape[0] or o_count[1] + h_cap > ov_sender.shape[0]:
            return False
        t_off = f_t[f_next[0]] if f_next[0] < n_frames else BIG
        t_end = BIG
        i_end = -1
        t_st = BIG
        i_st = -1
        for i in range(n):
            if st[i] == SENDING and tx_start[i] + airtime < t_end:
                t_end = tx_start[i] + airtime
                i_end = i
            elif st[i] == COUNTING and t_tx[i] < t_st:
                t_st = t_tx[i]
                i_st = i
        # ends at the horizon are processed (nothing offered at or after it can change
        # them); offers and starts only before it
        if t_end <= horizon and t_end <= t_off and t_end <= t_st:
            t = t_end
        elif min(t_off, t_st) < horizon:
            t = min(t_off, t_st)
        else:
            return True
        if t_end == t:
            i = i_end
            f = q_buf[i, q_head[i]]
            # emit the frame with every transmission overlapping it (all have started)
            w = o_count[0]
            o_frame[w] = f
            o_start[w] = tx_start[i]
            o_end[w] = t
            m = o_count[1]
            first, count = h_ptr[0], h_ptr[1]
            for c in range(count):
                e = (first + c) % h_cap
                if abs(h_start[e] - tx_start[i]) < airtime and not (
                        h_sender[e] == i and h_start[e] == tx_start[i]):
                    ov_sender[m] = h_sender[e]
                    ov_seq[m] = h_seq[e]
                    ov_x[m] = h_x[e]
                    ov_y[m] = h_y[e]
                    ov_t[m] = h_start[e]
                    m += 1
            o_ov[w] = m - o_count[1]
            o_count[0] = w + 1
            o_count[1] = m
            # the medium clears for those that sensed it
            for j in range(n):
                if sensed[i, j]:
                    sensed[i, j] = False
                    nbusy[j] -= 1
                    wait = difs
                    if nbusy[j] == 0 and eifs > 0:
                        if failed[j]:
                            wait = eifs
                        lock_t[j] = -1
                        failed[j] = False
                    if nbusy[j] == 0 and (st[j] == FROZEN or st[j] == POST_FROZEN):
                        # Bianchi's slot: a counter frozen while counting gains one
                        # slot for the busy period (see radios.mac.Csma)
                        t_resume[j] = t + wait - (slot if gain[j] else 0)
                        t_tx[j] = t_resume[j] + cnt[j] * slot
                        gain[j] = False
                        st[j] = COUNTING if st[j] == FROZEN else POSTING
            q_head[i] = (q_head[i] + 1) % qcap
            q_len[i] -= 1
            if q_len[i] > 0:
                _contend(seed, i, f_seq[q_buf[i, q_head[i]]], t, cw, slot, difs, st, cnt,
                         t_resume, t_tx, gain, nbusy)
            elif idle_access:
                # the backoff after a transmission is drawn whether or not a frame waits
                cnt[i] = post_backoff(seed, i, f_seq[f], cw)
                gain[i] = False
                if nbusy[i] > 0:
                    st[i] = POST_FROZEN
                else:
                    st[i] = POSTING
                    t_resume[i] = t + difs
                    t_tx[i] = t_resume[i] + cnt[i] * slot
            else:
                st[i] = IDLE
        elif t_off <= t_st:
            f = f_next[0]
            f_next[0] = f + 1
            i = f_sender[f]
            pos_x[i] = f_x[f]
            pos_y[i] = f_y[f]
            pos_known[i] = True
            if q_len[i] >= qcap:
                w = o_count[0]
                o_frame[w] = f
                o_start[w] = -1
                o_end[w] = -1
                o_ov[w] = 0
                o_count[0] = w + 1
                continue
            q_buf[i, (q_head[i] + q_len[i]) % qcap] = f
            q_len[i] += 1
            if idle_access and st[i] == POSTING and t_tx[i] > t:
                st[i] = COUNTING  # the frame takes over the backoff still counting
            elif idle_access and st[i] == POST_FROZEN:
                st[i] = FROZEN
            elif idle_access and (st[i] == IDLE or st[i] == POSTING) and nbusy[i] == 0:
                # backoff zero, medium idle: it transmits after DIFS of idle medium
                st[i] = COUNTING
                cnt[i] = 0
                gain[i] = False
                t_resume[i] = t + difs
                t_tx[i] = t_resume[i]
            elif st[i] == IDLE or (idle_access and st[i] == POSTING):
                _contend(seed, i, f_seq[f], t, cw, slot, difs, st, cnt, t_resume, t_tx, gain, nbusy)
        else:
            i = i_st
            f = q_buf[i, q_head[i]]
            st[i] = SENDING
            tx_start[i] = t
            if eifs > 0:
                lock_t[i] = -1
                failed[i] = False
            # forget transmissions that can overlap no frame still to be emitted
            while h_ptr[1] > 0 and h_start[h_ptr[0]] <= t - 2 * airtime:
                h_ptr[0] = (h_ptr[0] + 1) % h_cap
                h_ptr[1] -= 1
            e = (h_ptr[0] + h_ptr[1]) % h_cap
            h_sender[e] = i
            h_seq[e] = f_seq[f]
            h_x[e] = f_x[f]
            h_y[e] = f_y[f]
            h_start[e] = t
            h_ptr[1] += 1
            for j in range(n):
                if j == i or not pos_known[j]:
                    continue
                dx = pos_x[j] - f_x[f]
                dy = pos_y[j] - f_y[f]
                if dx * dx + dy * dy > sense2:
                    continue
                sensed[i, j] = True
                if eifs > 0 and st[j] != SENDING:
                    # the first frame on an idle medium is locked onto; a later start
                    # during it destroys it (received in error: EIFS when the medium clears)
                    if nbusy[j] == 0:
                        lock_t[j] = t
                        failed[j] = False
                    elif lock_t[j] >= 0 and t > lock_t[j]:
                        failed[j] = True
                nbusy[j] += 1
                # a station whose backoff ends within a slot of this start cannot
                # sense it yet: it transmits too; the others freeze their counter
                if st[j] == POSTING:
                    if t_tx[j] < t + slot:
                        st[j] = IDLE  # its backoff is (all but) over: zero
                    else:
                        if t > t_resume[j]:
                            cnt[j] -= (t - t_resume[j]) // slot
                        st[j] = POST_FROZEN
                        gain[j] = not std_freeze and t >= t_resume[j] and cnt[j] >= 1
                elif st[j] == COUNTING and t_tx[j] >= t + slot:
                    if t > t_resume[j]:
                        cnt[j] -= (t - t_resume[j]) // slot
                    st[j] = FROZEN
                    # counting (past its DIFS) with slots left: the busy period will
                    # count as one of them
                    gain[j] = not std_freeze and t >= t_resume[j] and cnt[j] >= 1


@K.jit
def tdma_assign(
    superframe: int, slot: int, qcap: int, horizon: int,
    f_sender: np.ndarray, f_t: np.ndarray, f_next: np.ndarray,
    slots_of: np.ndarray, n_slots_of: np.ndarray,  # int64[n, S], int64[n]: each agent's slots
    last_start: np.ndarray,  # int64[n, qcap]: ring of the slot starts given to an agent's frames
    last_ptr: np.ndarray,  # int64[n]: next ring position
    assigned: np.ndarray,  # int64[n]: frames given a slot so far
    f_slot_start: np.ndarray,  # int64[frames], out: the slot start given, -1 if dropped
) -> None:
    """Give each frame offered before ``horizon`` (ns) the first slot of its agent that
    starts at or after its offer time and after the agent's previous frame's slot; a
    frame is dropped when ``qcap`` of the agent's frames are still waiting for theirs
    (slot start at or after the offer)."""
    n_frames = f_sender.shape[0]
    while f_next[0] < n_frames and f_t[f_next[0]] < horizon:
        f = f_next[0]
        f_next[0] = f + 1
        i = f_sender[f]
        u = f_t[f]
        waiting = 0
        for c in range(min(assigned[i], qcap)):
            if last_start[i, c] >= u:
                waiting += 1
        if waiting >= qcap:
            f_slot_start[f] = -1
            continue
        prev = last_start[i, (last_ptr[i] - 1) % qcap] if assigned[i] > 0 else -1
        earliest = max(u, prev + 1)
        # first slot of agent i starting at or after `earliest`
        best = BIG
        base = (earliest // superframe) * superframe
        for rep in range(2):
            for c in range(n_slots_of[i]):
                s0 = base + rep * superframe + slots_of[i, c] * slot
                if s0 >= earliest and s0 < best:
                    best = s0
        f_slot_start[f] = best
        last_start[i, last_ptr[i]] = best
        last_ptr[i] = (last_ptr[i] + 1) % qcap
        assigned[i] += 1


@K.jit
def group_overlaps(key: np.ndarray, sender: np.ndarray, seq: np.ndarray, x: np.ndarray,
                   y: np.ndarray, ov_ptr: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                               np.ndarray, np.ndarray]:
    """Overlaps of frames sorted by ``key`` (a TDMA slot start): every other frame of
    the same key. ``ov_ptr`` (int64[k + 1]) is filled; returns sender, seq, x, y."""
    k = key.shape[0]
    total = 0
    a = 0
    while a < k:
        b = a
        while b < k and key[b] == key[a]:
            b += 1
        total += (b - a) * (b - a - 1)
        a = b
    o_s = np.empty(total, dtype=np.int64)
    o_q = np.empty(total, dtype=np.int64)
    o_x = np.empty(total, dtype=np.float64)
    o_y = np.empty(total, dtype=np.float64)
    m = 0
    a = 0
    ov_ptr[0] = 0
    while a < k:
        b = a
        while b < k and key[b] == key[a]:
            b += 1
        for i in range(a, b):
            for j in range(a, b):
                if j != i:
                    o_s[m] = sender[j]
                    o_q[m] = seq[j]
                    o_x[m] = x[j]
                    o_y[m] = y[j]
                    m += 1
            ov_ptr[i + 1] = m
        a = b
    return o_s, o_q, o_x, o_y
