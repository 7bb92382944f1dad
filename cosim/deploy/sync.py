"""The transport of an agent process: conservative windows over zenoh.

Time is cut into windows of ``W`` ticks, ``W`` at most the lookahead
``L = medium.lookahead_ticks()`` (the smallest send-to-visible distance). A beacon
sent in window ``[T, T + W)`` is first visible at tick ``T + L`` or later, so no
process needs it before the window is over: during a window each process runs
its agents on what it already holds, and at the window's end (the *boundary*)

1. publishes every beacon its agents sent in the window, one put (a
   :data:`cosim.net.wire.BATCH`) on ``cosim/<run>/win/<proc>``;
2. waits for the coordinator's aggregate of that window on ``cosim/<run>/sync``
   (every live process's batch, once all have arrived): the barrier;
3. decides, for the agents it hosts, the fate of every beacon of the window (its
   own and the others'), one send tick after another with its agents' true
   positions at that tick (kept during the window), exactly the draws of the
   in-process transport; the delivered ones go to the ring by visible tick.

No process starts window ``w + 1`` before every process has finished window
``w``. Every wait is bounded (``timeout_s``); the coordinator's liveliness
token going away ends the wait at once.
"""

from __future__ import annotations

import itertools
import math
import os
import queue
import signal
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.config.errors import ConfigError
from cosim.deploy import protocol as P
from cosim.model.beacon import ORIGIN
from cosim.net import auth, wire, zsession
from cosim.net.medium import Medium
from cosim.net.transport import Hosting, Rows


@dataclass
class SyncStats:
    """Where an agent process's wall time goes, and real-time misses."""

    windows: int = 0
    wait_s: float = 0.0  #: blocked at boundaries waiting for the aggregate, s
    decide_s: float = 0.0  #: decoding, validating and deciding fates, s
    pace_s: float = 0.0  #: sleeping to follow the wall clock (real time), s
    missed_ticks: int = 0  #: ticks that started after their real-time deadline
    late: int = 0  #: delivered pairs whose batch arrived after their visible tick's deadline
    max_lag_s: float = 0.0  #: largest lag behind the wall clock, s
    extra: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {"windows": self.windows, "wait_s": self.wait_s, "decide_s": self.decide_s,
                "pace_s": self.pace_s, "missed_ticks": self.missed_ticks, "late": self.late,
                "max_lag_s": self.max_lag_s, **self.extra}


@dataclass
class WindowPlan:
    """What the coordinator's start message fixes for this process."""

    proc: int
    procs: dict[int, list[int]]  #: every process's agents
    window_ticks: int
    total_ticks: int
    timeout_s: float
    status_ticks: int
    realtime: float | None = None  #: speed-up factor over the wall clock, or None (virtual time)
    die_after: int | None = None  #: crash fault: once this window's aggregate is here, the process dies
    resume_window: int = 0  #: a new life after a crash: windows before this one are replayed from the log


class ControlReader:
    """The coordinator's control messages (on ``cosim/<run>/ctl``) that this process
    may act on: the tag checks, the fields are those of the type, and once the
    process has taken its start, the message is of that coordinator's session with a
    count above the last one taken (a replay, even of a real message, is dropped as
    ``seq``). Whatever fails is counted by reason into :attr:`rejected`."""

    def __init__(self, ch: auth.Channel, rejected: dict[str, int]) -> None:
        self.ch = ch
        self.rejected = rejected
        self.session: str | None = None  #: the coordinator's, from the start taken
        self.seq = -1  #: count of the last message taken

    def adopt(self, start: dict[str, Any]) -> None:
        """Take the session (and count) of the coordinator whose ``start`` this process follows."""
        self.session, self.seq = start["session"], start["seq"]

    def read(self, payload: bytes) -> dict[str, Any] | None:
        """The message, or None (counted)."""
        msg = P.open_msg(self.ch, payload, P.CTL_TYPES, self.rejected)
        if msg is None or self.session is None:
            return msg
        if msg["session"] != self.session or msg["seq"] <= self.seq:
            wire.count(self.rejected, "seq")
            return None
        self.seq = msg["seq"]
        return msg


