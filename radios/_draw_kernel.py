"""The counter-based draws of :mod:`radios.rng`, compiled: SplitMix64 finalisers over a
key ``(seed, sender, receiver, seq, stream)``, bit for bit :func:`radios.rng.hash64` and
:func:`radios.rng.uniform` (``tests/radios/test_rng.py`` checks it). The other kernels
of the package (:mod:`radios._kernels`, :mod:`radios._loss_kernel`,
:mod:`radios._fading_kernel`) draw through these.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from radios._jit import jit, jit_inline
from radios.rng import Stream

GOLDEN = np.uint64(0x9E3779B97F4A7C15)
M1 = np.uint64(0xBF58476D1CE4E5B9)
M2 = np.uint64(0x94D049BB133111EB)
TWO_M52 = 2.0**-52

# the stream ids of radios.rng.Stream the kernels draw from, as compiled constants
S_OUTAGE, S_EXTRA, S_BURST, S_DELAY, S_BURST_LOSS, S_FADING_THETA, S_FADING_PHASE_I, S_FADING_PHASE_Q = (
    np.uint64(s) for s in (Stream.OUTAGE, Stream.EXTRA_LOSS, Stream.BURST, Stream.DELAY, Stream.BURST_LOSS,
                           Stream.FADING_THETA, Stream.FADING_PHASE_I, Stream.FADING_PHASE_Q))


@jit
def mix(z: np.uint64) -> np.uint64:
    z = (z ^ (z >> np.uint64(30))) * M1
    z = (z ^ (z >> np.uint64(27))) * M2
    return z ^ (z >> np.uint64(31))


@jit
def key_hash(seed: Any, sender: Any, receiver: Any, seq: Any, stream: Any) -> np.uint64:
    """:func:`radios.rng.hash64` of one key (non-negative integers)."""
    z = mix(np.uint64(seed) + GOLDEN)
    z = mix((z ^ np.uint64(sender)) + GOLDEN)
    z = mix((z ^ np.uint64(receiver)) + GOLDEN)
    z = mix((z ^ np.uint64(seq)) + GOLDEN)
    return mix((z ^ np.uint64(stream)) + GOLDEN)


@jit
def to_unit(h: np.uint64) -> float:
    # same as radios.rng.uniform: exact midpoints of the top 52 bits, never 0 or 1
    return (float(h >> np.uint64(12)) + 0.5) * TWO_M52


@jit_inline
def link_unit(zp: np.uint64, seq: Any, stream: np.uint64) -> float:
    """:func:`radios.rng.uniform` of ``(seed, sender, receiver, seq, stream)`` from the
    link's hash prefix ``zp`` (:func:`radios.rng.prefix_table`)."""
    return to_unit(mix((mix((zp ^ np.uint64(seq)) + GOLDEN) ^ stream) + GOLDEN))

