"""The emulated medium: who can hear a beacon, and when it is first visible.

Wraps :class:`radios.Radio` (the per-packet fate) with the kernel's time grid:
a packet sent at tick ``s`` arriving at ``t_a`` (s) is first visible at tick
``max(s + 1, ceil(t_a / dt))``, i.e. the first tick at or after its arrival and
strictly after its sending. Transports call :meth:`Medium.fates` either at the
sender (in-process: all receivers at once) or at each receiver (zenoh): the
draws are keyed per packet, so where they are made does not change them. With a
MAC (``radio.mac``) the beacons go through the team's MAC first
(:mod:`cosim.net.access`, cosim/docs/radio.md).

The received SNR of a delivered packet is the receiver's own measurement, so the
medium sets it here too, with the fate (column :data:`cosim.model.beacon.SNR` of the
row as received; the wire never carries it): :meth:`radios.Radio.received_snr_db`
of the pair, from the same fading draw as its loss, reported as the medium's
:class:`radios.SnrReport` says (whole dB by default). It is measured only for a
medium given a report (an estimator that reads it, ``estimator.kind = "snr"``);
otherwise the column is NaN and nothing is drawn.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.model.beacon import ORIGIN, RX_WIDTH, SNR, Col, rx_width
from cosim.net import _csma_kernel as CK
from cosim.net import _medium_kernel as MK
from cosim.net import _pairs_kernel as PK
from cosim.net._pairs_kernel import GRID_MIN
from cosim.net.access import MAC_LOSSES, Access
from cosim.net.counters import PacketCounters
from radios import Radio, ShadowField, Shadowing, SnrReport
from radios.kernels import CAUSE_NAMES
from radios.ticks import first_tick_py

Snr = npt.NDArray[np.float64] | None  #: reported SNR (dB) per delivered pair, or None: not measured



@dataclass(frozen=True)
class Defence:
    """What every receiver checks before it uses a beacon (a failure is dropped and
    counted by reason, never raised): finite values, positions inside the arena,
    the claimed sender is the one it came from, and the send time fits the delay
    model as seen on the receiver's clock."""

    arena: float = 1e5  #: |x|, |y| bound, m
    max_delay: float = 0.0  #: largest delay the delay model (and reorder faults) allow, s
    tolerance: float = 1e-3  #: slack on the send-time check, s
    checksum: bool = True  #: frames carry a check sequence: any flipped bit is caught
    beacon_ticks: int = 1  #: a sender's beacon period, ticks (bounds plausible sequence numbers)


