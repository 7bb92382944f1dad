"""Medium access in the co-simulation: the team's MAC (:mod:`radios.mac`, ``csma`` or
``tdma``) between the beacons and the radio (``radio.mac``; see cosim/docs/radio.md).

Every process that decides fates runs the MAC of the whole team (it holds every
beacon of every window), so that every process finalises the same frames; it then
decides, for the receivers it hosts, what the MAC delivered. At each call of
:meth:`cosim.net.medium.Medium.deliver`, with the beacons sent in ticks ``[start, end)``
(:meth:`Access.step`, :meth:`Access.receive`, then the radio):

1. each beacon is offered to the MAC at its send time ``tick * dt`` (with
   ``radio.mac.send_jitter_us``, that much later at most: a draw keyed (seed, origin, 0,
   seq, SEND_JITTER), so that beacons need not sit on the tick grid), from the agent
   that really sent it (its origin), with its sequence number and true position;
2. the MAC is advanced to ``end * dt``; the frames that became final (csma: once its
   transmission has ended; tdma: once its slot has begun; a frame dropped from a full
   queue: at its offer) are taken;
3. each frame reaches the hosted receivers within ``radio.cutoff`` of the sender's
   position at its offer, the receivers where they were at the last tick before the
   frame became final; there the MAC decides ``collided`` and ``half_duplex``
   (``queue_dropped`` for a dropped frame) and the receivers drop a frame whose MAC
   delay (offer to end of transmission) exceeded ``radio.mac.lifetime_ms``
   (``expired``);
4. the radio decides the rest as without a MAC (outage at the true distance, with
   shadowing; extra loss, bursts, blackouts), its delay model counted from the end of
   the transmission; the pair is first visible at
   ``max(send tick + 1, ceil(arrival / dt), end)``.

The draws are keyed as everywhere (backoffs by (seed, origin, 0, seq)), and the MAC's
result depends only on the frames: the same seed gives the same result in process,
over zenoh and in every deployment layout whose window is at most
:meth:`Access.lookahead_ticks`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.model.beacon import WIDTH
from cosim.net import _access_kernel as AK
from radios.channel import ChannelParams
from radios.mac import (
    COLLIDED,
    DELIVERED,
    HALF_DUPLEX,
    OUTAGE,
    QUEUE_DROPPED,
    Csma,
    CsmaMac,
    Tdma,
    Transmissions,
    make_mac,
)
from radios.ticks import first_tick_py, ticks_in_py

Ints = npt.NDArray[np.int64]
Rows = npt.NDArray[np.float64]

#: the losses a MAC adds to ``packets.lost_by_cause`` (only when one is configured)
MAC_LOSSES = ("collided", "half_duplex", "queue_dropped", "expired")
#: the MAC's outcome codes by the name they are counted under (``outage``: below the noise, radio.reception = "sinr")
_MAC_CODE_NAME = {COLLIDED: "collided", HALF_DUPLEX: "half_duplex", QUEUE_DROPPED: "queue_dropped", OUTAGE: "outage"}


def worst_delay(params: Csma | Tdma, n_agents: int) -> float:
    """The longest a frame can take from its offer to the end of its transmission, s,
    with every agent within sensing range of every other (csma) or always (tdma).

    * csma: a frame at the head of its queue waits for the medium to clear (at most
      airtime + slot), then DIFS, once more if a transmission began during it, then
      at most CW virtual slots, each an idle slot or a busy period (at most airtime +
      slot, those who started within one slot) and DIFS, then its own airtime:
      ``B = (CW + 2)(airtime + slot + DIFS) + airtime``; ``queue_len`` frames: ``queue_len B``.
    * tdma: at most ``queue_len`` of the agent's slots away, each at most the largest
      gap between two of its slots: ``queue_len gap + tx_offset + airtime``.
    """
    q = params.queue_len
    if isinstance(params, Csma):
        ph = params.phy
        ifs = max(ph.difs, ph.eifs) if params.eifs else ph.difs  # after an errored frame, EIFS
        return q * ((params.window + 2) * (params.airtime + ph.slot + ifs) + params.airtime)
    m = params.superframe_slots(n_agents)
    gap = 0
    for slots in params.slots(n_agents):
        s = sorted(set(slots))
        gap = max(gap, *(b - a for a, b in zip(s, [*s[1:], s[0] + m], strict=True)))
    return q * gap * params.slot_s + params.tx_offset_s + params.airtime


def lookahead_ticks(params: Csma | Tdma, dt: float, latency_min: float) -> int:
    """The longest exact window of a deployment, ticks, with a MAC and a delay model whose
    smallest delay is ``latency_min`` (s) on top: a frame final in ``(T dt, (T + W) dt]``
    (csma: at its end) or ``[T dt, (T + W) dt)`` (tdma: at its slot start, ``tx_offset
    + airtime`` before its end) must be visible at ``T + W`` or later. csma:
    ``1 + floor(latency_min / dt)``; tdma: ``ceil((tx_offset + airtime + latency_min) / dt)``."""
    if isinstance(params, Csma):
        return 1 + ticks_in_py(latency_min, dt)
    return max(1, first_tick_py(params.tx_offset_s + params.airtime + latency_min, dt))


@dataclass
class MacCounters:
    """Frame-level counts of the frames whose sender is hosted here (so that a
    deployment's processes add up), and the channel's busy time (the whole team's:
    every process counts the same). ``cnt``: the slots of
    :func:`cosim.net._access_kernel.frame_counts` (queue drops, frames sent, MAC delay
    sum and largest, expired, on the air with another: sensed, hidden, same slot);
    ``am``: the slots ``AM_*`` of :mod:`cosim.net._access_kernel` (the beacons offered,
    the busy time accounted so far, ...)."""

    kind: str
    airtime_ns: Ints  #: per agent: time on the air of its transmitted frames, ns
    cnt: Ints = field(default_factory=lambda: np.zeros(8, dtype=np.int64))
    am: Ints = field(default_factory=lambda: np.zeros(5, dtype=np.int64))

    @property
    def offered(self) -> int:
        """Beacons handed to the MAC."""
        return int(self.am[AK.AM_OFFERED])

    @property
    def busy_ns(self) -> int:
        """Time at least one frame was on the air, ns (accounted so far)."""
        return int(self.am[AK.AM_BUSY])

    def as_dict(self) -> dict[str, Any]:
        """The raw counters of ``summary.json``'s ``medium`` section (integers, ns)."""
        c = self.cnt.tolist()
        return {"mac": self.kind, "frames_offered": self.offered, "frames_sent": c[AK.SENT],
                "frames_queue_dropped": c[AK.QUEUE_DROPPED], "frames_expired": c[AK.EXPIRED],
                "frames_overlapped": {"sensed": c[AK.OV_SENSED], "hidden": c[AK.OV_HIDDEN], "slot": c[AK.OV_SLOT]},
                "airtime_ns_by_agent": self.airtime_ns.tolist(), "busy_ns": self.busy_ns,
                "mac_delay_ns_sum": c[AK.DELAY_SUM], "mac_delay_ns_max": c[AK.DELAY_MAX]}


class Access:
    """The MAC of the whole team as one process runs it (see the module docstring).

    ``lifetime`` (s): receivers drop a frame whose MAC delay exceeds it; ``latency_min``
    (s): the delay model's smallest delay, which comes on top of the MAC's."""

    def __init__(self, params: Csma | Tdma, seed: int, n_agents: int, dt: float, channel: ChannelParams,
                 lifetime: float, latency_min: float = 0.0, send_jitter: float = 0.0) -> None:
        if not 0.0 <= send_jitter < dt:
            raise ValueError(f"the MAC's send jitter must be >= 0 and below a tick ({dt!r} s), got {send_jitter!r} s")
        self.params = params
        self.send_jitter = send_jitter  #: frames are offered up to this long after their beacon's tick, s
        self._jitter_ns = round(send_jitter * 1e9)
        self.kind = "csma" if isinstance(params, Csma) else "tdma"
        self.mac = make_mac(params, seed, n_agents, channel)
        self.n = n_agents
        self.dt = dt
        self.lifetime = lifetime
        self.latency_min = latency_min
        self.counters = MacCounters(self.kind, np.zeros(n_agents, dtype=np.int64))
        self._lifetime_ns = round(lifetime * 1e9)
        self._airtime_ns = round(params.airtime * 1e9)
        self._offset_ns = round(params.tx_offset_s * 1e9) if isinstance(params, Tdma) else 0
        self._last_seq = np.full(n_agents, -1, dtype=np.int64)
        cap = 2 * n_agents * params.queue_len + 64
        self._keys = np.zeros(cap, dtype=np.int64)  # seq * n + origin of the frames offered and not final, sorted
        self._rows: Rows = np.zeros((cap, WIDTH))  # their beacon rows
        # the transmissions whose busy time is not accounted yet: [start, end), ns
        self._iv = (np.zeros(cap + AK.IV_BATCH, dtype=np.int64), np.zeros(cap + AK.IV_BATCH, dtype=np.int64))
        self._own = np.zeros(n_agents, dtype=np.bool_)
        self._kernel_args: tuple[Any, ...] | None = None
        self._horizon_ns = 0

    def lookahead_ticks(self) -> int:
        """The longest exact window of a deployment (:func:`lookahead_ticks`)."""
        return lookahead_ticks(self.params, self.dt, self.latency_min)

    @property
    def shadow(self) -> Any:
        """The MAC's shadowing field (None without shadowing): the radio's outage uses it too."""
        return self.mac.shadow_field

    # -- offering and advancing ------------------------------------------------------
    def room(self, m: int) -> None:
        """Make room for ``m`` more beacons: in the store of rows, for the transmissions the
        frames stored may become, and in a csma MAC's store."""
        am = self.counters.am
        rows = int(am[AK.AM_ROWS]) + m
        if rows > self._keys.shape[0]:
            cap = max(rows, 2 * self._keys.shape[0])
            keys, store = np.zeros(cap, dtype=np.int64), np.zeros((cap, WIDTH))
            keys[: self._keys.shape[0]], store[: self._rows.shape[0]] = self._keys, self._rows
            self._keys, self._rows, self._kernel_args = keys, store, None
        iv = int(am[AK.AM_IV]) + rows
        if iv > self._iv[0].shape[0]:
            cap = max(iv, 2 * self._iv[0].shape[0])
            s, e = np.zeros(cap, dtype=np.int64), np.zeros(cap, dtype=np.int64)
            s[: self._iv[0].shape[0]], e[: self._iv[1].shape[0]] = self._iv
            self._iv, self._kernel_args = (s, e), None
        if isinstance(self.mac, CsmaMac) and self.mac.room(m):
            self._kernel_args = None

    def kernel_args(self) -> tuple[Any, ...]:
        """The record of the Access, its csma MAC and its reception that
        :func:`cosim.net._csma_kernel.csma_deliver` takes as its ``access`` (and unpacks by name;
        valid until :meth:`room` makes room)."""
        if self._kernel_args is None:
            if not isinstance(self.mac, CsmaMac):
                raise TypeError("kernel_args: only a csma MAC is advanced in compiled code")
            sr = self.mac.params.sensing_range
            c = self.counters
            self._kernel_args = (self.n, self.dt, self._lifetime_ns, sr * sr, self._last_seq, self._keys, self._rows,
                                 c.am, c.cnt, c.airtime_ns, *self._iv, self._own, self._jitter_ns, self.mac.seed,
                                 self.mac.kernel_args(), *self.mac.reception_args())
        return self._kernel_args

    def offer(self, rows: Rows, start: int, end: int, own: npt.NDArray[np.bool_],
              rejected: dict[str, int]) -> None:
        """Offer the beacons ``rows`` sent in ticks ``[start, end)``. A row no real beacon
        can be (origin, tick, position or sequence number out of place, or a sequence
        number not above its origin's last) is not offered: counted in ``rejected`` as
        ``frame`` (:func:`cosim.net._access_kernel.offer_rows`)."""
        if rows.shape[0] == 0:
            return
        self.room(rows.shape[0])
        refused, o, q, t, x, y = AK.offer_rows(rows, (start, end, self.mac.reached_ns), own,
                                               (self._last_seq, self._keys, self._rows, self.counters.am),
                                               (self.dt, self.n, self.mac.seed, self._jitter_ns))
        if refused < 0:
            self.mac.refuse(int(t.min()))
        if refused:
            rejected["frame"] = rejected.get("frame", 0) + refused
        if o.size:
            self.mac.offer_ns(o, q, t, x, y)

    def advance(self, end: int, own: npt.NDArray[np.bool_]) -> tuple[Transmissions, Rows]:
        """Advance the MAC to tick ``end``: the frames that became final and their beacon
        rows; their counters counted and the busy time accounted as far as it is known
        (csma: an airtime before the horizon, where a transmission not yet final may have
        begun; tdma: the horizon) (:func:`cosim.net._access_kernel.count_frames`)."""
        self.room(0)
        tr = self.mac.advance(end * self.dt)
        self._horizon_ns = round(end * self.dt * 1e9)
        if len(tr) == 0:
            return tr, np.zeros((0, WIDTH))
        c = self.counters
        rows = AK.take_rows(self._keys, self._rows, c.am, self.n, tr.sender, tr.seq)
        sr = self.params.sensing_range if isinstance(self.params, Csma) else 0.0
        cut = self._horizon_ns - (self._airtime_ns if self.kind == "csma" else 0)
        AK.count_frames((tr.sender, tr.t_offer, tr.start, tr.end, tr.dropped, tr.x, tr.y, tr.ov_ptr, tr.ov_x,
                         tr.ov_y), own, (self.kind == "tdma", sr * sr, self._lifetime_ns),
                        (c.airtime_ns, c.cnt, *self._iv, c.am), cut)
        return tr, rows

    def reached(self, h: int) -> None:
        """The MAC is advanced to ``h`` (ns) by compiled code (:meth:`kernel_args`) or had nothing to do."""
        self.mac.reached(h)
        self._horizon_ns = h

    def busy_ns(self) -> int:
        """The busy time up to the horizon reached, ns (what is accounted and what is not yet)."""
        am = self.counters.am
        c = int(am[AK.AM_IV])
        return self.counters.busy_ns + int(AK.union_ns(self._iv[0][:c], self._iv[1][:c], int(am[AK.AM_ACC]),
                                                       self._horizon_ns))

    def summary(self) -> dict[str, Any]:
        """The raw counters of ``summary.json``'s ``medium`` section (:meth:`MacCounters.as_dict`)."""
        return {**self.counters.as_dict(), "busy_ns": self.busy_ns()}

    # -- the fates -----------------------------------------------------------------------
    def final_ticks(self, tr: Transmissions, rows: Rows) -> Ints:
        """The last tick before each frame became final (where its receivers are taken):
        csma ``ceil(end / dt) - 1``, tdma ``floor(slot start / dt)``, a dropped frame its send tick."""
        out = np.empty(len(tr), dtype=np.int64)
        csma = self.kind == "csma"
        AK.final_ticks(rows, tr.end if csma else tr.start, tr.dropped, self.dt, csma, self._offset_ns * 1e-9, out)
        return out

    def step(self, rows: Rows, candidates: Ints, positions: Rows, span: tuple[int, int],
             rejected: dict[str, int]) -> tuple[Transmissions, Rows, Rows, Ints]:
        """Offer the beacons ``rows`` sent in ticks ``span = [start, end)`` and advance to
        ``end``, the hosted agents being ``candidates`` (sorted) at their true
        ``positions`` ((k, 2) at tick ``end - 1``, or (end - start, k, 2) at each tick of
        the span): the frames that became final, their rows, the positions as
        (T, k, 2) and, per frame, the index in them of the tick its receivers are taken at."""
        start, end = span
        own = np.zeros(self.n, dtype=bool)
        own[candidates] = True
        self.offer(rows, start, end, own, rejected)
        tr, frows = self.advance(end, own)
        pos3 = positions.reshape(1, -1, 2) if positions.ndim == 2 else positions
        at = np.clip(self.final_ticks(tr, frows) - (end - pos3.shape[0]), 0, pos3.shape[0] - 1)
        return tr, frows, pos3, at

    def receive(self, tr: Transmissions, b: Ints, rec: Ints, rx: Rows, lost: dict[str, int]
                ) -> npt.NDArray[np.bool_]:
        """Which pairs (frame ``tr[b[k]]``, receiver ``rec[k]`` at ``rx[k]``, m) the MAC
        delivers and the receivers keep (not expired); the others counted into ``lost``."""
        cause = self.mac.receive(tr, b, rec, rx).cause
        for code, name in _MAC_CODE_NAME.items():
            lost[name] += int((cause == code).sum())
        expired = ~tr.dropped & (np.round((tr.end - tr.t_offer) * 1e9) > self._lifetime_ns)
        ok = cause == DELIVERED
        late = ok & expired[b]
        lost["expired"] += int(late.sum())
        return np.asarray(ok & ~late)
