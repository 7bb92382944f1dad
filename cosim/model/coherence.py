"""The fading's coherence time each agent measures on line, per link, from the packets it
receives (issue 29): nothing of the configured Doppler, nothing of the true channel.

The estimator counts the level crossings of the received SNR (Rice 1944/45; Clarke's model,
as Tepedelenlioglu and Giannakis's crossing-rate Doppler estimators do). Under Rayleigh fading
with Clarke's spectrum the envelope crosses upwards a level ``rho`` times its RMS
``N(rho) = sqrt(2 pi) f_D rho exp(-rho^2)`` times per second (Hz), a rate that hardly depends
on the level near the median (``rho^2 = ln 2``: 1.044 f_D; 0.92 to 1.075 f_D for ``rho^2`` in
[0.3, 1]); the coherence time (s) is ``T_c = 0.423 / f_D`` (Clarke/Jakes, Rappaport eq. 5.40c).
Why this one: it needs no knowledge of the link's mean SNR nor of its outage (a level near
the median is tracked), it works at any spacing, short links that lose nothing too (loss runs
exist only where the link loses packets, and Rice's inversion from them needs the outage at
the link's place), and it is robust to the radio's 1 dB reports (a hysteresis of
:data:`HYSTERESIS_DB` either side of the level).

Per received packet with its reported SNR ``x`` (dB), heard ``gap`` s after the previous one
(beacons missed between them were lost: below the threshold, so below the median while the
link's outage is below one half):

* the level ``m`` (dB) tracks the median by stochastic approximation, at :data:`LEVEL_RATE`
  dB per second of time heard (at first faster, :data:`LEVEL_START_DB` over the packets heard):
  down over the lost beacons, then up or down by the packet's step (equilibrium: as much time
  above as below);
* the state goes *below* on a loss or ``x < m - h``, *above* on ``x > m + h``; each rise to
  *above* is a crossing;
* crossings ``K`` and time heard ``O`` (s) are forgotten by ``exp(-gap / MEMORY_S)``, and
  ``T_c = COHERENCE_PER_CROSSING * O / max(K, 1)``.

A coherence time below :data:`RESOLVED_BEACONS` beacon intervals is not resolved by the packets
and is taken as none (0). It is total: no packet yet gives ``T_c = 0`` (no memory known), a static channel or one that
stays below (no crossing) a ``T_c`` that grows with the time heard (to
``COHERENCE_PER_CROSSING * MEMORY_S``), never NaN nor inf. Independent fading (every packet
its own draw) crosses some ``f_B / 4.5`` times per second: 1.8 beacon intervals, so none.
A packet without a reported SNR (NaN) counts as heard only. The state is four columns of the
agent's slot table (:class:`cosim.model.layout.Slot`: ``TC_LEVEL``, ``TC_ABOVE``,
``TC_CROSS``, ``TC_TIME``).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from cosim.jit import jit
from cosim.model.layout import Own, Param, Slot

LEVEL_RATE = 2.0  #: dB/s: the median's tracking speed (a 60 m approach changes the mean SNR some 1 dB/s)
#: dB: and at first (a link's first packet may be a fade's) by this over the packets heard so far, a running
#: median's 1/n steps (Rayleigh's SNR has a spread of 5.6 dB), until those are below LEVEL_RATE's
LEVEL_START_DB = 5.6
HYSTERESIS_DB = 1.0  #: dB either side of the level (one report step)
MEMORY_S = 10.0  #: s: crossings and time forgotten over this (10 crossings at 1 Hz, 200 at 20 Hz)
#: up-crossings per second per Hz of Doppler of this algorithm, calibrated on Clarke fading
#: (radios.fading.FadingField, 16 sinusoids, 1 kHz, 1 dB reports, outage 0.09; 16 links of 300 s
#: at 3 Hz, field seed 101: 0.911): below Rice's 1.044 at the median by the hysteresis, the same at
#: 1, 8 and 20 Hz within 2 % (tests/cosim/test_coherence.py checks 3 and 20 Hz on another field)
CROSSINGS_PER_HZ = 0.91
CLARKE_COHERENCE = 0.423  #: s Hz: T_c f_D of Clarke fading (cosim.config.tuning.CLARKE_COHERENCE)
COHERENCE_PER_CROSSING = CLARKE_COHERENCE * CROSSINGS_PER_HZ  #: T_c over the mean time between crossings
#: beacon intervals: a coherence time below this many is not resolved by the packets, and is taken as none
#: (0): a channel independent from packet to packet reads 1.8 intervals (it crosses once in some 4.5
#: packets), which ten times over would set a memory of 18 beacons, above auto's 10 for no fading memory
#: (wifi-adhoc at 50 Hz: 0.36 s against 0.2 s)
RESOLVED_BEACONS = 2.5
#: beacon intervals: the dither's law (:func:`dither_of`) follows only a coherence time of at least this
#: many: a shorter one fits within the estimator's floor memory of ten beacons (auto's), so its samples
#: are the beacons, not the fades, and a wider swing buys nothing; and an independent channel at 10 Hz
#: reads 1.8 to 2.6 intervals (0.18 to 0.26 s, above the law's 0.15 s) when its crossings scatter
DITHER_BEACONS = 10.0


@jit
def packet(row: np.ndarray, snr_db: float, gap: float, interval: float) -> None:
    """A packet received with the reported SNR ``snr_db`` (dB; NaN: none) ``gap`` s after the
    previous one heard (< 0: the first), in the slot ``row`` (:class:`Slot`); ``interval``: the
    beacon interval, s."""
    if gap < 0.0:
        row[Slot.TC_LEVEL] = snr_db
        row[Slot.TC_ABOVE] = 0.0
        row[Slot.TC_CROSS] = 0.0
        row[Slot.TC_TIME] = 0.0
        return
    lam = math.exp(-gap / MEMORY_S)
    row[Slot.TC_TIME] = lam * row[Slot.TC_TIME] + gap
    row[Slot.TC_CROSS] *= lam
    lost = gap - interval if gap > 1.5 * interval else 0.0
    if lost > 0.0:
        row[Slot.TC_ABOVE] = 0.0
    if math.isnan(snr_db):
        return
    m = row[Slot.TC_LEVEL]
    if math.isnan(m):
        m = snr_db
    step = max(LEVEL_RATE * interval, LEVEL_START_DB * interval / max(row[Slot.TC_TIME], interval))
    m -= step * lost / interval
    m += step if snr_db > m else -step
    row[Slot.TC_LEVEL] = m
    if row[Slot.TC_ABOVE] == 0.0 and snr_db > m + HYSTERESIS_DB:
        row[Slot.TC_ABOVE] = 1.0
        row[Slot.TC_CROSS] += 1.0
    elif snr_db < m - HYSTERESIS_DB:
        row[Slot.TC_ABOVE] = 0.0


@jit
def coherence_s(row: np.ndarray, interval: float) -> float:
    """The coherence time (s) the slot ``row`` has measured with beacons every ``interval`` s (0:
    nothing heard yet, or less than :data:`RESOLVED_BEACONS` intervals: no memory)."""
    tc = COHERENCE_PER_CROSSING * row[Slot.TC_TIME] / max(row[Slot.TC_CROSS], 1.0)
    return tc if tc >= RESOLVED_BEACONS * interval else 0.0


@jit
def memory_s(row: np.ndarray, pa: np.ndarray) -> float:
    """The estimator's memory (s) of the link in slot ``row`` under ``estimator.memory =
    "measured"``: ``Param.MEMORY_FADES`` coherence times, within ``[MEMORY_MIN, MEMORY_MAX]``."""
    return max(pa[Param.MEMORY_MIN], min(pa[Param.MEMORY_FADES] * coherence_s(row, pa[Param.INTERVAL]),
                                          pa[Param.MEMORY_MAX]))


@jit
def dither_m(tc: float, a0: float, t0: float, a_max: float) -> float:
    """The dither amplitude (m) of a link that measures the coherence time ``tc`` (s) under
    ``esc.dither = "measured"``: ``a0 sqrt(tc / t0)`` within ``[a0, a_max]`` (m; ``t0`` s). Over a
    window W the outage estimate has some W / T_c independent samples, so its noise grows as
    sqrt(T_c), and the regression slope's noise falls as 1 / a: a link whose fading is slower swings
    wider by as much, to the same slope noise as at ``t0``. No coherence measured (``tc = 0``: nothing
    heard yet, or independent fading) or ``t0 <= 0`` (the law off): ``a0``."""
    if t0 <= 0.0 or tc <= 0.0:
        return a0
    return max(a0, min(a0 * math.sqrt(tc / t0), a_max))


@jit
def dither_of(row: np.ndarray, pa: np.ndarray) -> float:
    """:func:`dither_m` of the slot ``row`` (:class:`Slot`), from the coherence time it measures (none
    below :data:`DITHER_BEACONS` beacon intervals), with the law's parameters of ``pa`` (``Param.A``,
    ``DITHER_T0``, ``DITHER_MAX``), m."""
    tc = coherence_s(row, pa[Param.INTERVAL])
    if tc < DITHER_BEACONS * pa[Param.INTERVAL]:
        tc = 0.0
    return dither_m(tc, pa[Param.A], pa[Param.DITHER_T0], pa[Param.DITHER_MAX])


@jit
def link_coherence(S: np.ndarray, G: np.ndarray, interval: float) -> np.ndarray:
    """(k,): the coherence time (s) measured on each current link of the agent with tables ``S``
    and ``G`` (beacons every ``interval`` s), in :func:`cosim.model.tick.link_rows`' order (by slot)."""
    ns = int(G[Own.SLOTS])
    out = np.empty(int(G[Own.LINKS]))
    q = 0
    for s in range(ns):
        if S[s, Slot.LINK] > 0:
            out[q] = coherence_s(S[s], interval)
            q += 1
    return out


@jit
def _run(row: np.ndarray, snr_db: np.ndarray, t: np.ndarray, interval: float, out: np.ndarray) -> None:
    for i in range(t.shape[0]):
        packet(row, snr_db[i], t[i] - t[i - 1] if i > 0 else -1.0, interval)
        out[i] = coherence_s(row, interval)


def series(snr_db: npt.ArrayLike, t: npt.ArrayLike, interval: float) -> npt.NDArray[np.float64]:
    """The coherence time (s) one slot measures after each of the packets received at send times
    ``t`` (s, increasing) with the reported SNRs ``snr_db`` (dB; NaN: none), beacons every
    ``interval`` s (those missing from ``t`` lost): :func:`packet` in turn, in one compiled loop."""
    tt = np.ascontiguousarray(t, dtype=np.float64)
    s = np.ascontiguousarray(np.broadcast_to(np.asarray(snr_db, dtype=np.float64), tt.shape))
    out = np.empty(tt.shape)
    _run(np.zeros(int(Slot.ESC)), s, tt, float(interval), out)
    return out
