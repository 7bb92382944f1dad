"""The emulated radio: the fate (lost or delivered, and when) of each packet.

:class:`Radio` decides one broadcast to many receivers per call. Every draw is
keyed by ``(seed, sender, receiver, seq, stream)`` (:mod:`radios.rng`), so the
result does not depend on who evaluates it, in which process, or in which
order, with one exception that is inherent: on a FIFO link a packet may be held
back behind the previous delivered packet of the same link, so a link's packets
must be decided in sequence order (which every sender and receiver does).

Loss causes, checked in this order (the first that applies is reported):
``blackout``, ``burst`` (Gilbert-Elliott), ``outage`` (Rayleigh block fading at
the true distance, independent per packet, or Clarke correlated fading,
:mod:`radios.fading`), ``extra`` (independent loss). Beyond ``cutoff`` (m) nothing
is delivered and the packet is not counted as sent to that receiver. All of them
are decided in one compiled pass (:func:`radios.kernels.decide_link`), but the
"gauss-markov" fading kept for comparison.

Shadowing (:mod:`radios.shadowing`) enters as a per-pair ``shadow_db`` (dB) that
moves the pair's outage curve: the decision is made at the effective distance
``r 10^(-S/(10 nu_p))``, i.e. with SNR(r)·10^(S/10). Without it nothing changes.

Received SNR (:meth:`Radio.received_snr_db`, :class:`SnrReport`): the SNR a
delivered packet was received with, ``SNR(r) |h|^2`` with ``|h|^2 = -ln(1 - u)``
from the same draw ``u`` as its outage decision (Clarke fading: the link's gain at
the packet's send time), so that the packet is lost iff ``SNR(r) |h|^2 < 2^delta -
1`` (the decision itself is unchanged).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from radios import _kernels as K
from radios import _loss_kernel as LK
from radios import _validate as v
from radios import rng
from radios.channel import ChannelParams
from radios.delay import DelayModel
from radios.fading import NO_FADING, FadingField
from radios.loss import Blackout, CorrelatedFading, FadingChain, GilbertElliott, burst_state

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


@dataclass(frozen=True)
class SnrReport:
    """How a radio reports the SNR of a received packet: in steps of ``step_db``
    (dB), clipped to ``[min_db, max_db]`` (dB), as 802.11 drivers and 802.15.4
    transceivers report received signal strength in whole dB.

    SNR rather than RSSI in dBm: the channel model is parameterised by the SNR at a
    reference distance (``channel.snr0``) and has no transmit power or noise floor
    of its own; an RSSI would need both, and only add a constant."""

    step_db: float = 1.0  #: quantisation step, dB
    min_db: float = 0.0  #: smallest reported value, dB
    max_db: float = 70.0  #: largest reported value, dB

    def __post_init__(self) -> None:
        v.positive("snr_report.step_db", self.step_db)
        v.finite("snr_report.min_db", self.min_db)
        v.finite("snr_report.max_db", self.max_db)
        if self.max_db < self.min_db:
            raise ValueError(
                f"snr_report.max_db must be >= min_db, got {self.max_db!r} < {self.min_db!r}"
            )

    def quantise(self, snr_db: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Reported values (dB): the nearest step, clipped to the range."""
        q = np.round(np.asarray(snr_db, dtype=np.float64) / self.step_db) * self.step_db
        return np.asarray(np.clip(q, self.min_db, self.max_db), dtype=np.float64)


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
        fading = params.fading if params.outage == "correlated" else None
        # the "gauss-markov" chain is decided in numpy, between the compiled causes
        self._chain = FadingChain(n_agents, seed, fading) if fading and fading.model == "gauss-markov" else None
        self._field = (FadingField(fading.doppler_hz, fading.terms, seed, n_agents)
                       if fading and fading.model == "clarke" else None)
        # (n, n): rng.hash64 after seed, sender, receiver
        self._prefix = self._field.prefix if self._field is not None else rng.prefix_table(seed, n_agents)
        self._last_arrival = np.full((n_agents, n_agents), -math.inf)
        memory = bool(params.blackouts) or params.burst is not None or self._field is not None
        blackouts = np.array([b.row() for b in params.blackouts], dtype=np.float64).reshape(-1, 4)
        fd = self._field.kernel_args if self._field is not None else NO_FADING
        #: ``mem`` of the compiled decisions (radios._loss_kernel.memory_cause); None: no memory
        self._mem = (blackouts, burst_state(params.burst, n_agents), fd) if memory else None
        self._stateful = memory or self._chain is not None
        self._snr_args = (fd, self._field is not None, 10.0 * math.log10(ch.snr0), ch.r0, ch.nu_p,
                          params.outage == "rayleigh")
        self._link_args = (self._prefix, *self._radio_args(), self._mem)  # its arrays change in place only

    def decide(
        self,
        sender: int,
        seq: int,
        t_send: float,
        receivers: npt.NDArray[np.int64],
        distance: npt.NDArray[np.float64],
        shadow_db: npt.NDArray[np.float64] | None = None,
    ) -> Fate:
        """Fate of broadcast ``seq`` of ``sender`` sent at ``t_send`` (s) to each of
        ``receivers`` at the true ``distance`` (m) of each, with the shadowing
        ``shadow_db`` (dB) of each link if given. Receivers must be within the cutoff
        (the caller filters, with a spatial index where n is large)."""
        distance = self._shadowed(distance, shadow_db)
        cause = np.zeros(receivers.shape, dtype=np.int8)
        mem = self._mem
        if self._chain is not None:
            k = receivers.shape[0]
            mem = self._chain_causes(self._chain, np.full(k, sender, dtype=np.int64), np.full(k, seq, dtype=np.int64),
                                     np.full(k, t_send), receivers, distance, cause)
        arrival = np.empty(receivers.shape, dtype=np.float64)
        p = self.params
        K.decide_broadcast(
            self._prefix, sender, receivers, distance, seq, t_send,
            self._c, self._nu, p.outage == "rayleigh", p.extra_loss,
            self._dcode, self._dp, p.fifo, self._last_arrival, mem, cause, arrival,
        )
        return Fate(receivers, cause, arrival)

    def decide_pairs(
        self,
        senders: npt.NDArray[np.int64],
        seqs: npt.NDArray[np.int64],
        t_send: npt.NDArray[np.float64],
        receivers: npt.NDArray[np.int64],
        distance: npt.NDArray[np.float64],
        shadow_db: npt.NDArray[np.float64] | None = None,
    ) -> Fate:
        """Fates of many (packet, receiver) pairs at once; the packets of one link
        must come in sequence order (FIFO state). ``shadow_db``: as in
        :meth:`decide`."""
        distance = self._shadowed(distance, shadow_db)
        cause = np.zeros(receivers.shape, dtype=np.int8)
        mem = self._mem
        if self._chain is not None:
            mem = self._chain_causes(self._chain, senders, seqs, t_send, receivers, distance, cause)
        arrival = np.empty(receivers.shape, dtype=np.float64)
        K.decide_pairs(self._prefix, senders, seqs, t_send, receivers, distance, *self._radio_args(), mem,
                       cause, arrival)
        return Fate(receivers, cause, arrival)

    def _shadowed(self, distance: npt.NDArray[np.float64],
                  shadow_db: npt.NDArray[np.float64] | None) -> npt.NDArray[np.float64]:
        """The distance at which the outage is decided: ``r 10^(-S/(10 nu_p))``."""
        if shadow_db is None:
            return distance
        return np.asarray(distance * 10.0 ** (-np.asarray(shadow_db) / (10.0 * self._nu)),
                          dtype=np.float64)

    def received_snr_db(
        self,
        senders: npt.NDArray[np.int64],
        seqs: npt.NDArray[np.int64],
        receivers: npt.NDArray[np.int64],
        distance: npt.NDArray[np.float64],
        shadow_db: npt.NDArray[np.float64] | None = None,
        *,
        t_send: npt.NDArray[np.float64] | None = None,
    ) -> npt.NDArray[np.float64]:
        """SNR (dB, unquantised) each (packet, receiver) pair is received with:
        ``SNR(r) 10^(S/10) |h|^2``, ``SNR(r) = snr0 (r0/r)^nu_p``, with |h|^2 from the
        pair's own outage draw (Rayleigh: ``-ln(1 - u)``; Clarke fading: the link's
        gain at the send time ``t_send`` (s), which it needs; "gauss-markov": the
        chain's gain, asked after :meth:`decide`; no outage model: 1). A packet is
        lost to outage iff this is below ``10 log10(2^delta - 1)``."""
        d = np.ascontiguousarray(self._shadowed(np.asarray(distance, dtype=np.float64), shadow_db))
        snd = np.ascontiguousarray(senders, dtype=np.int64)
        sq = np.ascontiguousarray(seqs, dtype=np.int64)
        rx = np.ascontiguousarray(receivers, dtype=np.int64)
        out = np.empty(rx.shape, dtype=np.float64)
        if self._field is not None and t_send is None:
            raise ValueError("received_snr_db needs t_send (s) under correlated fading: "
                             "the gain is the link's at the packet's send time")
        t = np.ascontiguousarray(np.broadcast_to(np.asarray(0.0 if t_send is None else t_send, dtype=np.float64),
                                                 rx.shape))
        fd, faded, snr0_db, r0, nu_p, use_outage = self.snr_args()
        K.snr_pairs(self._prefix, fd, faded, snd, sq, rx, t, d, snr0_db, r0, nu_p, use_outage, out)
        if self._field is not None:
            return out
        if self._chain is not None:
            for k in range(rx.shape[0]):
                h = self._chain.state_at(int(snd[k]), rx[k : k + 1], int(sq[k]))
                out[k] += 10.0 * math.log10(float(np.abs(h[0]) ** 2))
        return out

    @property
    def stateless(self) -> bool:
        """No blackouts, bursts or correlated fading: every pair's fate comes from
        :func:`radios.kernels.decide_pair` with :meth:`pair_args` alone."""
        return not self._stateful

    @property
    def one_pass(self) -> bool:
        """Every pair's fate comes from :func:`radios.kernels.decide_link` with
        :meth:`link_args` alone, in any compiled loop (all models but the
        "gauss-markov" fading)."""
        return self._chain is None

    def pair_args(self) -> tuple[Any, float, float, bool, float, int, Any, bool, Any]:
        """The arguments of :func:`radios.kernels.decide_pair` but the pair's own:
        ``prefix``, then ``outage_c, nu_p, use_outage, p_extra, delay_code, dp, fifo,
        last_arrival``, for compiled callers that decide pairs inside their own loop
        (a :attr:`stateless` radio)."""
        return (self._prefix, *self._radio_args())

    def snr_args(self) -> tuple[Any, bool, float, float, float, bool]:
        """The arguments of :func:`radios.kernels.snr_link` but the pair's own and the
        prefix: ``fd, faded, snr0_db, r0, nu_p, use_outage`` (the "gauss-markov" chain's
        gain is not in it: :meth:`received_snr_db` adds it)."""
        return self._snr_args

    def link_args(self) -> tuple[Any, float, float, bool, float, int, Any, bool, Any, Any]:
        """The arguments of :func:`radios.kernels.decide_link` but the pair's own:
        :meth:`pair_args`, then ``mem``, the state of the loss models with memory
        (updated in place; None if there are none), for compiled callers that
        decide pairs inside their own loop (a :attr:`one_pass` radio)."""
        return self._link_args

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
        (its columns 0, 1 and 3), in one compiled pass."""
        cause = np.zeros(receivers.shape, dtype=np.int8)
        mem = self._mem
        if self._chain is not None:
            mem = self._chain_causes(self._chain, rows[b, 0].astype(np.int64), rows[b, 1].astype(np.int64), rows[b, 3],
                                     receivers, distance, cause)
        arrival = np.empty(receivers.shape, dtype=np.float64)
        K.decide_rows(self._prefix, rows, b, receivers, distance, *self._radio_args(), mem, cause, arrival)
        return Fate(receivers, cause, arrival)

    def _chain_causes(self, chain: FadingChain, senders: npt.NDArray[np.int64], seqs: npt.NDArray[np.int64],
                      t_send: npt.NDArray[np.float64], receivers: npt.NDArray[np.int64],
                      distance: npt.NDArray[np.float64], cause: npt.NDArray[np.int8]) -> Any:
        """Blackouts and bursts (compiled), then the "gauss-markov" fading where
        neither applies, one broadcast at a time (in order), into ``cause``; returns
        the ``mem`` for the rest of the decision (None: they are decided)."""
        if self._mem is not None:
            LK.memory_causes(self._prefix, senders, seqs, t_send, receivers, distance, self._c, self._nu,
                            self._mem, cause)
        keys = np.stack([senders, seqs])
        _, start = np.unique(keys, axis=1, return_index=True)
        for b0 in np.sort(start):
            s, q = int(senders[b0]), int(seqs[b0])
            m = np.flatnonzero((senders == s) & (seqs == q))
            thr = self._c * distance[m] ** self._nu
            hit = chain.outage(s, receivers[m], q, thr) & (cause[m] == 0)
            cause[m[hit]] = K.OUTAGE
        return None
