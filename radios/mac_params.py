"""The parameters and data of the MAC models (:mod:`radios.mac`): what a station
receives (:class:`Reception`), the three MACs' parameters (:class:`Ideal`, :class:`Csma`,
:class:`Tdma`), the frames a MAC finalises (:class:`Transmissions`) and their outcome at
receivers (:class:`Outcome`), and Bianchi's saturation model of the CSMA one
(:func:`bianchi`). Times in s, distances in m."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from radios import _validate as v
from radios.airtime import (
    BEACON_BYTES,
    DOT11G,
    DOT154,
    ERP_LONG_SLOT,
    ERP_SHORT_SLOT,
    OFDM_10MHZ,
    Phy,
)
from radios.propagation import Propagation
from radios.shadowing import Shadowing

#: outcome of a (frame, receiver) pair, by code
MAC_CAUSES = ("delivered", "collided", "half_duplex", "queue_dropped", "outage")
DELIVERED, COLLIDED, HALF_DUPLEX, QUEUE_DROPPED, OUTAGE = range(5)

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


def _ns(t: float | FloatArray) -> npt.NDArray[np.int64]:
    """Seconds to integer nanoseconds (the MAC's clock)."""
    return np.asarray(np.round(np.asarray(t, dtype=np.float64) * 1e9), dtype=np.int64)


@dataclass(frozen=True)
class Sinr:
    """Reception by SINR, as ns-3 (3.44) receives a frame (``PhyEntity``,
    ``ThresholdPreambleDetectionModel``, ``SimpleFrameCaptureModel``, ``InterferenceHelper``).

    Powers are ``propagation``'s mean received power times |h|^2 (the pair's outage
    draw, when :attr:`Reception.fading`) times the shadowing ``10^(S/10)``; the noise is
    ``propagation.noise_floor_dbm``; the interference at an instant is the sum of the
    powers of every transmission on the air then (no range cut). For a frame f at a
    receiver, in this order:

    1. *Locked onto an earlier frame*: a transmission g begun ``detect_window_s`` or more
       before f and detected (below) holds the receiver: f is lost, unless
       ``frame_capture_db`` is set, f begins within ``capture_window_s`` of g's
       detection and is that much stronger than g (ns-3's ``SimpleFrameCaptureModel``:
       margin 5 dB, window 16 us; ns-3 has no frame capture model by default).
    2. *The strongest preamble*: of the transmissions beginning within
       ``detect_window_s`` of each other the receiver keeps the strongest (ns-3's
       ``EndPreambleDetectionPeriod``): f is lost if another is stronger.
    3. *Preamble detection*: at the end of the detection window f's power must reach
       ``rssi_min_dbm`` and its SINR ``detect_db`` (ns-3: -82 dBm, 4 dB); else it is lost
       (``outage`` when nothing else is on the air, ``collided`` otherwise).
    4. *Frame capture* by a later, stronger frame (1. with the roles swapped), if on.
    5. *Decoding*: the worst SINR over the frame (the largest summed interference at
       any instant of it) must reach ``decode_db`` (a threshold, not ns-3's error-rate
       model; radios/MAC.md says why).
    """

    propagation: Propagation = field(default_factory=Propagation)
    detect_db: float = 4.0  #: SNR threshold of preamble detection, dB
    rssi_min_dbm: float = -82.0  #: weakest preamble detected, dBm
    decode_db: float = 4.0  #: SINR threshold of decoding, dB
    detect_window_s: float = 4e-6  #: preamble detection period, s
    frame_capture_db: float | None = None  #: margin of frame capture, dB (None: none, as ns-3's default)
    capture_window_s: float = 16e-6  #: frame capture window after a detection, s

    def __post_init__(self) -> None:
        if not isinstance(self.propagation, Propagation):
            raise ValueError(f"sinr.propagation must be a Propagation, got {self.propagation!r}")
        v.finite("sinr.detect_db", self.detect_db)
        v.finite("sinr.rssi_min_dbm", self.rssi_min_dbm)
        v.finite("sinr.decode_db", self.decode_db)
        v.positive("sinr.detect_window_s", self.detect_window_s)
        if self.frame_capture_db is not None:
            v.finite("sinr.frame_capture_db", self.frame_capture_db)
        v.non_negative("sinr.capture_window_s", self.capture_window_s)

    @property
    def detect_range_m(self) -> float:
        """Where the mean received power falls to ``rssi_min_dbm``, m (51.5 m with ns-3's defaults)."""
        return self.propagation.range_m(self.rssi_min_dbm)

    def kernel_params(self) -> FloatArray:
        """The parameters of :func:`radios._rx_kernel.receive_sinr`, linear (mW at the reference
        distance, m, the exponent, noise mW, weakest preamble mW, detection, decoding and
        capture ratios (inf: no capture), windows in s)."""
        pr = self.propagation
        cap = math.inf if self.frame_capture_db is None else 10.0 ** (self.frame_capture_db / 10.0)
        return np.array([10.0 ** (pr.ref_power_dbm / 10.0), pr.ref_distance_m, pr.exponent,
                         10.0 ** (pr.noise_floor_dbm / 10.0), 10.0 ** (self.rssi_min_dbm / 10.0),
                         10.0 ** (self.detect_db / 10.0), 10.0 ** (self.decode_db / 10.0), cap,
                         self.detect_window_s, self.capture_window_s], dtype=np.float64)


@dataclass(frozen=True)
class Reception:
    """When overlapping transmissions destroy a frame at a receiver.

    A transmission whose sender is within ``interference_range`` (m) of the receiver
    and that overlaps the frame in time interferes; a frame with any interferer is
    lost (``collided``) unless ``capture_db`` is set and its SIR is at least that
    (dB): SIR = P_f / sum P_g, each ``P = d^-nu_p |h|^2 10^(S/10)`` with |h|^2 from
    the pair's own outage draw (the Rayleigh fade that decides its outage, when
    ``fading``) and S the shadowing. ``interference_range = inf`` with a capture
    threshold is the pure SIR model. A receiver that transmits during the frame
    cannot receive it (``half_duplex``).

    With ``sinr`` (a :class:`Sinr`) the frame is received by SINR instead, against the
    noise and the interference of every overlapping transmission summed, with ns-3's
    preamble detection and capture; ``interference_range`` and ``capture_db`` are not
    used. None (the default) is the model above, the paper's outage deciding noise.
    """

    interference_range: float = 300.0  #: m
    capture_db: float | None = None  #: SIR threshold of capture, dB (None: no capture)
    fading: bool = True  #: |h|^2 from the outage draws (radio.outage = "rayleigh")
    shadowing: Shadowing | None = None
    sinr: Sinr | None = None  #: reception by SINR (None: the outage model)

    def __post_init__(self) -> None:
        if not (isinstance(self.interference_range, int | float)
                and self.interference_range == math.inf):
            v.positive("reception.interference_range", self.interference_range)
        if self.capture_db is not None:
            v.finite("reception.capture_db", self.capture_db)
        if self.sinr is not None and not isinstance(self.sinr, Sinr):
            raise ValueError(f"reception.sinr must be a Sinr or None, got {self.sinr!r}")


@dataclass(frozen=True)
class Ideal:
    """No MAC: every frame goes out at its offer time, with no airtime (today's radio)."""


#: how a frozen backoff counter resumes (:class:`Csma`)
FREEZES = ("bianchi", "standard")


@dataclass(frozen=True)
class Csma:
    """802.11 DCF for broadcast frames (no ACK, no retry, no exponential backoff).

    A station with a frame senses the medium: once it has been idle for DIFS after
    the frame reached the head of its queue, a backoff of ``cw + 1`` equally likely
    slot counts (0..cw) counts down one per idle slot; while a transmission is sensed
    (its sender within ``sensing_range``, m) the counter is frozen, and when the
    medium clears it resumes after DIFS. It transmits when the counter reaches 0;
    a station whose backoff ends within one slot of another's start cannot sense it
    (the slot time is defined as the time to detect a transmission begun at the
    previous slot boundary) and transmits too. As in Bianchi's model (JSAC 2000) a
    counter frozen while counting (past its DIFS, with slots left) is decremented once
    for the busy period: the virtual slot of a transmission counts like an idle one,
    so that the station resumes at ``end + DIFS + (counter - 1) slot``. Each agent has a FIFO of
    ``queue_len`` frames (the one on the air included); a frame offered to a full one
    is dropped (``queue_dropped``).

    Options of the standard's behaviour (off by default: the model above; the profiles of
    :data:`PROFILES` named after a standard turn them on):

    * ``freeze = "standard"``: a frozen counter keeps only the whole idle slots counted
      down (IEEE Std 802.11-2016, 10.3.4.3; ns-3's ``ChannelAccessManager::UpdateBackoff``):
      no slot for the busy period, the station resumes at ``end + DIFS + counter slot``.
    * ``eifs = True``: a station that locked onto a frame (the first it sensed on an idle
      medium, not sending itself) which another transmission then overlapped, beginning
      later, has received it in error: when the medium clears it waits EIFS (``phy.eifs``:
      SIFS + EstimatedAckTxTime + DIFS) instead of DIFS. Frames starting at the same
      instant leave no error (the capture of :class:`Reception` decides them).
    * ``idle_access = True``: the DCF's basic access (802.11-2016, 10.3.4.2; ns-3's
      ``ChannelAccessManager::NeedBackoffUponAccess``). After each transmission a backoff
      is drawn even when no frame waits (keyed (seed, sender, 1, seq, BACKOFF)) and counts
      down as any other; a frame reaching an empty queue takes it over while it is still
      counting or frozen, and when it is over (or never began) and the medium is idle, the
      frame is sent once the medium has been idle for DIFS after its offer, with no backoff;
      on a busy medium it draws its own.
    """

    phy: Phy = DOT11G
    payload_bytes: int = BEACON_BYTES
    airtime_s: float | None = None  #: s; None: the phy's airtime of payload_bytes
    cw: int | None = None  #: contention window, slots; None: phy.cw_min
    sensing_range: float = 300.0  #: m (inf: every station senses every other)
    queue_len: int = 8  #: frames
    reception: Reception = field(default_factory=Reception)
    freeze: str = "bianchi"  #: "bianchi" (a slot for the busy period) or "standard"
    eifs: bool = False  #: EIFS after a frame received in error (needs phy.ack_time > 0)
    idle_access: bool = False  #: no backoff for a frame finding the medium idle (and a post-backoff)

    def __post_init__(self) -> None:
        if self.airtime_s is not None:
            v.positive("csma.airtime_s", self.airtime_s)
        else:
            self.phy.airtime(self.payload_bytes)
        if self.cw is not None:
            v.positive_int("csma.cw", self.cw)
        if self.freeze not in FREEZES:
            raise ValueError(f"csma.freeze must be one of {FREEZES}, got {self.freeze!r}")
        for name in ("eifs", "idle_access"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"csma.{name} must be true or false, got {getattr(self, name)!r}")
        if self.eifs and not self.phy.ack_time > 0:
            raise ValueError(f"csma.eifs needs a phy with an ack_time, {self.phy.name!r} has none")
        if self.sensing_range != math.inf:
            v.positive("csma.sensing_range", self.sensing_range)
        v.positive_int("csma.queue_len", self.queue_len)

    @property
    def airtime(self) -> float:
        """Duration of one frame on the air, s."""
        return self.airtime_s if self.airtime_s is not None else self.phy.airtime(self.payload_bytes)

    @property
    def window(self) -> int:
        """The contention window CW: backoffs are uniform over 0..CW slots."""
        return self.cw if self.cw is not None else self.phy.cw_min


@dataclass(frozen=True)
class Tdma:
    """A superframe of fixed slots (WirelessHART: 10 ms, IEC 62591; the frame starts
    ``tx_offset_s`` into its slot, TsTxOffset = 2.12 ms). Slot ``k`` of superframe
    ``m`` starts at ``(m n_slots + k) slot_s``. ``schedule[k]`` lists the agents that
    may send in slot ``k``; by default (None) a superframe of ``n_slots`` (default:
    one per agent) slots, agent ``i`` in slot ``i mod n_slots`` (round robin). Each
    agent sends at most one frame per slot of its own, the head of its FIFO of
    ``queue_len`` frames; a frame offered at ``t`` can use a slot starting at or
    after ``t``. Agents sharing a slot transmit at the same time: at a receiver within
    interference range of both, both are lost (unless one captures).
    """

    phy: Phy = DOT154
    payload_bytes: int = BEACON_BYTES
    airtime_s: float | None = None  #: s; None: the phy's airtime of payload_bytes
    slot_s: float = 0.010  #: s
    tx_offset_s: float = 0.00212  #: s from the slot start to the frame start
    n_slots: int | None = None  #: slots per superframe (None: len(schedule) or n_agents)
    schedule: tuple[tuple[int, ...], ...] | None = None  #: agents of each slot
    queue_len: int = 8  #: frames
    reception: Reception = field(default_factory=Reception)

    def __post_init__(self) -> None:
        if self.airtime_s is not None:
            v.positive("tdma.airtime_s", self.airtime_s)
        else:
            self.phy.airtime(self.payload_bytes)
        v.positive("tdma.slot_s", self.slot_s)
        v.non_negative("tdma.tx_offset_s", self.tx_offset_s)
        if self.tx_offset_s + self.airtime > self.slot_s:
            raise ValueError(
                f"tdma.slot_s {self.slot_s!r} is shorter than tx_offset_s + airtime = "
                f"{self.tx_offset_s + self.airtime:g} s"
            )
        if self.n_slots is not None:
            v.positive_int("tdma.n_slots", self.n_slots)
        v.positive_int("tdma.queue_len", self.queue_len)
        if self.schedule is not None:
            if not self.schedule:
                raise ValueError(f"tdma.schedule must list at least one slot, got {self.schedule!r}")
            if self.n_slots is not None and self.n_slots != len(self.schedule):
                raise ValueError(f"tdma.n_slots {self.n_slots!r} differs from the schedule's "
                                 f"{len(self.schedule)} slots")

    @property
    def airtime(self) -> float:
        """Duration of one frame on the air, s."""
        return self.airtime_s if self.airtime_s is not None else self.phy.airtime(self.payload_bytes)

    def slots(self, n_agents: int) -> list[list[int]]:
        """The slots of each agent in the superframe (checked against ``n_agents``)."""
        v.positive_int("n_agents", n_agents)
        if self.schedule is None:
            n_slots = self.n_slots or n_agents
            return [[i % n_slots] for i in range(n_agents)]
        own: list[list[int]] = [[] for _ in range(n_agents)]
        for k, agents in enumerate(self.schedule):
            for a in agents:
                if isinstance(a, bool) or not isinstance(a, int) or not 0 <= a < n_agents:
                    raise ValueError(f"tdma.schedule slot {k} names agent {a!r}, but the agents "
                                     f"are 0..{n_agents - 1}")
                if k not in own[a]:
                    own[a].append(k)
        for a, ks in enumerate(own):
            if not ks:
                raise ValueError(f"tdma.schedule gives agent {a} no slot")
        return own

    def superframe_slots(self, n_agents: int) -> int:
        """Slots per superframe."""
        if self.schedule is not None:
            return len(self.schedule)
        return self.n_slots or n_agents


MacParams = Ideal | Csma | Tdma

#: The CSMA profiles by name. ``bianchi``: the model as it has always been (802.11g
#: timings with the 9 us slot and SIFS 16 us, Bianchi's virtual slot, no EIFS; its fixed
#: window is that of Bianchi's closed form, :func:`bianchi`). The others are named after
#: the standard, with the timings ns-3 (3.44) gives it (:mod:`radios.airtime`), the
#: standard's backoff freezing, EIFS and basic access on an idle medium: ``802.11g-adhoc`` (ERP, the long slot of 20 us, as
#: every ns-3 ad hoc network has), ``802.11g`` (ERP with the short slot), ``802.11p``
#: (OFDM, 10 MHz). Sensing range and reception are :class:`Csma`'s defaults: change them
#: with :func:`profile`.
PROFILES: dict[str, Csma] = {
    "bianchi": Csma(),
    "802.11g-adhoc": Csma(phy=ERP_LONG_SLOT, freeze="standard", eifs=True, idle_access=True),
    "802.11g": Csma(phy=ERP_SHORT_SLOT, freeze="standard", eifs=True, idle_access=True),
    "802.11p": Csma(phy=OFDM_10MHZ, freeze="standard", eifs=True, idle_access=True),
}


def profile(name: str, **changes: object) -> Csma:
    """The :data:`PROFILES` entry ``name`` with ``changes`` (fields of :class:`Csma`)."""
    try:
        base = PROFILES[name]
    except KeyError:
        raise ValueError(f"unknown csma profile {name!r}; known: {sorted(PROFILES)}") from None
    return dataclasses.replace(base, **changes)  # type: ignore[arg-type]


@dataclass(frozen=True)
class Transmissions:
    """Frames finalised by :meth:`Mac.advance`, in the order they became final.

    Per frame: ``sender``, ``seq``, ``t_offer`` (s), the sender's position ``x``, ``y``
    (m) at offer time, ``start`` and ``end`` of its transmission (s; NaN if
    ``dropped`` from a full queue). Its overlapping transmissions (every one, wherever
    its sender; :meth:`Mac.receive` keeps those within interference range) are
    ``ov_*[ov_ptr[k]:ov_ptr[k + 1]]``: sender, seq, position at offer time and the start
    of its transmission (s).
    """

    sender: IntArray
    seq: IntArray
    t_offer: FloatArray
    x: FloatArray
    y: FloatArray
    start: FloatArray
    end: FloatArray
    dropped: npt.NDArray[np.bool_]
    ov_ptr: IntArray
    ov_sender: IntArray
    ov_seq: IntArray
    ov_x: FloatArray
    ov_y: FloatArray
    ov_start: FloatArray

    def __len__(self) -> int:
        return int(self.sender.shape[0])

    @property
    def delay(self) -> FloatArray:
        """Offer to end of transmission, s (NaN if dropped)."""
        return np.asarray(self.end - self.t_offer, dtype=np.float64)

    @property
    def collided_anywhere(self) -> npt.NDArray[np.bool_]:
        """The frame overlaps another transmission (lost wherever both are heard)."""
        return np.asarray(np.diff(self.ov_ptr) > 0)

    @staticmethod
    def concat(parts: list[Transmissions]) -> Transmissions:
        """One :class:`Transmissions` of several, in order."""
        if not parts:
            return _empty()
        ptr = [np.zeros(1, dtype=np.int64)]
        base = 0
        for p in parts:
            ptr.append(p.ov_ptr[1:] + base)
            base += int(p.ov_ptr[-1])
        cat = {name: np.concatenate([getattr(p, name) for p in parts])
               for name in ("sender", "seq", "t_offer", "x", "y", "start", "end", "dropped",
                            "ov_sender", "ov_seq", "ov_x", "ov_y", "ov_start")}
        return Transmissions(ov_ptr=np.concatenate(ptr), **cat)


def _empty() -> Transmissions:
    i = np.zeros(0, dtype=np.int64)
    f = np.zeros(0, dtype=np.float64)
    return Transmissions(i, i, f, f, f, f, f, np.zeros(0, dtype=np.bool_), np.zeros(1, dtype=np.int64),
                         i, i, f, f, f)


@dataclass
class Outcome:
    """Outcome of (frame, receiver) pairs: ``cause`` (index into :data:`MAC_CAUSES`)
    and the SIR (dB; inf without interferer, NaN when not received at all; with
    :class:`Sinr`, the worst SINR over the frame)."""

    cause: npt.NDArray[np.int8]
    sir_db: FloatArray

    @property
    def delivered(self) -> npt.NDArray[np.bool_]:
        return np.asarray(self.cause == DELIVERED)




def bianchi(params: Csma, n: int, payload_bytes: int | None = None) -> tuple[float, float, float]:
    """Bianchi's saturation model (IEEE JSAC 18(3), 2000) for ``n`` stations all in
    range, broadcast case: a fixed window of W = cw + 1 values (no exponential backoff,
    m = 0) gives tau = 2 / (W + 1) and p = 1 - (1 - tau)^(n - 1); the normalised
    throughput (his eq. 13) is

        S = P_s P_tr E[P] / ((1 - P_tr) sigma + P_tr P_s T_s + P_tr (1 - P_s) T_c)

    with P_tr = 1 - (1 - tau)^n, P_s = n tau (1 - tau)^(n - 1) / P_tr and, without
    ACK, T_s = T_c = airtime + DIFS; E[P] is the payload's time at the PHY rate.
    Returns (tau, p, S)."""
    v.positive_int("n", n)
    w = params.window + 1
    tau = 2.0 / (w + 1.0)
    p = 1.0 - (1.0 - tau) ** (n - 1)
    p_tr = 1.0 - (1.0 - tau) ** n
    p_s = n * tau * (1.0 - tau) ** (n - 1) / p_tr
    t_s = t_c = params.airtime + params.phy.difs
    e_p = 8.0 * (params.payload_bytes if payload_bytes is None else payload_bytes) / params.phy.rate
    s = p_s * p_tr * e_p / ((1.0 - p_tr) * params.phy.slot + p_tr * p_s * t_s + p_tr * (1.0 - p_s) * t_c)
    return tau, p, s
