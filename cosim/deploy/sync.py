"""The transport of an agent process: conservative windows, batches exchanged peer to peer.

Time is cut into windows (:mod:`cosim.deploy.schedule`: as long as the smallest
send-to-visible distance and the beacon schedule allow), so that a beacon sent in a
window is first visible after it: during a window each process runs its agents on
what it already holds, and at the window's end (the *boundary*) it

1. publishes every beacon its agents sent in the window, one put (a
   :data:`cosim.net.wire.BATCH`) on ``cosim/<run>/win/<proc>``;
2. waits for the batch of that window of every other process expected to send one
   (:mod:`cosim.deploy.peers`), which each publishes the same way: that is the
   barrier, without anyone in the middle;
3. decides, for the agents it hosts, the fate of every beacon of the window (its
   own and the others'), one send tick after another with its agents' true
   positions at that tick (kept during the window), exactly the draws of the
   in-process transport; the delivered ones go to the ring by visible tick.

No process starts window ``w + 1`` before every process has finished window ``w``.
The coordinator is not on this path: it admits the processes, watches them (they
send a status every ``status_ticks`` and, while waiting, a heartbeat every 0.5 s),
tells them of losses, new lives and stops, and takes the results. A stop is agreed
through the batches: a process asked to stop flags its next batch, and every
process stops at the boundary of the first window whose batches carry the flag.
Every wait is bounded (the plan's ``timeout_s``: 2T + 5 s for T = ``deploy.timeout_s``,
the spec's ``deploy.process_wait_s``); the coordinator's liveliness token going
away (and none left on its key: :func:`coordinator_gone`), or its statuses stopping for
that long, ends the run here.
"""

from __future__ import annotations

import itertools
import os
import queue
import signal
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.deploy import protocol as P
from cosim.deploy.control import ControlReader, coordinator_gone
from cosim.deploy.external import ExternalLink
from cosim.deploy.peers import Peers
from cosim.deploy.plan import SyncStats, WindowPlan
from cosim.deploy.realtime import WARM_MARGIN_S, WindowPacer, warm_path
from cosim.model.beacon import ORIGIN
from cosim.net import _medium_kernel as MK
from cosim.net import auth, wire, wire_check, zsession
from cosim.net.medium import Medium
from cosim.net.transport import Hosting, Outbox, Rows
from cosim.sim.pacing import SPIN_S

HEARTBEAT_S = 0.5  #: a process waiting at a boundary says it is alive this often, s (wall)


