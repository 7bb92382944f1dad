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
from typing import Any, Literal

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
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
            raise ValueError(f"seed must be an integer in [0, 2**63), got {seed!r}")
        v.positive_int("n_agents", n_agents)
        self.params = params
        self.seed = seed
        self.n_agents = n_agents
        ch = params.channel
        self._c = ch.outage_coeff
        self._nu = ch.nu_p
        self._dcode = params.delay.code
        self._dp = params.delay.kernel_params
        self._burst = BurstChain(n_agents, seed, params.burst) if params.burst else None
        self._fading = (
            FadingChain(n_agents, seed, params.fading)
            if params.outage == "correlated" and params.fading
            else None
        )
        ids = np.arange(n_agents, dtype=np.int64)
        # state of rng.hash64 after mixing seed, sender and receiver: (n, n)
        with np.errstate(over="ignore"):
            z = rng._mix(rng._u64(seed) + rng._GOLDEN)
            z = rng._mix((z ^ rng._u64(ids)) + rng._GOLDEN)
            self._prefix = rng._mix((z[:, None] ^ rng._u64(ids)[None, :]) + rng._GOLDEN)
        self._last_arrival = np.full((n_agents, n_agents), -math.inf)
        self._stateful = bool(params.blackouts) or self._burst is not None or self._fading is not None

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
        if self._stateful:
            k = receivers.shape[0]
            self._stateful_causes(np.full(k, sender, dtype=np.int64), np.full(k, seq, dtype=np.int64),
                                  np.full(k, t_send), receivers, distance, cause)
        arrival = np.empty(receivers.shape, dtype=np.float64)
        K.decide_broadcast(
            self._prefix[sender], receivers, distance, seq, t_send,
            self._c, self._nu, p.outage == "rayleigh", p.extra_loss,
            self._dcode, self._dp, p.fifo, self._last_arrival[sender], cause, arrival,
        )
        return Fate(receivers, cause, arrival)

    def decide_pairs(
        self,
        senders: npt.NDArray[np.int64],
        seqs: npt.NDArray[np.int64],
        t_send: npt.NDArray[np.float64],
        receivers: npt.NDArray[np.int64],
        distance: npt.NDArray[np.float64],
    ) -> Fate:
        """Fates of many (packet, receiver) pairs at once; the packets of one link
        must come in sequence order (FIFO and burst state)."""
        cause = np.zeros(receivers.shape, dtype=np.int8)
        if self._stateful:
            self._stateful_causes(senders, seqs, t_send, receivers, distance, cause)
        arrival = np.empty(receivers.shape, dtype=np.float64)
        K.decide_pairs(self._prefix, senders, seqs, t_send, receivers, distance, *self._radio_args(), cause, arrival)
        return Fate(receivers, cause, arrival)

    @property
    def stateless(self) -> bool:
        """No blackouts, bursts or correlated fading: every pair's fate comes from
        :func:`radios._kernels.decide_pair` with :meth:`pair_args` alone."""
        return not self._stateful

    def pair_args(self) -> tuple[Any, float, float, bool, float, int, Any, bool, Any]:
        """The arguments of :func:`radios._kernels.decide_pair` but the pair's own:
        ``prefix``, then ``outage_c, nu_p, use_outage, p_extra, delay_code, dp, fifo,
        last_arrival``, for compiled callers that decide pairs inside their own loop."""
        return (self._prefix, *self._radio_args())

    def _radio_args(self) -> tuple[float, float, bool, float, int, Any, bool, Any]:
        """``outage_c, nu_p, use_outage, p_extra, delay_code, dp, fifo, last_arrival``:
        the radio's own arguments of the compiled per-pair decisions."""
        p = self.params
        return (self._c, self._nu, p.outage == "rayleigh", p.extra_loss, self._dcode, self._dp, p.fifo,
                self._last_arrival)

    def decide_rows(
        self,
        rows: npt.NDArray[np.float64],
        b: npt.NDArray[np.int64],
        receivers: npt.NDArray[np.int64],
        distance: npt.NDArray[np.float64],
    ) -> Fate:
        """:meth:`decide_pairs` of the pairs (beacon row ``rows[b[k]]``, ``receivers[k]``):
        the sender, seq and send time of each pair are read from its beacon row
        (columns 0, 1 and 3 of :data:`cosim.messages.FIELDS`), in one compiled pass."""
        cause = np.zeros(receivers.shape, dtype=np.int8)
        if self._stateful:
            self._stateful_causes(rows[b, 0].astype(np.int64), rows[b, 1].astype(np.int64), rows[b, 3],
                                  receivers, distance, cause)
        arrival = np.empty(receivers.shape, dtype=np.float64)
        K.decide_rows(self._prefix, rows, b, receivers, distance, *self._radio_args(), cause, arrival)
        return Fate(receivers, cause, arrival)

    def _stateful_causes(self, senders: npt.NDArray[np.int64], seqs: npt.NDArray[np.int64],
                         t_send: npt.NDArray[np.float64], receivers: npt.NDArray[np.int64],
                         distance: npt.NDArray[np.float64], cause: npt.NDArray[np.int8]) -> None:
        """Blackouts, bursts and correlated fading, one broadcast at a time (in order)."""
        keys = np.stack([senders, seqs])
        _, start = np.unique(keys, axis=1, return_index=True)
        for b0 in np.sort(start):
            s, q, t = int(senders[b0]), int(seqs[b0]), float(t_send[b0])
            m = np.flatnonzero((senders == s) & (seqs == q))
            rec = receivers[m]
            c = np.zeros(m.size, dtype=np.int8)
            for b in self.params.blackouts:
                c[b.mask(s, rec, t) & (c == 0)] = K.BLACKOUT
            if self._burst is not None:
                c[self._burst.lost(s, rec, q) & (c == 0)] = K.BURST
            if self._fading is not None:
                thr = self._c * distance[m] ** self._nu
                c[self._fading.outage(s, rec, q, thr) & (c == 0)] = K.OUTAGE
            cause[m] = c
