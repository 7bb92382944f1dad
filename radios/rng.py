"""Counter-based random numbers: every draw is a pure function of its key.

A packet's fate must not depend on the order in which packets are evaluated, on
the transport, or on how agents are spread over processes. So no draw comes from
a stateful generator: each uniform is a hash of
``(seed, sender, receiver, sequence number, stream)`` with the SplitMix64
finalizer, computed in vectorized numpy ``uint64`` arithmetic (wrap-around is
the intended modular arithmetic). Any argument may be an array; they broadcast.

Streams separate the independent draws one packet needs (loss, delay, bursts,
fading, ...); use the named constants of :class:`Stream`.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
import numpy.typing as npt

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S12 = np.uint64(12)
_TWO_M52 = 2.0**-52

IntLike = int | npt.NDArray[np.integer]


class Stream(IntEnum):
    """Named draw streams of one packet."""

    OUTAGE = 1
    EXTRA_LOSS = 2
    BURST = 3
    FADING_RE = 4
    FADING_IM = 5
    DELAY = 6
    CORRUPT = 7
    DUPLICATE = 8
    REORDER = 9
    FADING_INIT_RE = 10
    FADING_INIT_IM = 11
    BURST_LOSS = 12
    BACKOFF = 13  #: a frame's CSMA backoff (receiver 0)
    SHADOW_KA = 14  #: shadowing: wavenumber of a term, lower-id endpoint (receiver = higher id)
    SHADOW_KA_DIR = 15  #: shadowing: direction of that wavevector
    SHADOW_KB = 16  #: shadowing: wavenumber of a term, higher-id endpoint
    SHADOW_KB_DIR = 17
    SHADOW_PHASE = 18  #: shadowing: phase of a term
    FADING_THETA = 19  #: Clarke fading: angle offset of a link (lower id, higher id, 0)
    FADING_PHASE_I = 20  #: Clarke fading: phase of an in-phase term (lower id, higher id, term)
    FADING_PHASE_Q = 21  #: Clarke fading: phase of a quadrature term
    BEACON_PHASE = 22  #: the tick an agent's beacons start at (sender = the agent, receiver and seq 0)
    SEND_JITTER = 23  #: a frame's offer after its beacon's tick (sender, receiver 0, seq)


def _mix(z: npt.NDArray[np.uint64]) -> npt.NDArray[np.uint64]:
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


def _u64(x: IntLike) -> npt.NDArray[np.uint64]:
    return np.asarray(x, dtype=np.int64).astype(np.uint64)


def hash64(
    seed: IntLike, sender: IntLike, receiver: IntLike, seq: IntLike, stream: IntLike
) -> npt.NDArray[np.uint64]:
    """64-bit hash of the key; arguments broadcast against each other."""
    with np.errstate(over="ignore"):
        z = _mix(_u64(seed) + _GOLDEN)
        for part in (sender, receiver, seq, stream):
            z = _mix((z ^ _u64(part)) + _GOLDEN)
    return z


def prefix_table(seed: int, n_agents: int) -> npt.NDArray[np.uint64]:
    """(n, n): the state of :func:`hash64` after mixing ``seed``, the sender (row) and
    the receiver (column), from which the compiled paths finish a key's hash with its
    sequence number and stream."""
    ids = _u64(np.arange(n_agents, dtype=np.int64))
    with np.errstate(over="ignore"):
        z = _mix(_u64(seed) + _GOLDEN)
        z = _mix((z ^ ids) + _GOLDEN)
        return _mix((z[:, None] ^ ids[None, :]) + _GOLDEN)


def uniform(
    seed: IntLike, sender: IntLike, receiver: IntLike, seq: IntLike, stream: IntLike
) -> npt.NDArray[np.float64]:
    """Uniform draws in the open interval (0, 1), one per broadcast key.

    The midpoints (k + 1/2) / 2^52 of the top 52 bits: exact in float64, so that no
    draw rounds to 0 or 1 (with 53 bits, k + 1/2 is not representable for k >= 2^52
    and the largest k rounded up to exactly 1).
    """
    h = hash64(seed, sender, receiver, seq, stream)
    return ((h >> _S12).astype(np.float64) + 0.5) * _TWO_M52


def normal(
    seed: IntLike, sender: IntLike, receiver: IntLike, seq: IntLike, stream: IntLike
) -> npt.NDArray[np.float64]:
    """Standard normal draws by inverse CDF of :func:`uniform`."""
    from scipy.special import ndtri

    return np.asarray(ndtri(uniform(seed, sender, receiver, seq, stream)), dtype=np.float64)
