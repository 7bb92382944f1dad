"""Medium access with finite airtime: ``ideal`` (no MAC), ``csma`` (802.11 DCF for
broadcast frames) and ``tdma`` (a WirelessHART-like superframe).

A MAC is an object with explicit state, fed the frames of the whole team and
advanced to a time horizon (s)::

    mac = make_mac(Csma(), seed, n_agents)
    mac.offer(sender, seq, t_offer, x, y)     # arrays; true sender position at offer time, m
    tx = mac.advance(t_horizon)               # the frames finalised: Transmissions
    rec = mac.receive(tx, k, receivers, rx_xy)  # their outcome at receivers (positions, m)

Contract (radios/MAC.md): every draw is keyed by (seed, sender, 0, seq, BACKOFF) like
the radio's per-packet draws, times are integer nanoseconds inside, and the result
depends on nothing but the frames, the seed and the parameters; so the same frames
give the same transmissions however the horizon is chunked and in whichever process
they are evaluated. ``advance(t)`` needs every frame offered before ``t``; a frame
offered before a horizon already passed is refused.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from radios import _csma_store as CS
from radios import _mac_kernel as MK
from radios import _rx_kernel as RK
from radios import _validate as v
from radios.channel import ChannelParams
from radios.mac_params import (
    COLLIDED,
    DELIVERED,
    HALF_DUPLEX,
    MAC_CAUSES,
    OUTAGE,
    PROFILES,
    QUEUE_DROPPED,
    Csma,
    FloatArray,
    Ideal,
    IntArray,
    MacParams,
    Outcome,
    Reception,
    Sinr,
    Tdma,
    Transmissions,
    _ns,
    bianchi,
    profile,
)
from radios.shadowing import ShadowField
from radios.ticks import first_tick_py

__all__ = ["COLLIDED", "DELIVERED", "HALF_DUPLEX", "MAC_CAUSES", "OUTAGE", "PROFILES", "QUEUE_DROPPED", "Csma",
           "CsmaMac", "Ideal", "IdealMac", "Mac", "MacParams", "Outcome", "Reception", "Sinr", "Tdma", "TdmaMac",
           "Transmissions",
           "bianchi", "make_mac", "profile"]



class _Frames:
    """Frames offered and not yet final: sender, seq, offer time (ns), position (m).
    Offers not yet processed are kept in (time, sender, seq) order from ``next[0]`` on."""

    def __init__(self) -> None:
        self.sender = np.zeros(0, dtype=np.int64)
        self.seq = np.zeros(0, dtype=np.int64)
        self.t = np.zeros(0, dtype=np.int64)
        self.x = np.zeros(0, dtype=np.float64)
        self.y = np.zeros(0, dtype=np.float64)
        self.next = np.zeros(1, dtype=np.int64)

    def add(self, sender: IntArray, seq: IntArray, t_ns: IntArray, x: FloatArray,
            y: FloatArray) -> None:
        i = int(self.next[0])
        cols = [np.concatenate([a[i:], b]) for a, b in
                ((self.sender, sender), (self.seq, seq), (self.t, t_ns), (self.x, x), (self.y, y))]
        order = np.lexsort((cols[1], cols[0], cols[2]))
        for name, c in zip(("sender", "seq", "t", "x", "y"), cols, strict=True):
            setattr(self, name, np.concatenate([getattr(self, name)[:i], c[order]]))

    def keep(self, live: IntArray) -> IntArray:
        """Keep frames ``live`` (sorted) and every unprocessed offer; returns the new
        index of each old one (-1 if gone)."""
        i = int(self.next[0])
        idx = np.concatenate([live, np.arange(i, self.sender.shape[0], dtype=np.int64)])
        new = np.full(self.sender.shape[0], -1, dtype=np.int64)
        new[idx] = np.arange(idx.shape[0], dtype=np.int64)
        for name in ("sender", "seq", "t", "x", "y"):
            setattr(self, name, getattr(self, name)[idx])
        self.next[0] = live.shape[0]
        return new


class Mac:
    """Common part of the MAC models: offers, horizon, reception."""

    params: MacParams

    def __init__(self, seed: int, n_agents: int, reception: Reception,
                 channel: ChannelParams | None) -> None:
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
            raise ValueError(f"seed must be an integer in [0, 2**63), got {seed!r}")
        self.seed = seed
        self.n_agents = v.positive_int("n_agents", n_agents)
        self.reception = reception
        self.channel = channel if channel is not None else ChannelParams()
        self._frames = _Frames()
        self._horizon = -(2**62)  #: ns
        sh = reception.shadowing
        self._shadow = ShadowField(sh, seed, n_agents) if sh is not None else None

    @property
    def shadow_field(self) -> ShadowField | None:
        """The field of ``reception.shadowing`` (None without): for the outage of the same pairs."""
        return self._shadow

    @property
    def horizon(self) -> float:
        """The time advanced to so far, s."""
        return self._horizon * 1e-9

    @property
    def reached_ns(self) -> int:
        """The time advanced to so far, ns."""
        return self._horizon

    def offer(self, sender: npt.ArrayLike, seq: npt.ArrayLike, t_offer: npt.ArrayLike,
              x: npt.ArrayLike, y: npt.ArrayLike) -> None:
        """Frames handed to the MAC: ``sender``, ``seq`` (the kernel's 64-bit sequence
        number), offer time ``t_offer`` (s, not before the horizon reached) and the
        sender's true position ``x``, ``y`` (m) at that time."""
        snd = np.atleast_1d(np.asarray(sender, dtype=np.int64))
        sq = np.atleast_1d(np.asarray(seq, dtype=np.int64))
        t = _ns(np.atleast_1d(t_offer))
        px = np.atleast_1d(np.asarray(x, dtype=np.float64))
        py = np.atleast_1d(np.asarray(y, dtype=np.float64))
        if not snd.shape == sq.shape == t.shape == px.shape == py.shape:
            raise ValueError("offer: sender, seq, t_offer, x and y must have the same length")
        if snd.size == 0:
            return
        if snd.min() < 0 or snd.max() >= self.n_agents:
            raise ValueError(f"offer: sender must be in 0..{self.n_agents - 1}, got "
                             f"{int(snd.min() if snd.min() < 0 else snd.max())}")
        self.offer_ns(snd, sq, t, px, py)

    def offer_ns(self, sender: IntArray, seq: IntArray, t_ns: IntArray, x: FloatArray, y: FloatArray) -> None:
        """:meth:`offer` of frames already checked but for the horizon (senders in range,
        arrays of one length), their offer times in integer ns."""
        if t_ns.size and t_ns.min() < self._horizon:
            self.refuse(int(t_ns.min()))
        self._add(sender, seq, t_ns, x, y)

    def refuse(self, t_ns: int) -> None:
        """Raise the error of an offer at ``t_ns`` (ns) before the horizon reached."""
        raise ValueError(f"offer: t_offer {float(t_ns) * 1e-9!r} s is before the horizon "
                         f"{self.horizon!r} s already reached")

    def idle(self) -> bool:
        """Nothing is stored: advancing changes nothing but the horizon."""
        return not self._frames.sender.shape[0]

    def _add(self, sender: IntArray, seq: IntArray, t_ns: IntArray, x: FloatArray, y: FloatArray) -> None:
        """Store checked offers (times in ns)."""
        self._frames.add(sender, seq, t_ns, x, y)

    def advance(self, t_horizon: float) -> Transmissions:
        """Process everything up to ``t_horizon`` (s): returns the frames that became
        final. Every frame offered before ``t_horizon`` must have been offered."""
        h = self.horizon_ns(t_horizon)
        out = self._advance(h)
        self._horizon = h
        return out

    def horizon_ns(self, t_horizon: float) -> int:
        """``t_horizon`` (s) in ns, checked not to be before the horizon reached (ValueError)."""
        h = round(float(t_horizon) * 1e9)
        if h < self._horizon:
            raise ValueError(f"advance: horizon {t_horizon!r} s is before the one reached, "
                             f"{self.horizon!r} s")
        return h

    def reached(self, h: int) -> None:
        """The horizon is now ``h`` (ns; :meth:`horizon_ns`), advanced to by compiled code
        of the caller's (csma: :func:`radios._csma_store.csma_advance`) or with nothing to do."""
        self._horizon = h

    def _advance(self, h: int) -> Transmissions:
        raise NotImplementedError

    @property
    def min_delay(self) -> float:
        """Smallest possible delay from offer to the end of the transmission, s."""
        raise NotImplementedError

    def lookahead_ticks(self, dt: float) -> int:
        """Largest synchronisation window (ticks of ``dt`` s) with which a windowed
        deployment stays exact (see radios/MAC.md)."""
        raise NotImplementedError

    def receive(self, tx: Transmissions, frame: npt.ArrayLike, receivers: npt.ArrayLike,
                rx_xy: npt.ArrayLike) -> Outcome:
        """Outcome of frame ``tx[frame[k]]`` at agent ``receivers[k]`` at ``rx_xy[k]`` (m)."""
        f = np.ascontiguousarray(frame, dtype=np.int64)
        r = np.ascontiguousarray(receivers, dtype=np.int64)
        p = np.ascontiguousarray(rx_xy, dtype=np.float64).reshape(-1, 2)
        cause = np.empty(f.shape[0], dtype=np.int8)
        sir = np.empty(f.shape[0], dtype=np.float64)
        rc = self.reception
        link, shadow = self.reception_args()
        pairs = (f, r, np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]))
        ov = (tx.ov_ptr, tx.ov_sender, tx.ov_seq, tx.ov_x, tx.ov_y)
        if rc.sinr is not None:
            RK.receive_sinr(self.seed, rc.sinr.kernel_params(), rc.fading, shadow,
                            (tx.sender, tx.seq, tx.x, tx.y, tx.start, tx.end, tx.dropped), (*ov, tx.ov_start), pairs,
                            (cause, sir))
            return Outcome(cause, sir)
        RK.receive(link, shadow, (tx.sender, tx.seq, tx.x, tx.y, tx.dropped), ov, pairs, (cause, sir))
        return Outcome(cause, sir)

    def reception_args(self) -> tuple[tuple[int, float, float, float, bool],
                                      tuple[bool, FloatArray, npt.NDArray[np.bool_], float, float, int]]:
        """The records ``link`` and ``shadow`` of :func:`radios._rx_kernel.receive`: the seed,
        nu_p, the interference range squared (m^2), the capture threshold (linear; inf:
        none) and fading; the shadowing (on, table, ready, sigma in dB, 1 / d_corr in 1/m)
        and the number of agents."""
        rc = self.reception
        sh = self._shadow
        sh_t = sh._table if sh is not None else np.zeros((1, 1, 5))
        sh_r = sh._ready if sh is not None else np.zeros(1, dtype=np.bool_)
        sigma = sh.params.sigma_db if sh is not None else 0.0
        inv_d = 1.0 / sh.params.d_corr if sh is not None else 0.0
        capture = 10.0 ** (rc.capture_db / 10.0) if rc.capture_db is not None else math.inf
        return ((self.seed, self.channel.nu_p, rc.interference_range ** 2, capture, rc.fading),
                (sh is not None, sh_t, sh_r, sigma, inv_d, self.n_agents))

    def receive_all(self, tx: Transmissions, positions: npt.ArrayLike
                    ) -> tuple[IntArray, IntArray, Outcome]:
        """Every frame at every other agent, the agents at fixed ``positions`` ((n, 2), m):
        returns (frame index, receiver, outcome) of each pair."""
        pos = np.asarray(positions, dtype=np.float64).reshape(self.n_agents, 2)
        n = self.n_agents
        f = np.repeat(np.arange(len(tx), dtype=np.int64), n)
        r = np.tile(np.arange(n, dtype=np.int64), len(tx))
        keep = r != tx.sender[f]
        f, r = f[keep], r[keep]
        return f, r, self.receive(tx, f, r, pos[r])

    def _result(self, idx: IntArray, start_ns: IntArray, end_ns: IntArray, dropped: npt.NDArray[np.bool_],
                ov_ptr: IntArray, ov: tuple[IntArray, IntArray, FloatArray, FloatArray],
                ov_start_ns: IntArray) -> Transmissions:
        fr = self._frames
        return _transmissions(fr.sender[idx], fr.seq[idx], fr.t[idx], fr.x[idx], fr.y[idx], start_ns, end_ns,
                              dropped, ov_ptr, ov, ov_start_ns)


