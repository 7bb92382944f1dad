"""Medium access in the co-simulation: the team's MAC (:mod:`radios.mac`, ``csma`` or
``tdma``) between the beacons and the radio (``radio.mac``; see cosim/docs/radio.md).

Every process that decides fates runs the MAC of the whole team (it holds every
beacon of every window), so that every process finalises the same frames; it then
decides, for the receivers it hosts, what the MAC delivered. At each call of
:meth:`cosim.net.medium.Medium.deliver`, with the beacons sent in ticks ``[start, end)``
(:meth:`Access.step`, :meth:`Access.receive`, then the radio):

1. each beacon is offered to the MAC at its send time ``tick * dt``, from the agent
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

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.model.beacon import ORIGIN, WIDTH, Col
from cosim.net import _access_kernel as AK
from radios.channel import ChannelParams
from radios.mac import (
    COLLIDED,
    DELIVERED,
    HALF_DUPLEX,
    QUEUE_DROPPED,
    Csma,
    Tdma,
    Transmissions,
    make_mac,
)

Ints = npt.NDArray[np.int64]
Rows = npt.NDArray[np.float64]

#: the losses a MAC adds to ``packets.lost_by_cause`` (only when one is configured)
MAC_LOSSES = ("collided", "half_duplex", "queue_dropped", "expired")
_MAC_CODE_NAME = {COLLIDED: "collided", HALF_DUPLEX: "half_duplex", QUEUE_DROPPED: "queue_dropped"}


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
        return q * ((params.window + 2) * (params.airtime + ph.slot + ph.difs) + params.airtime)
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
        return 1 + math.floor(latency_min / dt + 1e-9)
    return max(1, math.ceil((params.tx_offset_s + params.airtime + latency_min) / dt - 1e-9))


def union_ns(start: Ints, end: Ints, lo: int, hi: int) -> int:
    """Length of the union of the intervals ``[start, end)`` within ``[lo, hi)``, ns."""
    s = np.clip(start, lo, hi)
    e = np.clip(end, lo, hi)
    m = e > s
    if not m.any():
        return 0
    order = np.argsort(s[m], kind="stable")
    s, e = s[m][order], e[m][order]
    reach = np.maximum.accumulate(e)
    new = np.concatenate(([True], s[1:] > reach[:-1]))
    first = np.flatnonzero(new)
    return int((np.maximum.reduceat(e, first) - s[first]).sum())


@dataclass
class MacCounters:
    """Frame-level counts of the frames whose sender is hosted here (so that a
    deployment's processes add up), and the channel's busy time (the whole team's:
    every process counts the same). ``cnt``: the slots of
    :func:`cosim.net._access_kernel.frame_counts` (queue drops, frames sent, MAC delay
    sum and largest, expired, on the air with another: sensed, hidden, same slot)."""

    kind: str
    airtime_ns: Ints  #: per agent: time on the air of its transmitted frames, ns
    cnt: Ints = field(default_factory=lambda: np.zeros(8, dtype=np.int64))
    offered: int = 0  #: beacons handed to the MAC
    busy_ns: int = 0  #: time at least one frame was on the air, ns (accounted so far)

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
                 lifetime: float, latency_min: float = 0.0) -> None:
        self.params = params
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
        self._keys = np.zeros(0, dtype=np.int64)  # seq * n + origin of the frames offered, not final
        self._rows: Rows = np.zeros((0, WIDTH))
        self._last_seq = np.full(n_agents, -1, dtype=np.int64)
        self._iv = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))  # transmissions not yet accounted
        self._acc = 0  # busy time accounted up to, ns
        self._horizon_ns = 0

    def lookahead_ticks(self) -> int:
        """The longest exact window of a deployment (:func:`lookahead_ticks`)."""
        return lookahead_ticks(self.params, self.dt, self.latency_min)

    @property
    def shadow(self) -> Any:
        """The MAC's shadowing field (None without shadowing): the radio's outage uses it too."""
        return self.mac.shadow_field

    # -- offering and advancing ------------------------------------------------------
    def offer(self, rows: Rows, start: int, end: int, own: npt.NDArray[np.bool_],
              rejected: dict[str, int]) -> None:
        """Offer the beacons ``rows`` sent in ticks ``[start, end)``. A row no real beacon
        can be (origin, tick, position or sequence number out of place, or a sequence
        number not above its origin's last) is not offered: counted in ``rejected`` as
        ``frame`` (:func:`cosim.net._access_kernel.offer_filter`)."""
        if rows.shape[0] == 0:
            return
        keep = np.empty(rows.shape[0], dtype=np.bool_)
        kept = AK.offer_filter(rows, start, end, self.n, self._last_seq, keep)
        if kept < rows.shape[0]:
            rejected["frame"] = rejected.get("frame", 0) + rows.shape[0] - kept
            rows = rows[keep]
        if not kept:
            return
        o = rows[:, ORIGIN].astype(np.int64)
        q = rows[:, Col.SEQ].astype(np.int64)
        self.mac.offer(o, q, rows[:, Col.TICK] * self.dt, rows[:, Col.TX], rows[:, Col.TY])
        keys = np.concatenate([self._keys, q * self.n + o])
        at = np.argsort(keys, kind="stable")
        self._keys, self._rows = keys[at], np.concatenate([self._rows, rows])[at]
        self.counters.offered += int(own[o].sum())

    def advance(self, end: int, own: npt.NDArray[np.bool_]) -> tuple[Transmissions, Rows]:
        """Advance the MAC to tick ``end``: the frames that became final and their beacon
        rows; their counters counted (:func:`cosim.net._access_kernel.frame_counts`) and
        the busy time accounted as far as it is known (csma: an airtime before the
        horizon, where a transmission not yet final may have begun; tdma: the horizon)."""
        tr = self.mac.advance(end * self.dt)
        self._horizon_ns = round(end * self.dt * 1e9)
        if len(tr) == 0:
            return tr, np.zeros((0, WIDTH))
        idx = np.searchsorted(self._keys, tr.seq * self.n + tr.sender)
        rows = self._rows[idx]
        gone = np.ones(self._keys.size, dtype=bool)
        gone[idx] = False
        self._keys, self._rows = self._keys[gone], self._rows[gone]
        c = self.counters
        iv_s, iv_e = np.empty(len(tr), dtype=np.int64), np.empty(len(tr), dtype=np.int64)
        sr = self.params.sensing_range if isinstance(self.params, Csma) else 0.0
        m = AK.frame_counts(tr.sender, tr.t_offer, tr.start, tr.end, tr.dropped, tr.x, tr.y, tr.ov_ptr, tr.ov_x,
                            tr.ov_y, own, self.kind == "tdma", sr * sr, self._lifetime_ns, c.airtime_ns, c.cnt,
                            iv_s, iv_e)
        self._iv = (np.concatenate([self._iv[0], iv_s[:m]]), np.concatenate([self._iv[1], iv_e[:m]]))
        if self._iv[0].size >= 256:  # now and then: the busy time is the same whenever it is accounted
            cut = self._horizon_ns - (self._airtime_ns if self.kind == "csma" else 0)
            if cut > self._acc:
                c.busy_ns += union_ns(self._iv[0], self._iv[1], self._acc, cut)
                self._acc = cut
                keep = self._iv[1] > cut
                self._iv = (self._iv[0][keep], self._iv[1][keep])
        return tr, rows

    def busy_ns(self) -> int:
        """The busy time up to the horizon reached, ns (what is accounted and what is not yet)."""
        return self.counters.busy_ns + union_ns(self._iv[0], self._iv[1], self._acc, self._horizon_ns)

    def summary(self) -> dict[str, Any]:
        """The raw counters of ``summary.json``'s ``medium`` section (:meth:`MacCounters.as_dict`)."""
        return {**self.counters.as_dict(), "busy_ns": self.busy_ns()}

    # -- the fates -----------------------------------------------------------------------
    def final_ticks(self, tr: Transmissions, rows: Rows) -> Ints:
        """The last tick before each frame became final (where its receivers are taken):
        csma ``ceil(end / dt) - 1``, tdma ``floor(slot start / dt)``, a dropped frame its send tick."""
        sent_tick = rows[:, Col.TICK].astype(np.int64)
        t = np.where(tr.dropped, 0.0, tr.end if self.kind == "csma" else tr.start - self._offset_ns * 1e-9)
        if self.kind == "csma":
            p = np.ceil(t / self.dt - 1e-9) - 1
        else:
            p = np.floor(t / self.dt + 1e-9)
        return np.where(tr.dropped, sent_tick, np.maximum(p.astype(np.int64), sent_tick))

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
