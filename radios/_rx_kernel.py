"""Compiled reception of the MAC models (:mod:`radios.mac`): per receiver, each frame's
fate among the frames that overlap it, by the capture SIR (:func:`receive`) or by the
SINR with ns-3's preamble rules (:func:`receive_sinr`), and the received powers both
take. The cause codes are :mod:`radios._mac_kernel`'s.
"""

from __future__ import annotations

import math

import numpy as np

from radios import _kernels as K
from radios._mac_kernel import COLLIDED, DELIVERED, HALF_DUPLEX, OUTAGE, QUEUE_DROPPED
from radios.shadowing import shadow_db


@K.jit
def receive(link: tuple, shadow: tuple, frames: tuple, overlaps: tuple, pairs: tuple, out: tuple) -> None:
    """Outcome at receiver ``rx[k]`` of finalised frame ``frame[k]`` (see radios.mac.Reception).

    The records (tuples, unpacked once): ``link`` = (seed, nu_p, the interference range
    squared (m^2), the capture threshold (linear; inf: none), fading) and ``shadow`` = (on,
    table, ready, sigma (dB), 1 / d_corr (1/m), n_agents), both of
    :meth:`radios.mac.Mac.reception_args`; ``frames`` = (sender, seq, x, y, dropped) and
    ``overlaps`` = (ov_ptr, sender, seq, x, y) of :class:`radios.mac.Transmissions`;
    ``pairs`` = (frame, rx, rx_x, rx_y); ``out`` = (cause, sir_db), written."""
    seed, nu_p, interf2, capture_lin, use_fading = link
    sh_on, sh_table, sh_ready, sh_sigma, sh_inv_d, n_agents = shadow
    sender, seq, tx_x, tx_y, dropped = frames
    ov_ptr, ov_sender, ov_seq, ov_x, ov_y = overlaps
    frame, rx, rx_x, rx_y = pairs
    cause, sir_db = out
    one_a, one_b, pa, pb, s_out = _one_link_room()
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
def receive_sinr(seed: int, prm: np.ndarray, use_fading: bool, shadow: tuple, frames: tuple, overlaps: tuple,
                 pairs: tuple, out: tuple) -> None:
    """Outcome at receiver rx[k] of finalised frame frame[k] by SINR (see radios.mac.Sinr;
    ``prm``: :meth:`radios.mac.Sinr.kernel_params`), and its worst SINR (dB; NaN when not
    received at all). Times in s, the frames of one MAC all of one airtime. The records are
    :func:`receive`'s, ``frames`` = (sender, seq, x, y, start, end, dropped) and ``overlaps``
    with each overlap's start last."""
    sh_on, sh_table, sh_ready, sh_sigma, sh_inv_d, n_agents = shadow
    sender, seq, tx_x, tx_y, start, end, dropped = frames
    ov_ptr, ov_sender, ov_seq, ov_x, ov_y, ov_start = overlaps
    frame, rx, rx_x, rx_y = pairs
    cause, sir_db = out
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
    one_a, one_b, pa, pb, s_out = _one_link_room()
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
def _one_link_room() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Room for one link of :func:`_shadow_gain`: ``one_a, one_b`` (ids), ``pa, pb``
    (positions, m) and ``s_out`` (its shadowing, dB)."""
    return (np.empty(1, dtype=np.int64), np.empty(1, dtype=np.int64), np.empty((1, 2), dtype=np.float64),
            np.empty((1, 2), dtype=np.float64), np.empty(1, dtype=np.float64))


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