def _transmissions(sender: IntArray, seq: IntArray, t_ns: IntArray, x: FloatArray, y: FloatArray,
                   start_ns: IntArray, end_ns: IntArray, dropped: npt.NDArray[np.bool_], ov_ptr: IntArray,
                   ov: tuple[IntArray, IntArray, FloatArray, FloatArray], ov_start_ns: IntArray) -> Transmissions:
    """The :class:`Transmissions` of final frames given in ns (start and end NaN where dropped)."""
    start = np.multiply(start_ns, 1e-9, dtype=np.float64)
    end = np.multiply(end_ns, 1e-9, dtype=np.float64)
    if dropped.any():
        start[dropped] = np.nan
        end[dropped] = np.nan
    t_offer = np.multiply(t_ns, 1e-9, dtype=np.float64)
    return Transmissions(sender, seq, t_offer, x, y, start, end, dropped, ov_ptr, *ov,
                         np.multiply(ov_start_ns, 1e-9, dtype=np.float64))


class IdealMac(Mac):
    """No MAC: each frame is final at its offer time, never collides, never queues."""

    def __init__(self, params: Ideal, seed: int, n_agents: int,
                 channel: ChannelParams | None = None) -> None:
        super().__init__(seed, n_agents, Reception(), channel)
        self.params = params

    def _advance(self, h: int) -> Transmissions:
        fr = self._frames
        i = int(fr.next[0])
        j = i + int(np.searchsorted(fr.t[i:], h, side="left"))
        idx = np.arange(i, j, dtype=np.int64)
        fr.next[0] = j
        k = idx.shape[0]
        z = np.zeros(0, dtype=np.int64)
        out = self._result(idx, fr.t[idx], fr.t[idx], np.zeros(k, dtype=np.bool_),
                           np.zeros(k + 1, dtype=np.int64), (z, z, np.zeros(0), np.zeros(0)), z)
        fr.keep(np.zeros(0, dtype=np.int64))
        return out

    @property
    def min_delay(self) -> float:
        return 0.0

    def lookahead_ticks(self, dt: float) -> int:
        """The MAC adds nothing: the radio's delay model decides (Medium.lookahead_ticks)."""
        return 1