class Medium:
    """Per-packet fate on the kernel's tick grid.

    ``access``: the team's MAC (:class:`cosim.net.access.Access`), or None (unlimited
    airtime: every beacon goes out at its send time); ``shadowing``: log-normal
    shadowing of every link (:class:`radios.Shadowing`), or None. With neither the
    medium is what it always was, bit for bit."""

    #: whether the transport must call :meth:`deliver` at every tick, beacons or not (a
    #: simulator in lock step with the kernel: :class:`cosim.net.ns3.backend.Ns3Medium`)
    lock_step = False

    def __init__(self, radio: Radio, dt: float, defence: Defence | None = None,
                 faults: Any = None, access: Access | None = None, shadowing: Shadowing | None = None,
                 snr: SnrReport | None = None) -> None:
        self.radio = radio
        self.snr = snr  #: how receivers report the SNR of a packet (None: not measured)
        self.dt = dt
        self.cutoff = radio.params.cutoff
        self._counters = PacketCounters()
        #: what compiled code counted and the counters do not hold yet (slots CK.T_*), and whether any
        self._tally = np.zeros(CK.T_LEN, dtype=np.int64)
        self._tallied = False
        self._decided = 0  #: pairs the radio decided (with shadowing: the outage the agents faced)
        self.defence = defence or Defence(max_delay=radio.params.delay.max)
        self.faults = faults  #: a cosim.faults.medium.MediumFaults or None
        self.access = access
        self.shadow: ShadowField | None = None
        if access is not None:
            self.counters.lost.update({c: 0 for c in MAC_LOSSES})
            self.shadow = access.shadow
        if self.shadow is None and shadowing is not None:
            self.shadow = ShadowField(shadowing, radio.seed, radio.n_agents)
        self.params = self._params()  #: the compiled kernels' parameters (MK.Par)
        self._link = MK.link(radio, self.shadow)  #: the radio's and shadow field's arrays the compiled kernels take
        self._zero = np.zeros(0, dtype=np.int64)
        self._no_pairs = (self._zero, self._zero, np.zeros(0))

    def _params(self) -> npt.NDArray[np.float64]:
        """The parameter vector of the compiled kernels (:class:`cosim.net._medium_kernel.Par`):
        the radio's, the tick, the SNR's report, the receivers' checks and the shadowing."""
        _, outage_c, nu_p, use_outage, p_extra, delay_code, _, fifo, _, _ = self.radio.link_args()
        _, faded, snr0_db, r0, _, _ = self.radio.snr_args()
        rep, d, sh, P = self.snr, self.defence, self.shadow, MK.Par
        par = np.zeros(MK.NPAR)
        for key, value in ((P.CUTOFF, self.cutoff), (P.DT, self.dt), (P.OUTAGE_C, outage_c), (P.NU_P, nu_p),
                           (P.USE_OUTAGE, use_outage), (P.P_EXTRA, p_extra), (P.DELAY_CODE, delay_code),
                           (P.FIFO, fifo), (P.SNR_ON, rep is not None), (P.FADED, faded), (P.SNR0_DB, snr0_db),
                           (P.R0, r0), (P.REPORT_STEP, rep.step_db if rep is not None else 1.0),
                           (P.REPORT_MIN, rep.min_db if rep is not None else 0.0),
                           (P.REPORT_MAX, rep.max_db if rep is not None else 0.0),
                           (P.N_AGENTS, self.radio.n_agents), (P.ORIGIN_COL, ORIGIN), (P.ARENA, d.arena),
                           (P.MAX_DELAY, d.max_delay), (P.TOLERANCE, d.tolerance), (P.BEACON_TICKS, d.beacon_ticks),
                           (P.SH_ON, sh is not None), (P.SH_SIGMA, sh.params.sigma_db if sh is not None else 0.0),
                           (P.SH_INV_D, 1.0 / sh.params.d_corr if sh is not None else 0.0)):
            par[key] = value
        return par

    @property
    def counters(self) -> PacketCounters:
        """The (packet, receiver) accounting, with what compiled code counted since last read."""
        if self._tallied:
            self._untally()
        return self._counters

    @property
    def decided(self) -> int:
        """Pairs the radio decided (with shadowing: the outage the agents faced)."""
        if self._tallied:
            self._untally()
        return self._decided

    def _untally(self) -> None:
        """Add the tally of :func:`cosim.net._csma_kernel.csma_deliver` to the counters."""
        self._decided += self._counters.settle(self._tally)
        self._tallied = False

    def pairs(self, rows: npt.NDArray[np.float64], candidates: npt.NDArray[np.int64],
              positions: npt.NDArray[np.float64], at: npt.NDArray[np.int64] | None = None
              ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """(beacon index, receiver, true distance) of every pair within the cutoff,
        ordered by beacon then receiver. ``positions``: of ``candidates`` at send time,
        (k, 2); or, with ``at`` (per beacon), (T, k, 2), beacon ``i``'s candidates being
        at ``positions[at[i]]`` (the beacons of several send ticks in one call)."""
        m, c = rows.shape[0], candidates.size
        if at is None:
            pos3 = positions.reshape(1, c, positions.shape[-1])
            at = self._zeros(m)
        else:
            pos3 = positions
        if c > GRID_MIN:
            return self._indexed_pairs(rows, candidates, pos3, at)
        out_b = np.empty(m * c, dtype=np.int64)
        out_r = np.empty(m * c, dtype=np.int64)
        out_d = np.empty(m * c)
        q = PK.all_pairs(rows, candidates, pos3, at, self.cutoff, out_b, out_r, out_d)
        return out_b[:q], out_r[:q], out_d[:q]

    def _zeros(self, m: int) -> npt.NDArray[np.int64]:
        """``m`` zeros (int64), from a buffer kept for it (never written)."""
        if self._zero.size < m:
            self._zero = np.zeros(max(m, 2 * self._zero.size), dtype=np.int64)
        return self._zero[:m]

    def _indexed_pairs(self, rows: npt.NDArray[np.float64], candidates: npt.NDArray[np.int64],
                       pos3: npt.NDArray[np.float64], at: npt.NDArray[np.int64]
                       ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """:meth:`pairs` through a grid of cells (:func:`cosim.net._pairs_kernel.grid_pairs`),
        one per run of beacons with the same positions (the same pairs, in the same order,
        as without)."""
        m = rows.shape[0]
        cut = np.flatnonzero(at[1:] != at[:-1]) + 1
        parts = []
        for a, b in zip([0, *cut.tolist()], [*cut.tolist(), m], strict=True):
            out_b, out_r, out_d = PK.grid_pairs(rows[a:b], candidates, pos3[at[a]], self.cutoff)
            parts.append((out_b + a, out_r, out_d))
        if len(parts) == 1:
            return parts[0]
        return (np.concatenate([x[0] for x in parts]), np.concatenate([x[1] for x in parts]),
                np.concatenate([x[2] for x in parts]))

    def fates(self, rows: npt.NDArray[np.float64], candidates: npt.NDArray[np.int64],
              positions: npt.NDArray[np.float64], at: npt.NDArray[np.int64] | None = None
              ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """For the beacons ``rows`` (sorted by tick, sender, seq) and the receivers
        ``candidates`` at true ``positions`` (k, 2) at send time (or, with ``at``, see
        :meth:`pairs`): the delivered pairs as (receiver, first visible tick, beacon index)."""
        rec, ticks, b, _ = self._fates(rows, candidates, positions, at)
        return rec, ticks, b

    def _fates(self, rows: npt.NDArray[np.float64], candidates: npt.NDArray[np.int64],
               positions: npt.NDArray[np.float64], at: npt.NDArray[np.int64] | None
               ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64], Snr]:
        """:meth:`fates` and, when the medium measures it, the reported SNR (dB) of each
        delivered pair (None otherwise)."""
        counts = np.zeros(len(CAUSE_NAMES), dtype=np.int64)
        snr: Snr = None
        if self._one_pass():  # the whole decision in one compiled pass, the SNR included
            positions, at, pairs, size = self._one_pass_pairs(rows, candidates, positions, at)
            if size == 0:
                z = self._zeros(0)
                return z, z, z, (None if self.snr is None else np.zeros(0))
            out = (np.empty(size, dtype=np.int64), np.empty(size, dtype=np.int64), np.empty(size, dtype=np.int64),
                   np.empty(size if self.snr is not None else 0))
            q = MK.fates(rows, candidates, positions, at, pairs, self.params, self._link, counts, out)
            self._decided += self._count(counts)
            out_r, out_t, out_b = out[:3]
            if self.snr is not None:
                snr = out[3][:q]
        else:
            b, rec, dist = self.pairs(rows, candidates, positions, at)
            if rec.size == 0:
                z = np.zeros(0, dtype=np.int64)
                return z, z, z, (None if self.snr is None else np.zeros(0))
            pos3 = positions.reshape(1, -1, positions.shape[-1]) if at is None else positions
            out_r, out_t, out_b, q, snr = self._radio(rows, rows, b, rec, dist, candidates, pos3,
                                                      self._zeros(rows.shape[0]) if at is None else at, counts)
            self._count(counts)
        return out_r[:q], out_t[:q], out_b[:q], snr

    def _radio(self, rows: npt.NDArray[np.float64], drows: npt.NDArray[np.float64], b: npt.NDArray[np.int64],
               rec: npt.NDArray[np.int64], dist: npt.NDArray[np.float64], candidates: npt.NDArray[np.int64],
               pos3: npt.NDArray[np.float64], at: npt.NDArray[np.int64], counts: npt.NDArray[np.int64]
               ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64], int, Snr]:
        """The radio's decision of the pairs (``rows[b[k]]``, ``rec[k]``) at distance ``dist``
        (m; with the shadowing of each link), their causes counted into ``counts``: the
        delivered ones as (receiver, first visible tick, beacon index), how many, and
        their reported SNR (dB; None if not measured). ``drows``: the rows whose send time
        the delay model counts from (``rows``, or with a MAC the end of each transmission).
        A one-pass radio decides them in one compiled pass (:func:`MK.fates` of the pairs
        given, the shadowing included); a radio that is not (:meth:`_decide`) in stages."""
        self._decided += int(b.size)
        if self.radio.one_pass and b.size:
            m = b.size
            out = (np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64),
                   np.empty(m if self.snr is not None else 0))
            q = MK.fates(drows, candidates, np.ascontiguousarray(pos3), at, (b, rec, dist), self.params, self._link,
                         counts, out)
            return out[0], out[1], out[2], q, (None if self.snr is None else out[3][:q])
        if self.shadow is not None:
            dist = self.shadowed_distance(rows, b, rec, dist, candidates, pos3, at)
        cause, arrival, snr = self._decide(drows, b, rec, dist)
        out_r, out_t, out_b = (np.empty(b.size, dtype=np.int64) for _ in range(3))
        q = MK.visible(cause, arrival, b, rec, drows, self.dt, counts, (out_r, out_t, out_b))
        return out_r, out_t, out_b, q, snr

    def _decide(self, rows: npt.NDArray[np.float64], b: npt.NDArray[np.int64],
                rec: npt.NDArray[np.int64], dist: npt.NDArray[np.float64]
                ) -> tuple[npt.NDArray[np.int8], npt.NDArray[np.float64], Snr]:
        """The radio's cause and arrival time of every pair and, if the medium measures it,
        the reported SNR (dB) of each delivered one, in pair order (``dist``: with the
        link's shadowing). A radio whose fading is a chain over packets ("gauss-markov")
        is asked one send tick at a time, so that the SNR of each packet is read from its
        link's state at that packet: the same decisions, in the same order, as in one call."""
        if self.snr is None:
            fate = self.radio.decide_rows(rows, b, rec, dist)
            return fate.cause, fate.arrival, None
        if self.radio.one_pass:
            cuts = [0, b.size]
        else:
            st = rows[b, Col.TICK]
            cuts = [0, *(np.flatnonzero(st[1:] != st[:-1]) + 1).tolist(), b.size]
        cause, arrival, snr = [], [], []
        for lo, hi in itertools.pairwise(cuts):
            fate = self.radio.decide_rows(rows, b[lo:hi], rec[lo:hi], dist[lo:hi])
            ok = np.flatnonzero(fate.delivered) + lo
            bo = b[ok]
            db = self.radio.received_snr_db(rows[bo, Col.SENDER].astype(np.int64), rows[bo, Col.SEQ].astype(np.int64),
                                            rec[ok], dist[ok], t_send=rows[bo, Col.T_SEND])
            cause.append(fate.cause)
            arrival.append(fate.arrival)
            snr.append(self.snr.quantise(db))
        if len(cause) == 1:
            return cause[0], arrival[0], snr[0]
        return np.concatenate(cause), np.concatenate(arrival), np.concatenate(snr)

    def _mac_fates(self, access: Access, rows: npt.NDArray[np.float64], candidates: npt.NDArray[np.int64],
                   positions: npt.NDArray[np.float64], span: tuple[int, int]
                   ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64], Snr,
                              npt.NDArray[np.float64]]:
        """:meth:`fates` through the team's MAC (the rules of :mod:`cosim.net.access`): the
        delivered pairs (receiver, first visible tick, frame index) in (sender, seq,
        receiver) order, their SNR (as :meth:`_fates`), and the rows of the frames that
        became final."""
        tr, frows, pos3, at = access.step(rows, candidates, positions, span, self.counters.rejected)
        z = np.zeros(0, dtype=np.int64)
        if len(tr) == 0 or candidates.size == 0:
            return z, z, z, (None if self.snr is None else np.zeros(0)), frows
        b, rec, dist = self.pairs(frows, candidates, pos3, at)
        keep = rec != frows[b, ORIGIN].astype(np.int64)  # nor does the agent that really sent it
        b, rec, dist = b[keep], rec[keep], dist[keep]
        c = self.counters
        ok = access.receive(tr, b, rec, pos3[at[b], np.searchsorted(candidates, rec)], c.lost)
        c.sent += int(b.size)
        drows = frows.copy()
        drows[:, Col.T_SEND] = tr.end  # the delay model counts from the end of the transmission
        counts = np.zeros(len(CAUSE_NAMES), dtype=np.int64)
        out_r, out_t, out_b, q, snr = self._radio(frows, drows, b[ok], rec[ok], dist[ok], candidates, pos3, at,
                                                  counts)
        for code, n in enumerate(counts.tolist()):
            if code and n:
                c.lost[CAUSE_NAMES[code]] += n
        out_r, out_t, out_b = out_r[:q], np.maximum(out_t[:q], span[1]), out_b[:q]
        order = np.lexsort((out_r, frows[out_b, Col.SEQ], frows[out_b, Col.SENDER]))
        return out_r[order], out_t[order], out_b[order], (None if snr is None else snr[order]), frows

    def shadowed_distance(self, rows: npt.NDArray[np.float64], b: npt.NDArray[np.int64],
                          rec: npt.NDArray[np.int64], dist: npt.NDArray[np.float64],
                          candidates: npt.NDArray[np.int64], pos3: npt.NDArray[np.float64],
                          at: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
        """The distance (m) at which pair (``rows[b[k]]``, ``rec[k]``) is decided with the
        shadowing of its link (:meth:`radios.ShadowField.effective_distance`): the link of
        the agent that really sent it, at its true position, and the receiver, at
        ``pos3[at[b[k]]]`` (the receivers ``candidates``, sorted)."""
        if self.shadow is None:
            return dist
        tx = np.ascontiguousarray(rows[b, Col.TX:Col.TY + 1])
        rx = pos3[at[b], np.searchsorted(candidates, rec)]
        s_db = self.shadow.db(rows[b, ORIGIN].astype(np.int64), rec, tx, rx)
        return self.shadow.effective_distance(dist, s_db, self.radio.params.channel.nu_p)

    def deliver(self, rows: npt.NDArray[np.float64], candidates: npt.NDArray[np.int64],
                positions: npt.NDArray[np.float64], at: npt.NDArray[np.int64] | None = None,
                span: tuple[int, int] | None = None
                ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """:meth:`fates`, then the faults on the medium and every receiver's checks:
        (receiver, first visible tick, the beacon row as received) per delivered pair.
        Rows as received are :data:`cosim.model.beacon.RX_WIDTH` wide: who really sent
        each is in its origin column, the SNR it was received with in the last
        (:data:`cosim.model.beacon.SNR`); ``at``: see :meth:`pairs`. With a MAC,
        ``span = (start, end)``: the rows are the beacons sent in ticks ``[start, end)``
        (none, at a tick nobody sent) and the MAC is advanced to ``end``
        (:meth:`_mac_fates`; ``positions`` at tick ``end - 1``, or at each tick of the span)."""
        if self.access is None and self.faults is None and self._one_pass():
            return self._deliver_one_pass(rows, candidates, positions, at)
        if self.access is not None:
            if span is None:
                raise ValueError("a medium with a MAC needs the span of ticks it is called for")
            if self._mac_one_pass():
                return self._deliver_mac_one_pass(rows, candidates, positions, span)
            rec, ticks, b, snr, rows = self._mac_fates(self.access, rows, candidates, positions, span)
        else:
            rec, ticks, b, snr = self._fates(rows, candidates, positions, at)
        prow = np.empty((b.size, rx_width(rows.shape[1])))
        prow[:, :rows.shape[1]] = rows[b]
        prow[:, SNR] = np.nan if snr is None else snr
        if self.faults is not None and rec.size:
            rec, ticks, prow, b = self.faults.apply(rec, ticks, prow, b, self)
        if rec.size:
            ok = self._check(rec, ticks, prow)
            if ok is not None:
                rec, ticks, prow = rec[ok], ticks[ok], prow[ok]
        return rec, ticks, prow

    def _one_pass(self) -> bool:
        """Whether the fates and visibility of the pairs are one compiled pass (:func:`MK.deliver`):
        a one-pass radio (with or without shadowing)."""
        return self.radio.one_pass

    def _mac_one_pass(self) -> bool:
        """Whether :meth:`deliver` through the MAC is one compiled call (:func:`CK.csma_deliver`):
        a csma MAC receiving by outage (by SINR: the staged path), no faults on the medium, a one-pass radio."""
        return (self.access is not None and self.access.kind == "csma" and self.faults is None and self.radio.one_pass
                and self.access.mac.reception.sinr is None)

    def _deliver_mac_one_pass(self, rows: npt.NDArray[np.float64], candidates: npt.NDArray[np.int64],
                              positions: npt.NDArray[np.float64], span: tuple[int, int]
                              ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """:meth:`deliver` through a csma MAC, for a :meth:`_mac_one_pass` medium: the same pairs,
        rows and counts as :meth:`_mac_fates` and the receivers' checks, in one compiled call
        (:func:`cosim.net._csma_kernel.csma_deliver`); nothing called at a tick with no beacon
        and nothing queued."""
        access = self.access
        assert access is not None
        start, end = span
        h = access.mac.horizon_ns(end * self.dt)
        if rows.shape[0] == 0 and access.mac.idle():
            access.reached(h)
            z = self._zeros(0)
            return z, z, np.empty((0, RX_WIDTH))
        access.room(rows.shape[0])
        # positions as a C-contiguous (T, k, 2) block: one layout for every caller (see _deliver_one_pass)
        pos3 = np.ascontiguousarray(positions.reshape(1, -1, 2) if positions.ndim == 2 else positions)
        q, rec, ticks, prow, early = CK.csma_deliver(rows, (start, end, access.mac.reached_ns, h), candidates, pos3,
                                                     candidates.size > GRID_MIN, access.kernel_args(), self.params,
                                                     self._link, self._tally)
        self._tallied = True
        if early >= 0:
            access.mac.refuse(early)
        access.reached(h)
        return rec[:q], ticks[:q], prow[:q]

    def _deliver_one_pass(self, rows: npt.NDArray[np.float64], candidates: npt.NDArray[np.int64],
                          positions: npt.NDArray[np.float64], at: npt.NDArray[np.int64] | None
                          ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """:meth:`deliver` without a MAC or faults on the medium, for a :meth:`_one_pass`
        medium: fates, rows as received and the receivers' checks in one compiled call
        (:func:`cosim.net._medium_kernel.deliver`), the same pairs and counts as the
        staged path."""
        positions, at, pairs, size = self._one_pass_pairs(rows, candidates, positions, at)
        if size == 0:
            z = self._zeros(0)
            return z, z, np.empty((0, RX_WIDTH))
        counts = np.zeros(len(CAUSE_NAMES), dtype=np.int64)
        rej = np.zeros(len(MK.CHECKS) + 1, dtype=np.int64)
        out_r = np.empty(size, dtype=np.int64)
        out_t = np.empty(size, dtype=np.int64)
        prow = np.empty((size, rx_width(rows.shape[1])))
        q = MK.deliver(rows, candidates, positions, at, pairs, self.params, self._link, counts,
                       (out_r, out_t, prow, rej))
        self._decided += self._count(counts, rej, q)
        return out_r[:q], out_t[:q], prow[:q]

    def _one_pass_pairs(self, rows: npt.NDArray[np.float64], candidates: npt.NDArray[np.int64],
                        positions: npt.NDArray[np.float64], at: npt.NDArray[np.int64] | None
                        ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64],
                                   tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]], int]:
        """The inputs of one compiled pass (:func:`cosim.net._medium_kernel.fates`): the positions
        as (T, k, 2), ``at`` (see :meth:`pairs`), the pairs found first (through the grid of cells,
        over :data:`GRID_MIN` candidates; else none given: the kernel finds them) and the room
        for every pair (0: there is none)."""
        m, nc = rows.shape[0], candidates.size
        if at is None:
            positions, at = positions.reshape(1, nc, positions.shape[-1]), self._zeros(m)
        # one layout for every caller (a process's window is C-contiguous, the in-process state's
        # columns are not): numba compiles the kernel once per layout, seconds each
        positions = np.ascontiguousarray(positions)
        if nc > GRID_MIN:  # the pairs first, through the grid of cells
            pairs = self._indexed_pairs(rows, candidates, positions, at)
            return positions, at, pairs, pairs[0].size
        return positions, at, self._no_pairs, m * nc

    def _count(self, counts: npt.NDArray[np.int64], rej: npt.NDArray[np.int64] | None = None,
               kept: int | None = None) -> int:
        """Add a call's pairs to the counters: ``counts`` by cause (0: delivered), ``rej``
        the delivered ones rejected by the receivers' checks, by code (1 + index in
        :data:`MK.CHECKS`); ``kept``: how many delivered pairs passed them, if known (all of
        them: ``rej`` is not looked at). Returns how many pairs were decided."""
        c = self.counters
        cl = counts.tolist()
        sent = sum(cl)
        c.sent += sent
        if cl[0] != sent:
            for code in range(1, len(cl)):
                if cl[code]:
                    c.lost[CAUSE_NAMES[code]] += cl[code]
        if rej is not None and kept != cl[0]:
            rl = rej.tolist()
            for code in range(1, len(rl)):
                if rl[code]:
                    reason = MK.CHECKS[code - 1]
                    c.rejected[reason] = c.rejected.get(reason, 0) + rl[code]
        return sent

    def _check(self, rec: npt.NDArray[np.int64], ticks: npt.NDArray[np.int64],
               prow: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_] | None:
        """Which delivered pairs pass every receiver check (the rest are counted); None
        if all pass. Compiled (:func:`cosim.net._medium_kernel.check`)."""
        codes = np.empty(rec.size, dtype=np.int8)
        bad = MK.check(ticks, prow, self.params, codes)
        if not bad:
            return None
        rej = self.counters.rejected
        for code, n in enumerate(np.bincount(codes, minlength=len(MK.CHECKS) + 1).tolist()):
            if code and n:
                reason = MK.CHECKS[code - 1]
                rej[reason] = rej.get(reason, 0) + n
        return np.asarray(codes == 0)

    def close(self) -> None:
        """Release what the medium holds: nothing here (a simulator in lock step ends its run)."""

    def lookahead_ticks(self) -> int:
        """The longest window a deployment can exchange beacons in and stay exact, ticks
        (>= 1): the smallest send-to-visible distance, or with a MAC what it allows
        (:func:`cosim.net.access.lookahead_ticks`)."""
        if self.access is not None:
            return self.access.lookahead_ticks()
        return max(1, first_tick_py(self.radio.params.delay.min, self.dt))

    def summary(self) -> dict[str, Any] | None:
        """The raw counters of ``summary.json``'s ``medium`` section (None: no MAC and no
        shadowing, no section): the MAC's (:meth:`cosim.net.access.Access.summary`), the
        pairs the radio decided and those it lost to outage."""
        if self.access is None and self.shadow is None:
            return None
        out: dict[str, Any] = self.access.summary() if self.access is not None else {"mac": "none"}
        out["shadowing_db"] = self.shadow.params.sigma_db if self.shadow is not None else 0.0
        out["pairs_decided"] = self.decided
        out["pairs_outage"] = self.counters.lost["outage"]
        return out
