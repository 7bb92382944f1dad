"""Compiled per-packet hot path (numba when available, plain Python otherwise).

The functions here are written once, in the subset of Python that numba
compiles; without numba they run unchanged as (slow) Python. Their draws are those
of :mod:`radios._draw_kernel` (bit for bit :func:`radios.rng.hash64`); the loss
models with memory are :mod:`radios._loss_kernel`, decided in the same pass
(:func:`decide_link`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from radios._draw_kernel import (  # noqa: F401 - the draws, re-exported for the package's tests
    GOLDEN,
    S_DELAY,
    S_EXTRA,
    S_OUTAGE,
    key_hash,
    link_unit,
    mix,
    to_unit,
)
from radios._fading_kernel import fading_power
from radios._jit import HAVE_NUMBA, jit, jit_inline  # noqa: F401 - re-exported for the kernels of both packages
from radios._loss_kernel import (  # noqa: F401 - the causes, re-exported
    BLACKOUT,
    BURST,
    CAUSE_NAMES,
    DELIVERED,
    EXTRA,
    FAULT,
    OUTAGE,
    memory_cause,
)
from radios.channel import outage_at


@jit
def ndtri(p: float) -> float:
    """Inverse standard normal CDF (Acklam's rational start, two Halley steps)."""
    a = (-3.969683028665376e01, 2.209460984245205e02, -2.759285104469687e02,
         1.383577518672690e02, -3.066479806614716e01, 2.506628277459239e00)
    b = (-5.447609879822406e01, 1.615858368580409e02, -1.556989798598866e02,
         6.680131188771972e01, -1.328068155288572e01)
    c = (-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e00,
         -2.549732539343734e00, 4.374664141464968e00, 2.938163982698783e00)
    d = (7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e00,
         3.754408661907416e00)
    if p < 0.02425:
        q = math.sqrt(-2.0 * math.log(p))
        x = (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) / (
            (((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0)
    elif p > 1.0 - 0.02425:
        q = math.sqrt(-2.0 * math.log1p(-p))
        x = -(((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) / (
            (((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0)
    else:
        q = p - 0.5
        r = q * q
        x = (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q / (
            ((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0)
    for _ in range(2):
        # residual Phi(x) - p; above 1/2 from the upper tail, where 1 - p is exact,
        # so that the refinement stays accurate for p near 1
        if p > 0.5:
            e = (1.0 - p) - 0.5 * math.erfc(x / math.sqrt(2.0))
        else:
            e = 0.5 * math.erfc(-x / math.sqrt(2.0)) - p
        u = e * math.sqrt(2.0 * math.pi) * math.exp(x * x / 2.0)
        x = x - u / (1.0 + x * u / 2.0)
    return x


@jit
def delay_from_u(u: float, code: int, dp: np.ndarray) -> float:
    """Inverse CDF of :class:`radios.delay.DelayModel` (dp = its kernel_params)."""
    lat = dp[0]
    jit_max = dp[1]
    if code == 0 or jit_max == 0.0:
        return lat
    if code == 1:
        return lat + jit_max * u
    if code == 2:
        # mean and std are folded into dp via the truncation CDF values dp[2], dp[3]
        # and the affine map stored after them
        z = ndtri(dp[2] + (dp[3] - dp[2]) * u)
        j = dp[4] + dp[5] * z
        return lat + min(max(j, 0.0), jit_max)
    j = -dp[2] * math.log1p(-dp[3] * u)
    return lat + min(j, jit_max)


@jit
def decide_one(z: np.uint64, c: int, dist: float, t_send: float, outage_c: float, nu_p: float,
               use_outage: bool, p_extra: float, delay_code: int, dp: np.ndarray) -> tuple[int, float]:
    """Cause and arrival time (s) of one (packet, receiver) pair from its key hash ``z``;
    ``c``: a cause decided before (0 = none). FIFO is the caller's."""
    if c == 0 and use_outage:
        u = to_unit(mix((z ^ S_OUTAGE) + GOLDEN))
        if u < outage_at(dist, outage_c, nu_p):
            c = 1
    if c == 0 and p_extra > 0.0:
        u = to_unit(mix((z ^ S_EXTRA) + GOLDEN))
        if u < p_extra:
            c = 2
    return c, t_send + delay_from_u(to_unit(mix((z ^ S_DELAY) + GOLDEN)), delay_code, dp)


@jit
def decide_link(prefix: np.ndarray, snd: Any, seq: Any, t_send: float, r: int, dist: float, c: int,
                outage_c: float, nu_p: float, use_outage: bool, p_extra: float, delay_code: int,
                dp: np.ndarray, fifo: bool, last_arrival: np.ndarray, mem: Any) -> tuple[int, float]:
    """Cause and arrival time (s) of packet ``seq`` of ``snd`` to ``r``, with the link's
    FIFO state (``last_arrival``, updated in place when ``fifo``) and the loss models
    with memory of ``mem`` (:func:`memory_cause`; None: none, compiled away), decided
    in the same compiled pass before the independent outage and extra loss.
    :meth:`radios.Radio.link_args` gives every argument but the pair's own."""
    zp = prefix[snd, r]
    if mem is not None:
        if c == 0:
            c = memory_cause(mem, prefix, snd, r, seq, t_send, dist, outage_c, nu_p)
    c, a = decide_one(mix((zp ^ np.uint64(seq)) + GOLDEN), c, dist, t_send,
                      outage_c, nu_p, use_outage, p_extra, delay_code, dp)
    if c == 0 and fifo:
        if a < last_arrival[snd, r]:
            a = last_arrival[snd, r]
        last_arrival[snd, r] = a
    return c, a


@jit
def decide_pair(prefix: np.ndarray, snd: Any, seq: Any, t_send: float, r: int, dist: float, c: int,
                outage_c: float, nu_p: float, use_outage: bool, p_extra: float, delay_code: int,
                dp: np.ndarray, fifo: bool, last_arrival: np.ndarray) -> tuple[int, float]:
    """:func:`decide_link` for a radio without memory (:attr:`radios.Radio.stateless`,
    :meth:`radios.Radio.pair_args`)."""
    return decide_link(prefix, snd, seq, t_send, r, dist, c, outage_c, nu_p, use_outage, p_extra,
                       delay_code, dp, fifo, last_arrival, None)


@jit
def decide_broadcast(
    prefix: np.ndarray,  # uint64[n, n]: hash prefix of (seed, sender, receiver)
    sender: int,
    receivers: np.ndarray,  # int64[k]
    dist: np.ndarray,  # float64[k], m
    seq: int,
    t_send: float,
    outage_c: float,
    nu_p: float,
    use_outage: bool,
    p_extra: float,
    delay_code: int,
    dp: np.ndarray,
    fifo: bool,
    last_arrival: np.ndarray,  # float64[n, n], updated in place when fifo
    mem: Any,  # the loss models with memory (decide_link), or None
    cause: np.ndarray,  # int8[k], in: causes decided before (0 = none); out: final
    arrival: np.ndarray,  # float64[k], out: arrival time, s
) -> None:
    """:func:`decide_link` of packet ``seq`` of ``sender`` to each of ``receivers``."""
    for k in range(receivers.shape[0]):
        cause[k], arrival[k] = decide_link(prefix, sender, seq, t_send, receivers[k], dist[k], cause[k],
                                           outage_c, nu_p, use_outage, p_extra, delay_code, dp, fifo,
                                           last_arrival, mem)


@jit
def decide_pairs(
    prefix: np.ndarray,  # uint64[n, n]: hash prefix of (seed, sender, receiver)
    senders: np.ndarray,  # int64[k]
    seqs: np.ndarray,  # int64[k]
    t_send: np.ndarray,  # float64[k], s
    receivers: np.ndarray,  # int64[k]
    dist: np.ndarray,  # float64[k], m
    outage_c: float,
    nu_p: float,
    use_outage: bool,
    p_extra: float,
    delay_code: int,
    dp: np.ndarray,
    fifo: bool,
    last_arrival: np.ndarray,  # float64[n, n], updated in place when fifo
    mem: Any,
    cause: np.ndarray,  # int8[k], in: causes decided before (0 = none); out: final
    arrival: np.ndarray,  # float64[k], out: arrival time, s
) -> None:
    """Like :func:`decide_broadcast` for arbitrary (sender, seq, receiver) pairs.
    Pairs of one link must come in sequence order (FIFO state)."""
    for k in range(receivers.shape[0]):
        cause[k], arrival[k] = decide_link(prefix, senders[k], seqs[k], t_send[k], receivers[k], dist[k],
                                           cause[k], outage_c, nu_p, use_outage, p_extra, delay_code, dp,
                                           fifo, last_arrival, mem)


@jit
def decide_rows(
    prefix: np.ndarray,  # uint64[n, n]
    rows: np.ndarray,  # float64[m, >= 4]: beacon rows (sender, seq, tick, t_send, ...)
    b: np.ndarray,  # int64[k]: the beacon row of each pair
    receivers: np.ndarray,  # int64[k]
    dist: np.ndarray,  # float64[k], m
    outage_c: float,
    nu_p: float,
    use_outage: bool,
    p_extra: float,
    delay_code: int,
    dp: np.ndarray,
    fifo: bool,
    last_arrival: np.ndarray,
    mem: Any,
    cause: np.ndarray,
    arrival: np.ndarray,
) -> None:
    """:func:`decide_pairs` with each pair's sender, seq and send time read from its
    beacon row ``rows[b[k]]`` (as ``rows[b, 0].astype(np.int64)`` etc. would give)."""
    for k in range(receivers.shape[0]):
        i = b[k]
        cause[k], arrival[k] = decide_link(prefix, np.int64(rows[i, 0]), np.int64(rows[i, 1]), rows[i, 3],
                                           receivers[k], dist[k], cause[k], outage_c, nu_p, use_outage,
                                           p_extra, delay_code, dp, fifo, last_arrival, mem)



@jit
def fade_power(z: np.uint64, use_outage: bool) -> float:
    """|h|^2 of a (packet, receiver) pair from the outage draw of its key hash ``z``:
    ``-ln(1 - u)`` (Exp(1), Rayleigh block fading), so that the packet is lost iff
    ``|h|^2 < outage_c dist**nu_p``; 1 when the outage is not modelled."""
    if not use_outage:
        return 1.0
    return -math.log1p(-to_unit(mix((z ^ S_OUTAGE) + GOLDEN)))


@jit
def snr_link(prefix: np.ndarray, fd: Any, faded: bool, snd: Any, seq: Any, r: Any, t_send: float, dist: float,
             snr0_db: float, r0: float, nu_p: float, use_outage: bool) -> float:
    """Received SNR (dB) of packet ``seq`` of ``snd`` at ``r``, ``dist`` m away: ``SNR(r) |h|^2``
    with ``SNR(r) = snr0 (r0/r)^nu_p`` and |h|^2 from the pair's outage draw
    (:func:`fade_power`), or with Clarke fading (``faded``) the link's at the send time
    ``t_send`` (s) (:func:`fading_power`): the same |h|^2 as decides its outage."""
    if faded:
        p = fading_power(prefix, fd, snd, r, t_send)
    else:
        p = fade_power(mix((prefix[snd, r] ^ np.uint64(seq)) + GOLDEN), use_outage)
    return snr0_db + 10.0 * nu_p * math.log10(r0 / dist) + 10.0 * math.log10(p)


@jit
def quantise_db(snr_db: float, step_db: float, min_db: float, max_db: float) -> float:
    """The reported SNR (dB): the nearest multiple of ``step_db`` (ties to even, as
    :meth:`radios.SnrReport.quantise`), clipped to ``[min_db, max_db]``."""
    q = np.rint(snr_db / step_db) * step_db
    return min(max(q, min_db), max_db)


@jit
def snr_pairs(prefix: np.ndarray, fd: Any, faded: bool, senders: np.ndarray, seqs: np.ndarray,
              receivers: np.ndarray, t_send: np.ndarray, dist: np.ndarray, snr0_db: float, r0: float, nu_p: float,
              use_outage: bool, out: np.ndarray) -> None:
    """:func:`snr_link` of each pair."""
    for k in range(receivers.shape[0]):
        out[k] = snr_link(prefix, fd, faded, senders[k], seqs[k], receivers[k], t_send[k], dist[k], snr0_db, r0,
                          nu_p, use_outage)