class CsmaMac(Mac):
    """The 802.11 DCF of :class:`Csma`, event-driven in integer nanoseconds."""

    params: Csma

    def __init__(self, params: Csma, seed: int, n_agents: int,
                 channel: ChannelParams | None = None) -> None:
        super().__init__(seed, n_agents, params.reception, channel)
        self.params = params
        n, q = n_agents, params.queue_len
        self._airtime = int(_ns(params.airtime))
        self._slot = int(_ns(params.phy.slot))
        self._difs = int(_ns(params.phy.difs))
        self._eifs = int(_ns(params.phy.eifs)) if params.eifs else 0
        if self._airtime <= 0:
            raise ValueError(f"csma.airtime_s must be at least 1 ns, got {params.airtime!r}")
        self._sta = np.zeros((CS.N_STA, n), dtype=np.int64)  # per station: CS.ST .. CS.FAILED
        self._sta[CS.LOCK_T] = -1
        self._pos = np.zeros((2, n), dtype=np.float64)  # last known position (of its latest offer), m
        self._q_buf = np.zeros((n, q), dtype=np.int64)
        self._sensed = np.zeros((n, n), dtype=np.bool_)
        h = 4 * n + 8  # > the 2 n transmissions that can start within two airtimes
        self._hi = np.zeros((3, h), dtype=np.int64)  # recent transmissions: sender, seq, start (ns)
        self._hf = np.zeros((2, h), dtype=np.float64)  # and x, y (m)
        self._h_ptr = np.zeros(2, dtype=np.int64)
        # the frames offered and not final (CS.csma_offer): sender, seq, offer time (ns); x, y;
        # how many, and how many of them are processed (the rest wait in time order)
        self._fi = np.zeros((3, 8 * n * q), dtype=np.int64)
        self._ff = np.zeros((2, 8 * n * q), dtype=np.float64)
        self._meta = np.zeros(2, dtype=np.int64)
        sr = params.sensing_range
        self._sense2 = sr * sr

    @property
    def min_delay(self) -> float:
        """DIFS + airtime: a frame offered to an idle station with a zero backoff."""
        return (self._difs + self._airtime) * 1e-9

    def lookahead_ticks(self, dt: float) -> int:
        """One tick: a frame queued or frozen earlier may end at any time, and its fate
        is known only once it has ended, so a window must close at every tick (exact
        when frames are offered on the tick grid, as beacons are)."""
        return 1

    def room(self, k: int) -> bool:
        """Make room in the store for ``k`` more offers; whether it moved (:meth:`kernel_args` changed)."""
        need = int(self._meta[0]) + k
        if need <= self._fi.shape[1]:
            return False
        cap = max(need, 2 * self._fi.shape[1])
        fi, ff = np.zeros((3, cap), dtype=np.int64), np.zeros((2, cap), dtype=np.float64)
        fi[:, : self._fi.shape[1]] = self._fi
        ff[:, : self._ff.shape[1]] = self._ff
        self._fi, self._ff = fi, ff
        return True

    def idle(self) -> bool:
        """No frame is queued or waiting to be processed: advancing changes nothing but the horizon."""
        return not self._meta[0]

    def _add(self, sender: IntArray, seq: IntArray, t_ns: IntArray, x: FloatArray, y: FloatArray) -> None:
        self.room(sender.shape[0])
        CS.csma_offer(self._fi, self._ff, self._meta, sender, seq, t_ns, x, y)

    def kernel_args(self) -> tuple[Any, ...]:
        """The record :func:`radios._csma_store.csma_advance` takes after the horizon (after
        :meth:`room`: the store may have moved)."""
        return (self._airtime, self._slot, self._difs, self._eifs, self.params.freeze == "standard",
                self.params.idle_access, self.params.window, self.params.queue_len, self._sense2,
                self._fi, self._ff, self._meta, self._sta, self._pos, self._q_buf, self._sensed, self._hi, self._hf,
                self._h_ptr)

    def _advance(self, h: int) -> Transmissions:
        snd, seq, t, x, y, s, e, ov_ptr, *ov, ov_t = CS.csma_advance(self.seed, h, self.kernel_args())
        return _transmissions(snd, seq, t, x, y, s, e, s < 0, ov_ptr, tuple(ov), ov_t)  # type: ignore[arg-type]