class WindowTransport(Hosting):
    """Hosts this process's agents; meets the others at every window boundary.

    ``batch_ch``, ``sync_ch``: the tags of its batches and of the coordinator's
    aggregates; ``ctl``: how it reads control messages."""

    name = "zenoh-deploy"

    def __init__(self, medium: Medium, session: Any, keys: zsession.Keys, plan: WindowPlan,
                 q: queue.SimpleQueue[zsession.Item], n_agents: int, dt: float, *,
                 batch_ch: auth.Channel, sync_ch: auth.Channel, ctl: ControlReader,
                 on_status: Callable[[int], None] | None = None) -> None:
        super().__init__(medium)
        import zenoh

        self.session = session
        self.keys = keys
        self.plan = plan
        self.q = q
        self.dt = dt
        self.run = wire.run_hash(keys.run_id)
        self.validator = wire.Validator(self.run, n_agents, dt, semantic=False)  # the medium checks the rest
        self.proc_of = np.full(n_agents, -1, dtype=np.int64)
        for p, ids in plan.procs.items():
            self.proc_of[np.asarray(ids, dtype=np.int64)] = p
        self.live: set[int] = set(plan.procs)
        self._plan_procs = np.array(sorted(plan.procs), dtype=np.int64)
        self._is_proc = np.zeros(n_agents, dtype=bool)  # by id: is it a process of the run?
        self._is_proc[[p for p in plan.procs if 0 <= p < n_agents]] = True
        self.stats = SyncStats()
        self.on_status = on_status
        self._batch_ch, self._sync_ch, self._ctl = batch_ch, sync_ch, ctl
        self._pub = session.declare_publisher(keys.win(plan.proc), congestion_control=zenoh.CongestionControl.BLOCK,
                                              express=True)
        self._w = 0  # window being run
        # true positions of the hosted agents at each send tick of the window being run
        self._hist = np.zeros((plan.window_ticks, 0, 2))
        self._kept = 0  # ticks of the window kept in _hist (from its first)
        self._rows: list[tuple[float, ...]] = []
        self._agg: dict[int, tuple[bytes, float]] = {}  # window -> (aggregate, wall arrival)
        self._sent: tuple[int, bytes] | None = None  # (window, entries) of the last batch published
        self._hold_until = 0.0  # time.monotonic() until which the coordinator asked to wait longer
        self._stop: tuple[int, str] | None = None  # (window, reason)
        self._done = False
        self._next_status = 0
        self._last_status = time.perf_counter()
        self._t0: float | None = None  # perf_counter at tick 0 (real time)
        self._step = 0.0  # wall seconds per tick (real time)
        self.last_rows: dict[int, tuple[float, ...]] = {}  # latest beacon per hosted agent
        self.replay: dict[int, bytes] = {}  #: a new life: the logged aggregate of each window to replay

    # -- set-up ------------------------------------------------------------------------
    def attach(self, ids: Sequence[int], state: Rows) -> None:
        super().attach(ids, state)
        self._hist = np.zeros((self.plan.window_ticks, self._ids.size, 2))
        mine = set(self.plan.procs[self.plan.proc])
        if set(self._ids.tolist()) != mine:
            raise P.DeployError(f"process {self.plan.proc} hosts {sorted(self._ids.tolist())}, "
                                f"the plan says {sorted(mine)}")

    def start_clock(self, t0_wall: float | None) -> None:
        """Start real-time pacing: tick 0 begins at wall time ``t0_wall`` (``time.time()``)."""
        if self.plan.realtime is not None and t0_wall is not None:
            self._t0 = time.perf_counter() + (t0_wall - time.time())
            self._step = self.dt / self.plan.realtime

    def _t0_or_now(self) -> float:
        return self._t0 if self._t0 is not None else time.perf_counter()

    # -- Transport ---------------------------------------------------------------------
    def broadcast(self, row: tuple[float, ...]) -> None:
        origin = int(row[ORIGIN])
        self._rows.append(row)  # encoded at the window's end, all at once
        self.last_rows[origin] = row

    def before_tick(self, tick: int) -> None:
        if tick > 0:
            self._keep_positions(tick - 1)  # true positions at send time tick - 1
        if self._t0 is not None:
            self._pace_tick(tick)
        if tick > 0 and tick % self.plan.window_ticks == 0:
            self._boundary(tick)
        self.ring.open(tick)

    def flush(self) -> None:
        """At the horizon: the last window's exchange (once); otherwise nothing."""
        if self._done or self._stop_now():
            return
        if self._kept or self._rows:
            end = self.plan.total_ticks
            if self._kept < end - self._w * self.plan.window_ticks:
                self._keep_positions(end - 1)
            self._boundary(end, last=True)
        self._done = True

    def _keep_positions(self, tick: int) -> None:
        """Keep the hosted agents' true positions at ``tick`` (a tick of the window being run)."""
        k = tick - self._w * self.plan.window_ticks
        self._hist[k] = self.positions()
        self._kept = k + 1


    def close(self) -> None:
        self._pub.undeclare()

    # -- the boundary ------------------------------------------------------------------
    def _boundary(self, tick: int, last: bool = False) -> None:
        w = self._w
        start = w * self.plan.window_ticks
        if self._stop is not None and self._stop[0] <= w:
            raise P.StopRun(tick, self._stop[1])
        if self._rows:
            rows = np.array(self._rows, dtype=np.float64).reshape(len(self._rows), -1)
        else:  # none sent (its agents are down): nothing to reshape
            rows = np.empty((0, wire.ROW_WIDTH))
        alone = len(self.live) <= 1  # nobody else to meet: no batch, no barrier
        replaying = w < self.plan.resume_window  # a new life catching up: its batches went out before
        if not alone and not replaying:
            head = wire.BATCH.pack(wire.MAGIC, wire.VERSION, wire.KIND_BATCH, self.run, self.plan.proc, 0,
                                   w, start, tick, rows.shape[0])
            body = wire.encode_entries(rows, self.run)
            self._sent = (w, body)  # the aggregate of w must hold exactly this
            self._pub.put(self._batch_ch.seal(head + body))
        self._rows.clear()
        remote = np.empty((0, wire.ROW_WIDTH))
        arrived = time.perf_counter()
        if replaying:
            agg = self.replay.pop(w, None)
            if agg is None:
                raise P.DeployError(f"process {self.plan.proc}: the log to replay has no window {w}")
            remote = self._decode(agg, w, start, tick)
        elif alone:
            self._poll()  # control messages (stop) still count when alone
        else:
            t = time.perf_counter()
            got = self._wait_aggregate(w, tick)
            self.stats.wait_s += time.perf_counter() - t
            if got is not None:
                agg, arrived = got
                if w == self.plan.die_after:
                    self._die()
                remote = self._decode(agg, w, start, tick)
        t = time.perf_counter()
        self._decide(rows, remote, start, tick, arrived)
        self.stats.decide_s += time.perf_counter() - t
        self.stats.windows += 1
        self._w = w + 1
        now = time.perf_counter()
        if replaying:
            return
        if tick >= self._next_status or last or now - self._last_status > 1.0:  # and a heartbeat
            self._next_status = tick + self.plan.status_ticks
            self._last_status = now
            if self.on_status is not None:
                self.on_status(tick)

    def _die(self) -> None:
        """A crash fault of a hosted agent, in a deployment: the aggregate of the window
        of the crash is here (so the others have this process's last batch), and the
        process dies at once, as a real crash: SIGKILL, nothing flushed or closed."""
        os.kill(os.getpid(), signal.SIGKILL)

    def _stop_now(self) -> bool:
        self._poll()
        return self._stop is not None and self._stop[0] <= self._w

    def _wait_aggregate(self, w: int, tick: int) -> tuple[bytes, float] | None:
        """Block until the aggregate of window ``w`` is here (bounded); None if this
        process is left alone meanwhile (the others lost)."""
        deadline = time.monotonic() + self.plan.timeout_s
        while w not in self._agg:
            if len(self.live) <= 1:
                return self._agg.pop(w, None)
            if self._stop is not None and self._stop[0] <= w:
                raise P.StopRun(tick, self._stop[1])
            left = max(deadline, self._hold_until) - time.monotonic()
            if left <= 0:
                raise P.DeployError(
                    f"process {self.plan.proc}: no aggregate of window {w} (ticks up to {tick}) on "
                    f"{self.keys.sync} within {self.plan.timeout_s:g} s; the coordinator or another "
                    f"process is stuck (see deploy.timeout_s)")
            try:
                item = self.q.get(timeout=left)
            except queue.Empty:
                continue
            self._handle(item)
        return self._agg.pop(w)

    def _poll(self) -> None:
        zsession.drain(self.q, self._handle)

    def _handle(self, item: zsession.Item) -> None:
        tag, key, payload, arrived = item
        if tag == "sync":
            if len(self.live) <= 1:
                return  # alone: aggregates are of no use
            rej = self.medium.counters.foreign
            body = self._sync_ch.open(payload)  # the tag first: nothing unauthenticated is read
            if body is None:
                wire.count(rej, "mac")
                return
            payload = body
            head = wire.aggregate_header(payload, rej, self.run)
            if head is None:
                return
            if self._aggregate_ok(payload, head, rej):
                self._agg[head.window] = (payload, arrived)
        elif tag == "ctl":
            msg = self._ctl.read(payload)
            if msg is not None:
                self.control(msg)
        elif tag == "live":
            if key == self.keys.alive("coordinator") and payload == b"-":
                raise P.DeployError(f"process {self.plan.proc}: the coordinator went away "
                                    f"(its liveliness token {key} was dropped)")

    def _aggregate_ok(self, payload: bytes, head: wire.AggregateHeader, rej: dict[str, int]) -> bool:
        """Whether an aggregate (its header read) can be the coordinator's one for the
        window this process waits for; if not, counted by reason.

        The only aggregate a process can use is that of the window whose batch it has
        just published (the coordinator publishes it only once it holds that batch),
        and it must hold that batch exactly: a forged aggregate for another window,
        a second one for this window, or one without this process's batch as it was
        sent is dropped (``window``, ``proc``, ``part``)."""
        w = self._w
        if self._sent is None or self._sent[0] != w or head.window != w or w in self._agg:
            wire.count(rej, "window")
            return False
        if (head.start_tick, head.end_tick) != P.window_span(w, self.plan.total_ticks, self.plan.window_ticks):
            wire.count(rej, "window")
            return False
        parts = wire.aggregate_parts(payload, head, rej)
        if parts is None:
            return False
        procs, counts, off = parts
        if procs.size and (not (procs[1:] > procs[:-1]).all() or not np.isin(procs, self._plan_procs).all()):
            wire.count(rej, "proc")
            return False
        mine = np.flatnonzero(procs == self.plan.proc)
        body = self._sent[1]
        if mine.size != 1 or int(counts[mine[0]]) * wire.ENTRY_SIZE != len(body):
            wire.count(rej, "part")
            return False
        at = off + int(counts[:mine[0]].sum()) * wire.ENTRY_SIZE
        if payload[at:at + len(body)] != body:
            wire.count(rej, "part")
            return False
        return True

    def control(self, msg: dict[str, Any]) -> None:
        """Act on a control message from the coordinator."""
        t = msg.get("type")
        if t == "hold":  # the coordinator waits for a process (a restart): wait longer
            self._hold_until = time.monotonic() + self.plan.timeout_s
        elif t == "stop":
            if self._stop is None or msg["window"] < self._stop[0]:
                self._stop = (msg["window"], msg["reason"])
        elif t == "lost":
            self.live.discard(msg["proc"])
            if msg["proc"] == self.plan.proc:
                raise P.DeployError(f"process {self.plan.proc} was evicted by the coordinator: {msg['reason']}")
        elif t == "abort":
            raise P.DeployError(f"the coordinator aborted the run: {msg['reason']}")

    def _decode(self, agg: bytes, w: int, start: int, end: int) -> Rows:
        """Valid beacons of the other processes in the aggregate of window ``w``."""
        rej = self.validator.tally(self.medium.counters)
        return self.validator.aggregate(agg, rej, self.plan.proc, self._is_proc, self.proc_of, w, start, end)

    def _decide(self, local: Rows, remote: Rows, start: int, end: int, arrived: float) -> None:
        """Fates of the window's beacons for the hosted agents: each beacon with its
        receivers' true positions at its send tick, the send ticks in order, in one
        call of the medium for the whole window."""
        rows = np.concatenate((local, remote)) if remote.shape[0] else local
        kept, self._kept = self._kept, 0
        if rows.shape[0] == 0 and self.medium.access is None:  # a MAC is advanced at every window
            return
        if kept != end - start:  # pragma: no cover - every send tick of the window is kept
            raise P.DeployError(f"positions kept for {kept} of the ticks of window [{start}, {end})")
        one_tick = end - start == 1
        if remote.shape[0]:
            org = rows[:, ORIGIN]
            keys = (rows[:, 1], org) if one_tick else (rows[:, 1], org, rows[:, 2])
            rows = rows[np.lexsort(keys)]  # (tick,) origin, seq
        at = rows[:, 2].astype(np.int64) - start  # each beacon's send tick in the window
        rec, vis, prow = self.medium.deliver(rows, self._ids, self._hist[:end - start], at, span=(start, end))
        self._file(rec, vis, prow, arrived, by_send_tick=not one_tick)

    def _file(self, rec: npt.NDArray[np.int64], vis: npt.NDArray[np.int64], prow: Rows, arrived: float,
              by_send_tick: bool = False) -> None:
        """Into the ring (one send tick at a time, as the in-process transport files
        them); count the late ones in real time."""
        if rec.size == 0:
            return
        if by_send_tick:
            st = prow[:, 2]
            if st[0] != st[-1] or (st != st[0]).any():
                order = np.argsort(st, kind="stable")
                rec, vis, prow, st = rec[order], vis[order], prow[order], st[order]
                cut = np.flatnonzero(st[1:] != st[:-1]) + 1
                for a, b in itertools.pairwise([0, *cut.tolist(), rec.size]):
                    self.ring.add(rec[a:b], vis[a:b], prow[a:b])
            else:
                self.ring.add(rec, vis, prow)
        else:
            self.ring.add(rec, vis, prow)
        if self._t0 is not None:
            late = int((self._t0 + vis * self._step < arrived).sum())
            if late:
                self.stats.late += late
                self.medium.counters.late += late

    # -- real time ----------------------------------------------------------------------
    def _pace_tick(self, tick: int) -> None:
        """Sleep until tick ``tick`` is due; count it missed if it starts after its end."""
        step = self._step
        due = self._t0_or_now() + tick * step
        now = time.perf_counter()
        if tick % self.plan.window_ticks == 0 and now < due:
            t = now
            time.sleep(due - now)  # pacing to the wall clock, not waiting for a signal
            self.stats.pace_s += time.perf_counter() - t
        elif now > due + step:
            self.stats.missed_ticks += 1
            self.stats.max_lag_s = max(self.stats.max_lag_s, now - due)


