"""Compiled loops of the MAC models (:mod:`radios.mac`): the CSMA event loop, the TDMA
slot assignment and the per-receiver reception. Times are integer nanoseconds, so
that ties (two stations ending their backoff in the same slot) are exact and every
evaluation takes the same branches.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from radios import _kernels as K
from radios.shadowing import shadow_db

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
def csma_run(
    # parameters
    seed: int, horizon: int, airtime: int, slot: int, difs: int, eifs: int, std_freeze: bool, idle_access: bool,
    cw: int, qcap: int, sense2: float,
    # frames: the store (pending offers from f_next on, in time order)
    f_sender: np.ndarray, f_seq: np.ndarray, f_t: np.ndarray, f_x: np.ndarray, f_y: np.ndarray,
    f_next: np.ndarray,  # int64[1]: the next offer to process
    # stations
    st: np.ndarray, cnt: np.ndarray, t_resume: np.ndarray, t_tx: np.ndarray, gain: np.ndarray,
    nbusy: np.ndarray, q_buf: np.ndarray, q_head: np.ndarray, q_len: np.ndarray,
    tx_start: np.ndarray, pos_x: np.ndarray, pos_y: np.ndarray, pos_known: np.ndarray,
    lock_t: np.ndarray,  # start of the frame a station locked onto (ns; -1: none), with eifs
    failed: np.ndarray,  # that frame was overlapped by a later one: received in error
    sensed: np.ndarray,  # bool[n, n]: station j counted station i's ongoing transmission
    # recent transmissions (ring, in start order): sender, seq, x, y, start
    h_sender: np.ndarray, h_seq: np.ndarray, h_x: np.ndarray, h_y: np.ndarray, h_start: np.ndarray,
    h_ptr: np.ndarray,  # int64[2]: first entry, count
    # output: finalised frames and their overlapping transmissions
    o_frame: np.ndarray, o_start: np.ndarray, o_end: np.ndarray, o_ov: np.ndarray,
    ov_sender: np.ndarray, ov_seq: np.ndarray, ov_x: np.ndarray, ov_y: np.ndarray, ov_t: np.ndarray,
    o_count: np.ndarray,  # int64[2]: frames, overlaps written (ov_t: each overlap's start, ns)
) -> bool:
    """Run the 802.11 DCF (broadcast) up to, not including, ``horizon`` (ns).

    Returns False when the output buffers are full (call again after growing them),
    True when every event before the horizon is processed. Event order at one
    instant: transmission ends, then offers (in store order), then transmission
    starts (by station). ``eifs`` (ns; 0: none), ``std_freeze`` and ``idle_access`` are
    the options of :class:`radios.mac.Csma`, which has the model.
    """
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
def receive(
    seed: int, nu_p: float, interf2: float, capture_lin: float, use_fading: bool,
    sh_on: bool, sh_table: np.ndarray, sh_ready: np.ndarray, sh_sigma: float, sh_inv_d: float,
    n_agents: int,
    sender: np.ndarray, seq: np.ndarray, tx_x: np.ndarray, tx_y: np.ndarray, dropped: np.ndarray,
    ov_ptr: np.ndarray, ov_sender: np.ndarray, ov_seq: np.ndarray, ov_x: np.ndarray, ov_y: np.ndarray,
    frame: np.ndarray, rx: np.ndarray, rx_x: np.ndarray, rx_y: np.ndarray,
    cause: np.ndarray, sir_db: np.ndarray,
) -> None:
    """Outcome at receiver rx[k] of finalised frame frame[k] (see radios.mac.Reception)."""
    one_a = np.empty(1, dtype=np.int64)
    one_b = np.empty(1, dtype=np.int64)
    pa = np.empty((1, 2), dtype=np.float64)
    pb = np.empty((1, 2), dtype=np.float64)
    s_out = np.empty(1, dtype=np.float64)
    for k in range(frame.shape[0]):
        f = frame[k]
        r = rx[k]
        if dropped[f]:
            cause[k] = QUEUE_DROPPED
            sir_db[k] = math.nan
            continue
        c = DELIVERED
        interference = 0.0
        heard = False
        for m in range(ov_ptr[f], ov_ptr[f + 1]):
            if ov_sender[m] == r:
                c = HALF_DUPLEX
                break
            dx = ov_x[m] - rx_x[k]
            dy = ov_y[m] - rx_y[k]
            d2 = dx * dx + dy * dy
            if d2 <= interf2:
                heard = True
                g = _power(seed, ov_sender[m], r, ov_seq[m], d2, nu_p, use_fading)
                if sh_on:
                    g *= _shadow_gain(seed, n_agents, sh_table, sh_ready, sh_sigma, sh_inv_d, ov_sender[m], r,
                                      ov_x[m], ov_y[m], rx_x[k], rx_y[k], one_a, one_b, pa, pb, s_out)
                interference += g
        if c == HALF_DUPLEX:
            cause[k] = c
            sir_db[k] = math.nan
            continue
        if not heard:
            cause[k] = DELIVERED
            sir_db[k] = math.inf
            continue
        dx = tx_x[f] - rx_x[k]
        dy = tx_y[f] - rx_y[k]
        p = _power(seed, sender[f], r, seq[f], dx * dx + dy * dy, nu_p, use_fading)
        if sh_on:
            p *= _shadow_gain(seed, n_agents, sh_table, sh_ready, sh_sigma, sh_inv_d, sender[f], r, tx_x[f], tx_y[f],
                              rx_x[k], rx_y[k], one_a, one_b, pa, pb, s_out)
        sir = p / interference
        sir_db[k] = 10.0 * math.log10(sir)
        cause[k] = DELIVERED if sir >= capture_lin else COLLIDED


@K.jit
def receive_sinr(
    seed: int, prm: np.ndarray, use_fading: bool,
    sh_on: bool, sh_table: np.ndarray, sh_ready: np.ndarray, sh_sigma: float, sh_inv_d: float,
    n_agents: int,
    sender: np.ndarray, seq: np.ndarray, tx_x: np.ndarray, tx_y: np.ndarray, start: np.ndarray, end: np.ndarray,
    dropped: np.ndarray, ov_ptr: np.ndarray, ov_sender: np.ndarray, ov_seq: np.ndarray, ov_x: np.ndarray,
    ov_y: np.ndarray, ov_start: np.ndarray,
    frame: np.ndarray, rx: np.ndarray, rx_x: np.ndarray, rx_y: np.ndarray,
    cause: np.ndarray, sir_db: np.ndarray,
) -> None:
    """Outcome at receiver rx[k] of finalised frame frame[k] by SINR (see radios.mac.Sinr;
    ``prm``: :meth:`radios.mac.Sinr.kernel_params`), and its worst SINR (dB; NaN when not
    received at all). Times in s, the frames of one MAC all of one airtime."""
    p_ref = prm[0]
    d_ref = prm[1]
    expo = prm[2]
    noise = prm[3]
    rssi_min = prm[4]
    detect = prm[5]
    decode = prm[6]
    fcap = prm[7]
    w_det = prm[8]
    w_cap = prm[9]
    e = 0.5e-9  # half the MAC's clock tick: starts are whole ns
    width = 1
    for f in range(sender.shape[0]):
        width = max(width, ov_ptr[f + 1] - ov_ptr[f])
    pw = np.empty(width, dtype=np.float64)
    st = np.empty(width, dtype=np.float64)
    one_a = np.empty(1, dtype=np.int64)
    one_b = np.empty(1, dtype=np.int64)
    pa = np.empty((1, 2), dtype=np.float64)
    pb = np.empty((1, 2), dtype=np.float64)
    s_out = np.empty(1, dtype=np.float64)
    for k in range(frame.shape[0]):
        f = frame[k]
        r = rx[k]
        sir_db[k] = math.nan
        if dropped[f]:
            cause[k] = QUEUE_DROPPED
            continue
        a = ov_ptr[f]
        m = ov_ptr[f + 1] - a
        duplex = False
        for j in range(m):
            if ov_sender[a + j] == r:
                duplex = True
        if duplex:
            cause[k] = HALF_DUPLEX
            continue
        for j in range(m):
            dx = ov_x[a + j] - rx_x[k]
            dy = ov_y[a + j] - rx_y[k]
            g = _rx_mw(seed, ov_sender[a + j], r, ov_seq[a + j], dx * dx + dy * dy, p_ref, d_ref, expo, use_fading)
            if sh_on:
                g *= _shadow_gain(seed, n_agents, sh_table, sh_ready, sh_sigma, sh_inv_d, ov_sender[a + j], r,
                                  ov_x[a + j], ov_y[a + j], rx_x[k], rx_y[k], one_a, one_b, pa, pb, s_out)
            pw[j] = g
            st[j] = ov_start[a + j]
        dx = tx_x[f] - rx_x[k]
        dy = tx_y[f] - rx_y[k]
        p = _rx_mw(seed, sender[f], r, seq[f], dx * dx + dy * dy, p_ref, d_ref, expo, use_fading)
        if sh_on:
            p *= _shadow_gain(seed, n_agents, sh_table, sh_ready, sh_sigma, sh_inv_d, sender[f], r, tx_x[f], tx_y[f],
                              rx_x[k], rx_y[k], one_a, one_b, pa, pb, s_out)
        t0 = start[f]
        dur = end[f] - t0
        # the worst SINR over the frame: the summed interference is largest just after a start
        i_max = _on_air(pw, st, m, t0, dur, -1, e)
        for j in range(m):
            if t0 < st[j] < t0 + dur:
                i_max = max(i_max, _on_air(pw, st, m, st[j], dur, -1, e))
        sinr = p / (noise + i_max)
        c = DELIVERED
        # 1. the receiver already holds an earlier frame it detected
        for j in range(m):
            td = st[j] + w_det
            if td > t0 + e:
                continue
            strongest = True
            for h in range(m):
                if h != j and abs(st[h] - st[j]) < w_det - e and pw[h] > pw[j]:
                    strongest = False
            if strongest and pw[j] >= rssi_min and pw[j] >= detect * (noise + _on_air(pw, st, m, td, dur, j, e)):
                if not (p >= fcap * pw[j] and t0 <= td + w_cap + e):
                    c = COLLIDED
        # 2. of the preambles beginning within the detection window, the strongest is kept
        for j in range(m):
            if abs(st[j] - t0) < w_det - e and pw[j] > p:
                c = COLLIDED
        if c == DELIVERED:
            # 3. preamble detection at the end of the window
            td = t0 + w_det
            if p < rssi_min or p < detect * noise:
                c = OUTAGE
            elif p < detect * (noise + _on_air(pw, st, m, td, dur, -1, e)):
                c = COLLIDED
        if c == DELIVERED:
            # 4. frame capture by a later, stronger frame
            td = t0 + w_det
            for j in range(m):
                if st[j] >= td - e and st[j] <= td + w_cap + e and pw[j] >= fcap * p:
                    c = COLLIDED
        if c == DELIVERED and sinr < decode:
            # 5. decoding
            c = OUTAGE if p < decode * noise else COLLIDED
        cause[k] = c
        sir_db[k] = 10.0 * math.log10(sinr)


@K.jit
def _on_air(pw: np.ndarray, st: np.ndarray, m: int, t: float, dur: float, skip: int, e: float) -> float:
    """Summed power of the transmissions ``pw[:m]`` (begun at ``st``, s, each ``dur`` s
    long) on the air at ``t`` (s), but ``skip``."""
    total = 0.0
    for h in range(m):
        if h != skip and st[h] <= t + e and t < st[h] + dur - e:
            total += pw[h]
    return total


@K.jit
def _rx_mw(seed: int, snd: int, r: int, seq: int, d2: float, p_ref: float, d_ref: float, expo: float,
           use_fading: bool) -> float:
    """Received power of a transmission of ``snd`` at ``r``, ``d2`` m^2 apart, mW: log-distance
    from ``p_ref`` mW at ``d_ref`` m (no more below it) times |h|^2 from the pair's outage
    draw (as :func:`_power`), without the shadowing."""
    d = max(math.sqrt(d2), d_ref)
    p = p_ref * (d / d_ref) ** (-expo)
    if use_fading:
        p *= -math.log1p(-K.to_unit(K.key_hash(seed, snd, r, seq, 1)))
    return p


@K.jit
def _power(seed: int, snd: int, r: int, seq: int, d2: float, nu_p: float, use_fading: bool) -> float:
    """Received power of a transmission of ``snd`` at ``r`` relative to the reference
    distance, without the shadowing: ``d^-nu_p |h|^2``, |h|^2 from the pair's outage draw.
    Scalars only (a helper given arrays to write into was not inlined and cost some 30 ns
    a pair): the shadowing is :func:`_shadow_gain`."""
    p = max(d2, 1e-12) ** (-0.5 * nu_p)
    if use_fading:
        p *= -math.log1p(-K.to_unit(K.key_hash(seed, snd, r, seq, 1)))
    return p


@K.jit
def _shadow_gain(seed: int, n_agents: int, sh_table: np.ndarray, sh_ready: np.ndarray, sh_sigma: float,
                 sh_inv_d: float, snd: int, r: int, sx: float, sy: float, rx_: float, ry: float,
                 one_a: np.ndarray, one_b: np.ndarray, pa: np.ndarray, pb: np.ndarray, s_out: np.ndarray) -> float:
    """``10^(S/10)`` of the link of ``snd`` at (sx, sy) and ``r`` at (rx_, ry) (m), S its
    shadowing (dB; ``one_a`` .. ``s_out``: room for one link)."""
    one_a[0] = snd
    one_b[0] = r
    pa[0, 0] = sx
    pa[0, 1] = sy
    pb[0, 0] = rx_
    pb[0, 1] = ry
    shadow_db(seed, n_agents, sh_table, sh_ready, sh_sigma, sh_inv_d, one_a, one_b, pa, pb, s_out)
    return 10.0 ** (s_out[0] / 10.0)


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
