"""The loss models with memory, compiled: blackouts, Gilbert-Elliott bursts and Clarke
fading, as one cause per (packet, receiver) pair (:func:`memory_cause`), decided before
the memoryless outage and extra loss of :func:`radios._kernels.decide_link`.

Every cause is a pure function of the packet's key: blackouts of ``(sender, receiver,
t_send)``, bursts of ``(seed, sender, receiver, seq)`` through a recursion over the
link's sequence numbers (:func:`burst_bad`), fading of ``(seed, link, t_send)``
(:mod:`radios._fading_kernel`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from radios._draw_kernel import S_BURST, S_BURST_LOSS, link_unit
from radios._fading_kernel import fading_power
from radios._jit import jit, jit_inline

# loss causes, in the order they are checked
DELIVERED = 0
OUTAGE = 1
EXTRA = 2
BURST = 3
BLACKOUT = 4
FAULT = 5
CAUSE_NAMES = ("delivered", "outage", "extra", "burst", "blackout", "fault")


@jit
def burst_bad(zp: np.uint64, s: int, r: int, seq: int, ge: np.ndarray, bad: np.ndarray,
              last: np.ndarray) -> bool:
    """Gilbert-Elliott state (True = bad) of link (s, r) at packet ``seq``, from the
    link's hash prefix ``zp``. ``ge`` = (p_gb, p_bg, loss_good, loss_bad, pi_bad); the
    state at 0 is ``u_0 < pi_bad``, then ``bad_n = u_n >= p_bg`` if ``bad_{n-1}`` else
    ``u_n < p_gb`` with ``u_n`` the link's BURST draw of ``n``. ``bad``, ``last``: the
    link's state at its last evaluated packet (``last`` = -1: none), updated. The next
    packet costs one step, a gap one step per skipped number, going back a recursion
    from 0: the result is the same in any order."""
    prev = last[s, r]
    if prev == seq:
        return bad[s, r] != 0
    if 0 <= prev < seq:
        x = bad[s, r] != 0
        n0 = prev + 1
    else:
        x = link_unit(zp, 0, S_BURST) < ge[4]
        n0 = 1
    for n in range(n0, seq + 1):
        u = link_unit(zp, n, S_BURST)
        x = u >= ge[1] if x else u < ge[0]
    bad[s, r] = 1 if x else 0
    last[s, r] = seq
    return x


@jit_inline
def burst_lost(zp: np.uint64, s: int, r: int, seq: int, ge: np.ndarray, bad: np.ndarray,
               last: np.ndarray) -> bool:
    """Packet ``seq`` of link (s, r) lost to its burst chain (:func:`burst_bad`): its
    BURST_LOSS draw below ``loss_bad`` in the bad state, ``loss_good`` in the good."""
    x = burst_bad(zp, s, r, seq, ge, bad, last)
    return link_unit(zp, seq, S_BURST_LOSS) < (ge[3] if x else ge[2])


@jit
def burst_lost_row(prefix: np.ndarray, s: int, receivers: np.ndarray, seq: int, ge: np.ndarray,
                   bad: np.ndarray, last: np.ndarray, out: np.ndarray) -> None:
    """:func:`burst_lost` of packet ``seq`` of ``s`` to each of ``receivers``."""
    for k in range(receivers.shape[0]):
        r = receivers[k]
        out[k] = burst_lost(prefix[s, r], s, r, seq, ge, bad, last)


@jit_inline
def memory_cause(mem: Any, prefix: np.ndarray, s: int, r: int, seq: int, t_send: float, dist: float,
                 outage_c: float, nu_p: float) -> int:
    """The cause of the loss models with memory, checked in order (blackout, burst,
    correlated fading; 0 = none of them) for packet ``seq`` of ``s`` to ``r`` sent at
    ``t_send`` (s) over ``dist`` (m). ``mem`` = (blackouts, burst, fading), each empty
    when the radio has none (arrays only: a scalar costs a call as much as an array):
    ``blackouts`` (k, 4): start, end (s), a, b (b < 0: every link of agent a);
    ``burst`` = (ge, bad, last) of :func:`burst_bad`; ``fading`` = ``fd`` of
    :func:`fading_gain`."""
    blackouts, burst, fading = mem
    for j in range(blackouts.shape[0]):
        if blackouts[j, 0] <= t_send < blackouts[j, 1]:
            a = blackouts[j, 2]
            b = blackouts[j, 3]
            if b < 0.0:
                if s == a or r == a:
                    return BLACKOUT
            elif (s == a and r == b) or (s == b and r == a):
                return BLACKOUT
    ge, bad, last = burst
    if ge.shape[0] > 0 and burst_lost(prefix[s, r], s, r, seq, ge, bad, last):
        return BURST
    if fading[1].shape[0] > 0 and fading_power(prefix, fading, s, r, t_send) < outage_c * dist ** nu_p:
        return OUTAGE
    return DELIVERED


@jit
def memory_causes(prefix: np.ndarray, senders: np.ndarray, seqs: np.ndarray, t_send: np.ndarray,
                  receivers: np.ndarray, dist: np.ndarray, outage_c: float, nu_p: float, mem: Any,
                  cause: np.ndarray) -> None:
    """:func:`memory_cause` of each pair into ``cause`` (for a radio whose fading is
    decided outside the compiled path, between these causes and the others)."""
    for k in range(receivers.shape[0]):
        s = senders[k]
        r = receivers[k]
        cause[k] = memory_cause(mem, prefix, s, r, seqs[k], t_send[k], dist[k], outage_c, nu_p)