def window_ticks(medium: Medium, dt: float, lookahead_ms: float) -> int:
    """The window, ticks: the lookahead ``L`` by default (``lookahead_ms = 0``); a
    given one must be a whole number of ticks and at most ``L``."""
    la = medium.lookahead_ticks()
    if not (math.isfinite(lookahead_ms) and lookahead_ms >= 0):
        raise ConfigError(f"--lookahead-ms must be a number of ms >= 0 (0: the smallest packet delay), "
                          f"got {lookahead_ms!r}")
    if lookahead_ms == 0:
        return la
    w = lookahead_ms * 1e-3 / dt
    n = round(w)
    if n < 1 or abs(w - n) > 1e-6 * max(w, 1.0):
        raise ConfigError(f"lookahead {lookahead_ms:g} ms (--lookahead-ms or deploy.lookahead_ms) is not a "
                          f"whole number (>= 1) of ticks of sim.dt = {dt:g} s")
    if n > la and medium.access is not None:
        why = {"csma": "a frame's fate is known only once its transmission has ended, at any tick",
               "tdma": "a frame is final when its slot begins, and visible tx_offset + airtime later"}
        kind = medium.access.kind
        raise ConfigError(
            f"lookahead {lookahead_ms:g} ms (--lookahead-ms or deploy.lookahead_ms, {n} ticks) is longer than "
            f"radio.mac.kind = {kind!r} guarantees ({la} tick(s) from final to visible: {why[kind]}): a packet "
            f"could then become visible inside the window it was final in, before the others have it "
            f"(causality). Use at most {la * dt * 1e3:g} ms")
    if n > la:
        dmin = medium.radio.params.delay.min
        raise ConfigError(
            f"lookahead {lookahead_ms:g} ms (--lookahead-ms or deploy.lookahead_ms, {n} ticks) is longer than "
            f"the smallest packet delay "
            f"({dmin * 1e3:g} ms, {la} tick(s) from send to visible): a packet could then become visible "
            f"inside the window it was sent in, before the others have it (causality). Use at most "
            f"{la * dt * 1e3:g} ms, or raise the minimum delay (e.g. radio.latency_ms)")
    return n