class TdmaMac(Mac):
    """The superframe of :class:`Tdma`."""

    params: Tdma

    def __init__(self, params: Tdma, seed: int, n_agents: int,
                 channel: ChannelParams | None = None) -> None:
        super().__init__(seed, n_agents, params.reception, channel)
        self.params = params
        own = params.slots(n_agents)
        self._slot = int(_ns(params.slot_s))
        if self._slot <= 0:
            raise ValueError(f"tdma.slot_s must be at least 1 ns, got {params.slot_s!r}")
        self._superframe = self._slot * params.superframe_slots(n_agents)
        self._offset = int(_ns(params.tx_offset_s))
        self._airtime = int(_ns(params.airtime))
        width = max(len(k) for k in own)
        self._slots_of = np.zeros((n_agents, width), dtype=np.int64)
        self._n_slots_of = np.array([len(k) for k in own], dtype=np.int64)
        for i, ks in enumerate(own):
            self._slots_of[i, : len(ks)] = sorted(ks)
        q = params.queue_len
        self._last_start = np.zeros((n_agents, q), dtype=np.int64)
        self._last_ptr = np.zeros(n_agents, dtype=np.int64)
        self._assigned = np.zeros(n_agents, dtype=np.int64)
        self._slot_start = np.zeros(0, dtype=np.int64)  #: per stored frame (-1: dropped)

    @property
    def min_delay(self) -> float:
        """tx offset + airtime: a frame offered at the start of its agent's slot."""
        return (self._offset + self._airtime) * 1e-9

    def lookahead_ticks(self, dt: float) -> int:
        """A frame is final once its slot has begun (every frame of the slot was offered
        by then), and ends ``min_delay`` later at the earliest: windows of up to
        ``ceil(min_delay / dt)`` ticks are exact."""
        return max(1, first_tick_py(self.min_delay, dt))

    def _advance(self, h: int) -> Transmissions:
        fr = self._frames
        i0 = int(fr.next[0])
        ss = np.concatenate([self._slot_start[:i0],
                             np.full(fr.sender.shape[0] - i0, -2, dtype=np.int64)])
        MK.tdma_assign(self._superframe, self._slot, self.params.queue_len, h, fr.sender, fr.t,
                       fr.next, self._slots_of, self._n_slots_of, self._last_start, self._last_ptr,
                       self._assigned, ss)
        i1 = int(fr.next[0])
        done = np.arange(i1)
        drop = done[ss[:i1] == -1]
        sent = done[(ss[:i1] >= 0) & (ss[:i1] < h)]
        # final: drops at their offer time, transmissions at their slot start
        idx = np.concatenate([drop, sent])
        when = np.concatenate([fr.t[drop], ss[sent]])
        kind = np.concatenate([np.zeros(drop.size, np.int64), np.ones(sent.size, np.int64)])
        order = np.lexsort((fr.seq[idx], fr.sender[idx], kind, when))
        idx, when, kind = idx[order], when[order], kind[order]
        dropped = kind == 0
        # overlaps: the other frames of the same slot (all emitted together)
        key = np.where(dropped, -1 - np.arange(idx.size), when)
        ov_ptr = np.zeros(idx.size + 1, dtype=np.int64)
        ov = MK.group_overlaps(key, fr.sender[idx], fr.seq[idx], fr.x[idx], fr.y[idx], ov_ptr)
        start = when + self._offset
        # the other frames of a slot begin with it
        out = self._result(idx, start, start + self._airtime, dropped, ov_ptr, ov, np.repeat(start, np.diff(ov_ptr)))
        live = done[ss[:i1] >= h]
        self._slot_start = ss
        new = fr.keep(live)
        keep = np.flatnonzero(new >= 0)
        self._slot_start = ss[keep[np.argsort(new[keep])]]
        return out


def make_mac(params: MacParams, seed: int, n_agents: int,
             channel: ChannelParams | None = None) -> Mac:
    """The MAC object of ``params``."""
    if isinstance(params, Ideal):
        return IdealMac(params, seed, n_agents, channel)
    if isinstance(params, Csma):
        return CsmaMac(params, seed, n_agents, channel)
    if isinstance(params, Tdma):
        return TdmaMac(params, seed, n_agents, channel)
    raise ValueError(f"mac must be Ideal, Csma or Tdma, got {params!r}")
