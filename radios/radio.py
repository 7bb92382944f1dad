"""The emulated radio: the fate (lost or delivered, and when) of each packet.

:class:`Radio` decides one broadcast to many receivers per call. Every draw is
keyed by ``(seed, sender, receiver, seq, stream)`` (:mod:`radios.rng`), so the
result does not depend on who evaluates it, in which process, or in which
order, with one exception that is inherent: on a FIFO link a packet may be held
back behind the previous delivered packet of the same link, so a link's packets
must be decided in sequence order (which every sender and receiver does).

Loss causes, checked in this order (the first that applies is reported):
``blackout``, ``burst`` (Gilbert-Elliott), ``outage`` (Rayleigh block fading at
the true distance, independent per packet, or Gauss-Markov correlated fading),
``extra`` (independent loss). Beyond ``cutoff`` (m) nothing is delivered and the
packet is not counted as sent to that receiver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from radios import _kernels as K
from radios import _validate as v
from radios import rng
from radios.channel import ChannelParams
from radios.delay import DelayModel
from radios.loss import Blackout, BurstChain, CorrelatedFading, FadingChain, GilbertElliott

OutageModel = Literal["rayleigh", "correlated", "none"]


@dataclass(frozen=True)
class RadioParams:
    """Everything that decides a packet's fate, except the seed."""

    channel: ChannelParams = field(default_factory=ChannelParams)
    outage: OutageModel = "rayleigh"
    extra_loss: float = 0.0  #: independent loss probability per packet
    burst: GilbertElliott | None = None
    fading: CorrelatedFading | None = None  #: used when outage == "correlated"
    blackouts: tuple[Blackout, ...] = ()
    delay: DelayModel = field(default_factory=DelayModel)
    fifo: bool = True  #: no overtaking on a link
    cutoff: float = 450.0  #: m; beyond it nothing is delivered (P_out(450 m) = 1 - 1e-12)

    def __post_init__(self) -> None:
        if self.outage not in ("rayleigh", "correlated", "none"):
            raise ValueError(
                f"radio.outage must be 'rayleigh', 'correlated' or 'none', got {self.outage!r}"
            )
        v.probability("radio.extra_loss", self.extra_loss)
        v.positive("radio.cutoff", self.cutoff)
        if self.outage == "correlated" and self.fading is None:
            raise ValueError("radio.outage = 'correlated' needs radio.fading parameters")


@dataclass
class Fate:
    """Decision for one broadcast: per receiver, the cause (0 = delivered) and the
    arrival time (s; meaningful when delivered)."""

    receivers: npt.NDArray[np.int64]
    cause: npt.NDArray[np.int8]
    arrival: npt.NDArray[np.float64]

    @property
    def delivered(self) -> npt.NDArray[np.bool_]:
        return np.asarray(self.cause == K.DELIVERED)


class Radio:
    """Per-packet decisions for ``n_agents`` agents numbered 0..n_agents-1."""

    def __init__(self, params: RadioParams, seed: int, n_agents: int) -> None:
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        v.positive_int("n_agents", n_agents)
        self.params = params
        self.seed = seed
        self.n_agents = n_agents
        ch = params.channel
        self._c = ch.outage_coeff
        self._nu = ch.nu_p
        self._dcode = params.delay.code
        self._dp = params.delay.kernel_params
        self._prefix: dict[int, npt.NDArray[np.uint64]] = {}
        self._last_arrival: dict[int, npt.NDArray[np.float64]] = {}
        self._burst = BurstChain(n_agents, seed, params.burst) if params.burst else None
        self._fading = (
            FadingChain(n_agents, seed, params.fading)
            if params.outage == "correlated" and params.fading
            else None
        )
        self._all = np.arange(n_agents, dtype=np.int64)

    def _prefix_row(self, sender: int) -> npt.NDArray[np.uint64]:
        row = self._prefix.get(sender)
        if row is None:
            # state of rng.hash64 after mixing seed, sender and receiver
            with np.errstate(over="ignore"):
                z = rng._mix(rng._u64(self.seed) + rng._GOLDEN)
                z = rng._mix((z ^ rng._u64(sender)) + rng._GOLDEN)
                row = rng._mix((z ^ rng._u64(self._all)) + rng._GOLDEN)
            self._prefix[sender] = row
            self._last_arrival[sender] = np.full(self.n_agents, -math.inf)
        return row

    def decide(
        self,
        sender: int,
        seq: int,
        t_send: float,
        receivers: npt.NDArray[np.int64],
        distance: npt.NDArray[np.float64],
    ) -> Fate:
        """Fate of broadcast ``seq`` of ``sender`` sent at ``t_send`` (s) to each of
        ``receivers`` at the true ``distance`` (m) of each. Receivers must be within
        the cutoff (the caller filters, with a spatial index where n is large)."""
        p = self.params
        cause = np.zeros(receivers.shape, dtype=np.int8)
        for b in p.blackouts:
            cause[b.mask(sender, receivers, t_send) & (cause == 0)] = K.BLACKOUT
        if self._burst is not None:
            lost = self._burst.lost(sender, receivers, seq)
            cause[lost & (cause == 0)] = K.BURST
        if self._fading is not None:
            thr = self._c * distance**self._nu
            lost = self._fading.outage(sender, receivers, seq, thr)
            cause[lost & (cause == 0)] = K.OUTAGE
        arrival = np.empty(receivers.shape, dtype=np.float64)
        K.decide_broadcast(
            self._prefix_row(sender),
            receivers,
            distance,
            seq,
            t_send,
            self._c,
            self._nu,
            p.outage == "rayleigh",
            p.extra_loss,
            self._dcode,
            self._dp,
            p.fifo,
            self._last_arrival[sender],
            cause,
            arrival,
        )
        return Fate(receivers, cause, arrival)