class WindowTransport(Hosting):
    """Hosts this process's agents; meets the others at every window boundary.

    ``batch_ch``: the tags of its own batches; ``peers``: the others' batches;
    ``ctl``: how it reads control messages; ``coord_ch``: the tags of the
    coordinator's statuses (its heartbeat)."""

    name = "zenoh-deploy"
    hosts_external = True  #: it can host an external agent's slot (:mod:`cosim.deploy.external`)

    def __init__(self, medium: Medium, session: Any, keys: zsession.Keys, plan: WindowPlan,
                 q: zsession.ItemQueue, n_agents: int, dt: float, *,
                 batch_ch: auth.Channel, peers: Peers, ctl: ControlReader, coord_ch: auth.Channel | None = None,
                 on_status: Callable[[int], None] | None = None) -> None:
        super().__init__(medium)
        import zenoh

        self.session = session
        self.keys = keys
        self.plan = plan
        self.windows = plan.schedule
        self.q = q
        self.dt = dt
        self.run = wire.run_hash(keys.run_id)
        self.validator = wire_check.Validator(self.run, n_agents, dt, semantic=False)  # the medium checks the rest
        self.proc_of = np.full(n_agents, -1, dtype=np.int64)
        for p, ids in plan.procs.items():
            self.proc_of[np.asarray(ids, dtype=np.int64)] = p
        self._is_proc = np.zeros(n_agents, dtype=bool)  # by id: is it a process of the run?
        self._is_proc[[p for p in plan.procs if 0 <= p < n_agents]] = True
        self.peers = peers
        self.stats = SyncStats()
        self.on_status = on_status
        self._batch_ch, self._ctl, self._coord_ch = batch_ch, ctl, coord_ch
        # to the others alone: this process's own channel of batches (cosim.deploy.inbox) holds theirs only
        self._pub = session.declare_publisher(keys.win(plan.proc), congestion_control=zenoh.CongestionControl.BLOCK,
                                              express=True, allowed_destination=zenoh.Locality.REMOTE)
        self._w = 0  # window being run
        self._ends = self.windows.ends.tolist()  # window w + 1 is ticks [_ends[w], _ends[w + 1])
        self._start, self._end = self.windows.span(0) if len(self.windows) else (0, 0)
        # true positions of the hosted agents at each send tick of the window being run
        self._hist = np.zeros((max(self.windows.longest, 1), 0, 2))
        self._kept = 0  # ticks of the window kept in _hist (from its first)
        self._outbox = Outbox()  # what the hosted agents sent in this window
        self._sent: tuple[int, bytes] = (-1, b"")  # (window, payload) of the last batch published
        self._hold_until = 0.0  # time.monotonic() until which the coordinator asked to wait longer
        self._stop_reason: str | None = None  # the coordinator asked to stop: flag the next batch
        self._stop_by = len(self.windows)  # stop at this window's boundary at the latest
        self._done = False
        self._next_status = 0
        self._last_status = time.perf_counter()
        self._coord_seen = time.monotonic()  # the coordinator's last status (or the start)
        self._coord_beat = -1
        self._t0: float | None = None  # perf_counter at tick 0 (real time)
        self._step = 0.0  # wall seconds per tick (real time)
        self.pacer: WindowPacer | None = None  #: real time: the schedule every window starts on (from the go)
        self._last: dict[int, tuple[float, ...]] = {}  # latest beacon per hosted agent (as of _sends filed)
        self._sends: list[tuple[float, ...] | Rows] = []  # handed over since: filed into _last when asked
        # the pairs of the boundary just decided, all visible at the tick about to open: filed and
        # opened in one step (DeliveryRing.file_and_open) unless something reads the ring before
        self._filed: tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], Rows] | None = None
        self.replay: dict[int, bytes] = {}  #: a new life: the logged aggregate of each window to replay
        self.external: dict[str, ExternalLink] = {}  #: the links of hosted external agents, by beacon key

    # -- set-up ------------------------------------------------------------------------
    def in_space(self) -> None:
        """The agents are in space: the batches' entries carry the altitude (:data:`wire.SPACE`),
        the positions kept for the medium too."""
        super().in_space()
        v = self.validator
        self.validator = wire_check.Validator(v.run, v.n_agents, v.dt, semantic=False, dims=3)

    def attach(self, ids: Sequence[int], state: Rows) -> None:
        super().attach(ids, state)
        self._hist = np.zeros((max(self.windows.longest, 1), self._ids.size, self.dims))
        mine = set(self.plan.procs[self.plan.proc])
        if set(self._ids.tolist()) != mine:
            raise P.DeployError(f"process {self.plan.proc} hosts {sorted(self._ids.tolist())}, "
                                f"the plan says {sorted(mine)}")

    def start_clock(self, t0_wall: float | None) -> None:
        """The run starts (the coordinator's go); with real-time pacing tick 0 begins at
        wall time ``t0_wall`` (``time.time()``)."""
        self._coord_seen = time.monotonic()
        for link in self.external.values():
            link.go()
        if self.plan.realtime is not None and t0_wall is not None:
            self._t0 = time.perf_counter() + (t0_wall - time.time())
            self._step = self.dt / self.plan.realtime
            self.pacer = WindowPacer(self.dt, self.plan.realtime, self._t0, spin_s=SPIN_S)
            warm_path(self.session, self.keys.warm(self.plan.proc), self._t0 - WARM_MARGIN_S)

    # -- Transport ---------------------------------------------------------------------
    def broadcast(self, row: tuple[float, ...]) -> None:
        self._outbox.add(row)  # encoded at the window's end, all at once
        self._sends.append(row)

    def broadcast_rows(self, rows: Rows) -> None:
        """Beacons at once (``(m, WIDTH)`` rows, one per agent): kept as they are till the
        window's end."""
        if not rows.shape[0]:
            return
        self._outbox.add_rows(rows)
        self._sends.append(rows)
        if len(self._sends) > 256:  # statuses far apart: file now and then, not only when asked
            self._file_sends()

    def _file_sends(self) -> None:
        """The beacons handed over since the last call into the latest per agent, in order."""
        for s in self._sends:
            if isinstance(s, tuple):
                self._last[int(s[ORIGIN])] = s
            else:
                for row in s.tolist():
                    self._last[int(row[ORIGIN])] = tuple(row)
        self._sends.clear()

    def last_row(self, agent: int) -> tuple[float, ...] | None:
        """The latest beacon hosted ``agent`` sent (None: none yet)."""
        if self._sends:
            self._file_sends()
        return self._last.get(agent)

    def before_tick(self, tick: int) -> None:
        if tick > 0:
            self._keep_positions(tick - 1)  # true positions at send time tick - 1
            if tick == self._end:
                self._boundary(tick, opening=True)  # at once: the exchange is done in the slack before the
                # next window is due
        if tick >= self._next_status:  # before the wait: once due, a window's ticks run at once
            self._status(tick)
        if self.pacer is not None and tick == self._start:
            self.pacer.begin(tick)  # a window starts when it is due
        filed = self._filed
        if filed is None:
            self.ring.open(tick)
        else:
            self._filed = None
            self.ring.file_and_open(*filed, tick)

    def _file_pending(self) -> None:
        """The pairs of the boundary just decided into the ring now (something reads it)."""
        if self._filed is not None:
            self.ring.add(*self._filed)
            self._filed = None

    def flush(self) -> None:
        """At the horizon: the last window's exchange (once); otherwise nothing."""
        self._file_pending()
        if self._done:
            return
        self._done = True
        if self._w < len(self.windows):
            if self._kept < self._end - self._start:
                self._keep_positions(self._end - 1)
            self._boundary(self._end, last=True)

    def stop(self, reason: str) -> None:
        """Stop the run at the end of this window (a hosted agent's component failed): the
        window's batch, sent by :meth:`flush`, carries :data:`cosim.net.wire.FLAG_STOP`,
        so every process stops at the same boundary instead of waiting for the next."""
        self._stop_reason = self._stop_reason or reason

    def _keep_positions(self, tick: int) -> None:
        """Keep the hosted agents' true positions at ``tick`` (a tick of the window being run)."""
        k = tick - self._start
        self._hist[k] = self.positions()
        self._kept = k + 1

    def close(self) -> None:
        self._pub.undeclare()

    def _status(self, tick: int, heartbeat: bool = False) -> None:
        """A status at ``tick`` (on the schedule, or a heartbeat), unless replaying."""
        if self._w < self.plan.resume_window:
            return
        self._file_pending()  # a status counts what is in flight
        if not heartbeat:
            self._next_status = tick + self.plan.status_ticks
        self._last_status = time.perf_counter()
        if self.on_status is not None:
            self.on_status(tick)

    # -- the boundary ------------------------------------------------------------------
    def _halt(self, tick: int, reason: str) -> P.StopRun:
        self._done = True
        return P.StopRun(tick, reason)

    def _boundary(self, tick: int, last: bool = False, opening: bool = False) -> None:
        """The exchange and the decisions of window ``w`` ending at ``tick``; ``opening``: the
        ring opens ``tick`` next (so the pairs visible at it may wait for it, see ``_filed``)."""
        w, start = self._w, self._start
        if self._stop_by <= w:
            raise self._halt(tick, self._stop_reason or "the coordinator stopped the run")
        replaying = w < self.plan.resume_window  # a new life catching up: its batches went out before
        if self.external and not replaying:
            self._external_sends(start, tick)
        width = self.validator.layout.width
        rows = self._outbox.take() if self._outbox else np.empty((0, width))
        remote = np.empty((0, width))
        if self.pacer is not None and not replaying:  # its ticks are computed: in time or late
            self.pacer.computed(start, tick)
        arrived = time.perf_counter()
        if replaying:
            agg = self.replay.pop(w, None)
            if agg is None:
                raise P.DeployError(f"process {self.plan.proc}: the log to replay has no window {w}")
            remote = self._decode(agg, w, start, tick)
        else:
            self._poll()
            self._check_coordinator(time.monotonic())
            if self.peers.expected(w):
                remote, arrived = self._exchange(rows, w, tick)
            else:  # alone: nobody to wait for or to agree with
                if self.peers.logged(w):
                    self._publish(rows, w, tick, 0)
                if self._stop_reason is not None:
                    raise self._halt(tick, self._stop_reason)
        t = time.perf_counter()
        self._decide(rows, remote, start, tick, arrived, opening)
        self.stats.decide_s += time.perf_counter() - t
        self.stats.windows += 1
        if self.pacer is not None and not replaying:
            self.pacer.worked(start, tick)
            st = self.pacer.stats()
            self.stats.pace_s, self.stats.missed_ticks = st.pop("pace_s"), st.pop("missed_ticks")
            self.stats.max_lag_s = st.pop("max_lag_s")
            self.stats.extra.update(st)  # unpaced_rtf, slow
        self._w = w + 1
        if self._w < len(self.windows):
            self._start, self._end = self._ends[w], self._ends[w + 1]
        if not replaying and (last or time.perf_counter() - self._last_status > 1.0):
            self._status(tick, heartbeat=True)

    def _external_sends(self, start: int, tick: int) -> None:
        """The hosted external agents' beacons of the window ending at ``tick`` (the rule of
        :meth:`cosim.deploy.external.ExternalLink.take`); a silent one fails the process."""
        self._poll()
        for link in self.external.values():
            link.check_silence()
            for row in link.take(start, tick):
                self.broadcast(tuple(row.tolist()))

    def _exchange(self, rows: Rows, w: int, tick: int) -> tuple[Rows, float]:
        """Publish this window's batch, gather the others'; their beacons and when the last came."""
        flags = wire.FLAG_STOP if self._stop_reason is not None else 0
        start = self._start
        self._publish(rows, w, tick, flags)
        if not self.peers.complete(w):
            t = time.perf_counter()
            self._wait(w, tick, lambda: self.peers.complete(w),
                       lambda: f"a batch of window {w} (ticks {start} to {tick}) from process(es) "
                               f"{self.peers.missing(w)} on {self.keys.win('<p>')}")
            self.stats.wait_s += time.perf_counter() - t
        if w == self.plan.die_after:
            self._die(w, tick)
        batches, theirs, arrived = self.peers.gather(w)
        if (flags | theirs) & wire.FLAG_STOP:
            raise self._halt(tick, self._stop_reason or "another process was asked to stop")
        agg = wire.encode_aggregate(batches, self.run, w, start, tick, lay=self.validator.layout)
        return self._decode(agg, w, start, tick), arrived

    def _publish(self, rows: Rows, w: int, tick: int, flags: int) -> None:
        """This process's batch of window ``w`` (ending at ``tick``)."""
        head = wire.BATCH.pack(wire.MAGIC, wire.VERSION, wire.KIND_BATCH, self.run, self.plan.proc, flags,
                               w, self._start, tick, rows.shape[0])
        self._sent = (w, self._batch_ch.seal(head + wire.encode_entries(rows, self.run)))
        self._pub.put(self._sent[1])

    def _wait(self, w: int, tick: int, done: Callable[[], bool], what: Callable[[], str]) -> None:
        """Take what comes until ``done()`` (bounded by ``timeout_s``, longer if the
        coordinator asks to hold), saying this process is alive every :data:`HEARTBEAT_S`."""
        now = time.monotonic()
        deadline = now + self.plan.timeout_s
        beat = now + HEARTBEAT_S
        while not done():
            if self._stop_by <= w:
                raise self._halt(tick, self._stop_reason or "the coordinator stopped the run")
            now = time.monotonic()
            self._check_coordinator(now)
            if now >= beat:
                self._status(tick, heartbeat=True)
                beat = now + HEARTBEAT_S
            left = max(deadline, self._hold_until) - now
            if left <= 0:
                raise P.DeployError(f"process {self.plan.proc}: no {what()} within {self.plan.timeout_s:g} s; "
                                    f"it or the coordinator is stuck (2 deploy.timeout_s + 5 s)")
            try:
                item = self.q.get(timeout=min(left, beat - now))
            except queue.Empty:
                continue
            self._handle(item)
            self._poll()  # whatever else came with it, before looking again

    def _die(self, w: int, tick: int) -> None:
        """A crash fault of a hosted agent, in a deployment: once every other process
        surely holds this process's batch of the window of the crash (each has sent its
        batch of the next window, which it could not do without it; or, after the
        last window, has had its results acknowledged), the process dies at once, as a
        real crash: SIGKILL, nothing flushed or closed."""
        nxt = w + 1
        if nxt < len(self.windows):
            self._wait(w, tick, lambda: all(self.peers.has(nxt, p) for p in self.peers.expected(nxt)),
                       lambda: f"batch of window {nxt} from every other process")
        else:
            self._wait(w, tick, lambda: all(p in self.peers.acked for p in self.peers.expected(w)),
                       lambda: "acknowledgement of every other process's results")
        os.kill(os.getpid(), signal.SIGKILL)

    def _check_coordinator(self, now: float) -> None:
        if now - self._coord_seen > self.plan.timeout_s:
            raise P.DeployError(
                f"process {self.plan.proc}: no word from the coordinator (its status every 0.5 s on "
                f"{self.keys.status('coordinator')}) within {self.plan.timeout_s:g} s; it is stuck or cut off "
                f"(2 deploy.timeout_s + 5 s)")

    def _poll(self) -> None:
        zsession.drain(self.q, self._handle)

    def _handle(self, item: zsession.Item) -> None:
        tag, key, payload, arrived = item
        if tag == "win":
            p = self.peers.proc_of(key)
            w = self.peers.take(p, payload, arrived, max(self._w, self.plan.resume_window))
            if w is not None and p is not None and w == self._sent[0] and self.peers.reborn(p, w):
                self._pub.put(self._sent[1])  # a new life listens now; what went before may have missed it
        elif tag == "ctl":
            msg = self._ctl.read(payload)
            if msg is not None:
                self.control(msg)
        elif tag == "coord":
            self._coordinator_status(payload)
        elif tag == "ext" and key in self.external:
            self.external[key].take_payload(payload, self.medium.counters.foreign)
        elif tag == "live":
            if coordinator_gone(self.session, self.keys, item, self.medium.counters.foreign):
                raise P.DeployError(f"process {self.plan.proc}: the coordinator went away "
                                    f"(its liveliness token {key} was dropped, and none is left there)")

    def _coordinator_status(self, payload: bytes) -> None:
        """The coordinator's status: proof that it is there, if authentic, of its session and newer."""
        if self._coord_ch is None:
            return
        msg = P.open_msg(self._coord_ch, payload, ("coordinator",), self.medium.counters.foreign)
        if msg is None:
            return
        if msg["session"] != self._ctl.session or msg["beat"] <= self._coord_beat:
            wire.count(self.medium.counters.foreign, "seq")
            return
        self._coord_beat = msg["beat"]
        self._coord_seen = time.monotonic()

    def control(self, msg: dict[str, Any]) -> None:
        """Act on a control message from the coordinator."""
        t = msg.get("type")
        me = self.plan.proc
        if t == "hold":  # the coordinator waits for a process (a restart): wait longer
            self._hold_until = time.monotonic() + self.plan.timeout_s
        elif t == "stop":
            self._stop_reason = self._stop_reason or msg["reason"]
            self._stop_by = min(self._stop_by, msg["window"])
        elif t == "lost":
            self.peers.lose(msg["proc"])
            if msg["proc"] == me:
                raise P.DeployError(f"process {me} was evicted by the coordinator: {msg['reason']}")
        elif t == "restart" and msg["proc"] != me:
            self.peers.new_life(msg["proc"], msg["life"], msg["instances"].get(str(msg["proc"]), ""))
            # published before the new life listened: again (and again once its first batch
            # shows it listens: this message and its subscriber come by different paths)
            if self._sent[0] == msg["resume_window"]:
                self._pub.put(self._sent[1])
        elif t == "ack":
            self.peers.acked.add(msg["proc"])
        elif t == "abort":
            raise P.DeployError(f"the coordinator aborted the run: {msg['reason']}")

    def _decode(self, agg: bytes, w: int, start: int, end: int) -> Rows:
        """Valid beacons of the other processes in the aggregate of window ``w``."""
        rej = self.validator.tally(self.medium.counters)
        return self.validator.aggregate(agg, rej, self.plan.proc, self._is_proc, self.proc_of, w, start, end)

    def _decide(self, local: Rows, remote: Rows, start: int, end: int, arrived: float, opening: bool = False
                ) -> None:
        """Fates of the window's beacons for the hosted agents: each beacon with its
        receivers' true positions at its send tick, the send ticks in order, in one
        call of the medium for the whole window."""
        kept, self._kept = self._kept, 0
        if local.shape[0] == 0 and remote.shape[0] == 0 and self.medium.access is None:  # a MAC is advanced
            return  # at every window
        if kept != end - start:  # pragma: no cover - every send tick of the window is kept
            raise P.DeployError(f"positions kept for {kept} of the ticks of window [{start}, {end})")
        one_tick = end - start == 1
        if remote.shape[0]:  # in (tick, origin, seq) order, each beacon's send tick in the window
            m = local.shape[0] + remote.shape[0]
            rows, at = np.empty((m, local.shape[1])), np.empty(m, dtype=np.int64)
            MK.window_rows(local, remote, ORIGIN, start, rows, at)
        else:
            rows, at = local, local[:, 2].astype(np.int64) - start
        rec, vis, prow = self.medium.deliver(rows, self._ids, self._hist[:end - start], at, span=(start, end))
        self._file(rec, vis, prow, arrived, by_send_tick=not one_tick, opening=opening)

    def _file(self, rec: npt.NDArray[np.int64], vis: npt.NDArray[np.int64], prow: Rows, arrived: float,
              by_send_tick: bool = False, opening: bool = False) -> None:
        """Into the ring (one send tick at a time, as the in-process transport files
        them; with ``opening``, a single send tick is kept for the ring's next opening,
        :attr:`_filed`); count the late ones in real time."""
        if rec.size == 0:
            return
        if opening and not by_send_tick:
            self._filed = (rec, vis, prow)
        elif by_send_tick:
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
