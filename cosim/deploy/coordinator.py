"""The coordinator of a deployed run (``cosim coordinator``; ``cosim deploy`` runs one).

It holds the configuration, lets the agent processes join, is the barrier of the
conservative synchronization, watches liveliness, and writes the outputs:

1. **join**: agent processes say hello with their agents; once every agent of the
   scenario is hosted exactly once it sends ``start`` (the resolved configuration,
   the processes, the window) until each process is ``ready``, then ``go``;
2. **run**: for every window it gathers one batch per live process
   (``cosim/<run>/win/<p>``) and publishes them together as one aggregate on
   ``cosim/<run>/sync``; that aggregate is what lets every process cross the
   window's boundary;
3. **loss**: a process whose liveliness token goes (or that sends nothing for
   ``deploy.timeout_s``) is lost. ``deploy.on_agent_loss = "continue"``: the
   windows go on without it (its agents' links time out); ``"stop"``: the
   others stop at the end of the current window and report what they computed;
4. **gather**: each process sends its recordings and counters; they are merged
   (:mod:`cosim.deploy.merge`) into the very :class:`cosim.kernel.Result` an
   in-process run gives, plus ``summary["deploy"]`` (and ``summary["realtime"]``).
"""

from __future__ import annotations

import queue
import secrets
import socket
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim import build, config, wire, zsession
from cosim.deploy import protocol as P
from cosim.deploy.sync import window_ticks
from cosim.kernel import Result

Cfg = dict[str, dict[str, Any]]
Progress = Callable[[int, int, float], None]  # (tick reached, total ticks, wall seconds)
Log = Callable[[str], None]


def _nolog(_: str) -> None:
    return None


@dataclass
class ProcInfo:
    proc: int
    agents: list[int]
    pid: int | None = None
    host: str | None = None
    nonce: str | None = None  #: the process's nonce (from its hello): its later messages must carry it
    life: int = 0  #: 0, then +1 each time a new process takes over after a crash
    down: bool = False  #: crashed as planned: not part of the barrier until its new life's back window
    dying: bool = False  #: its life is about to kill itself (crash fault): the token's going is expected
    restarting: bool = False  #: a new life was asked for and has not sent its first batch (or results)
    deadline: float = 0.0  #: time.monotonic() by which a restarting life must have joined
    replay_sent: float = 0.0  #: time.monotonic() of the last replay sent to its new life
    ready: bool = False
    alive: bool = True
    result: tuple[dict[str, Any], dict[str, Any]] | None = None
    status: dict[str, Any] | None = None
    last_seen: float = field(default_factory=time.monotonic)


class Coordinator:
    """Coordinates run ``run_id`` of configuration ``cfg`` over a zenoh session ``spec``.

    ``realtime``: pace the run at ``realtime`` times the wall clock (None: virtual
    time, as fast as possible). ``lookahead_ms`` overrides ``deploy.lookahead_ms``.
    """

    def __init__(self, cfg: Cfg, run_id: str, spec: zsession.SessionSpec, *,
                 realtime: float | None = None, lookahead_ms: float | None = None,
                 progress: Progress | None = None, log: Log = _nolog, out: str | Path | None = None) -> None:
        build.validate(cfg)
        self.out = Path(out) if out is not None else None  #: where partial outputs go while running
        self.cfg = cfg
        self.keys = zsession.Keys(run_id)
        self.run_hash = wire.run_hash(run_id)
        self.spec = spec
        self.realtime = realtime
        if realtime is not None and not realtime > 0:
            raise P.DeployError(f"--realtime factor must be > 0, got {realtime!r}")
        d = cfg["deploy"]
        self.on_loss = d["on_agent_loss"]
        self.timeout_s = float(d["timeout_s"])
        self.startup_timeout_s = float(d["startup_timeout_s"])
        self.n = len(cfg["scenario"]["positions"])
        self.dt = float(cfg["sim"]["dt"])
        self.total_ticks = build.ticks(cfg, cfg["sim"]["duration"])
        from cosim.medium import Medium
        from radios import Radio

        medium = Medium(Radio(build.radio(cfg), int(cfg["run"]["seed"]), self.n), self.dt)
        self.lookahead_ticks = medium.lookahead_ticks()
        la = d["lookahead_ms"] if lookahead_ms is None else lookahead_ms
        self.window_ticks = window_ticks(medium, self.dt, float(la))
        self.n_windows = P.windows(self.total_ticks, self.window_ticks)
        self.status_ticks = max(1, build.ticks(cfg, d["status_interval_s"]))
        from cosim.deploy import crashes

        self.crashes = crashes.plan(cfg, self.total_ticks, self.window_ticks)
        if self.crashes and realtime is not None:
            raise P.DeployError("crash faults and --realtime cannot be combined in a deployment (a new "
                                "process cannot join in real time)")
        #: starts a new life of a process: (process, its agents, life); None: logged for the user to start
        self.spawn: Callable[[int, list[int], int], None] | None = None
        self.crash_events: list[dict[str, Any]] = []
        self._log_file: Any = tempfile.TemporaryFile() if self.crashes else None  # every aggregate published
        self._log_index: list[tuple[int, int]] = []  # per window: (offset, length) in the log
        self._replay_pubs: dict[int, Any] = {}
        self.progress = progress
        self.log = log
        #: called with (process, status message) for each status of a run's process (``--live``)
        self.on_status: Callable[[int, dict[str, Any]], None] | None = None
        self.q: queue.SimpleQueue[zsession.Item] = queue.SimpleQueue()
        self.procs: dict[int, ProcInfo] = {}
        self.rejected: dict[str, int] = {}
        self.lost: list[dict[str, Any]] = []
        self._z: Any = None
        self._opened: list[Any] = []
        self._go_wall: float | None = None
        self.token = secrets.token_hex(8)  #: carried by every control message of this coordinator
        self._bv = wire.Validator(self.run_hash, self.n, self.dt, semantic=False)  # batch entries
        self._proc_of = np.full(self.n, -1, dtype=np.int64)
        self._samples: dict[int, dict[int, dict[str, Any]]] = {}  # tick -> agent -> its state in a status
        self._partial_at = 0.0
        self._w = 0
        self._tick_seen = 0

    # -- session -------------------------------------------------------------------------
    def open(self) -> None:
        """Open the session and subscribe (before any agent process starts)."""
        if self._z is not None:
            return
        import zenoh

        z = zsession.open_session(self.spec)
        self._z = z
        k, q = self.keys, self.q
        self._opened = [
            z.declare_subscriber(k.hello("*"), zsession.queue_handler(q, "hello")),
            z.declare_subscriber(k.win("*"), zsession.queue_handler(q, "win")),
            z.declare_subscriber(k.result("*"), zsession.queue_handler(q, "result")),
            z.declare_subscriber(k.status("*"), zsession.queue_handler(q, "status")),
            z.liveliness().declare_subscriber(k.alive("proc/**"), zsession.liveliness_handler(q, "live"),
                                              history=True),
        ]
        self._token = z.liveliness().declare_token(k.alive("coordinator"))
        block = zenoh.CongestionControl.BLOCK
        self._ctl = z.declare_publisher(k.ctl, congestion_control=block)
        self._sync = z.declare_publisher(k.sync, congestion_control=block, express=True)
        self._status_pub = z.declare_publisher(k.status("coordinator"))

    def close(self) -> None:
        """Undeclare everything and close the session (idempotent)."""
        if self._z is None:
            return
        z, self._z = self._z, None
        try:
            for s in self._opened:
                s.undeclare()
            self._token.undeclare()
            for p in (self._ctl, self._sync, self._status_pub, *self._replay_pubs.values()):
                p.undeclare()
        finally:
            z.close()
            if self._log_file is not None:
                self._log_file.close()

    def __enter__(self) -> Coordinator:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _send(self, msg: dict[str, Any]) -> None:
        msg["token"] = self.token
        self._ctl.put(P.dumps(msg))

    def _from(self, msg: dict[str, Any], p: Any) -> bool:
        """Whether ``msg`` carries the nonce process ``p`` said hello with (so that it can
        come from that process; anything else is forged or stale)."""
        info = self.procs.get(p) if isinstance(p, int) else None
        return info is not None and info.nonce is not None and msg.get("nonce") == info.nonce

    # -- the run -------------------------------------------------------------------------
    def run(self) -> Result:
        """Join, run and gather; the merged result (``complete`` False if stopped early)."""
        self.open()
        try:
            self._join()
            parts = self._run_phase()
        except BaseException as e:
            reason = str(e) if isinstance(e, P.DeployError) else f"coordinator interrupted ({type(e).__name__})"
            if self._z is not None:
                self._send({"type": "abort", "reason": reason})
            raise
        from cosim.deploy.merge import merge

        if not parts:
            raise P.DeployError("coordinator: no agent process reported results")
        metas = [m for m, _ in parts]
        complete = self._stopped is None and all(bool(m["complete"]) for m in metas)
        end_tick = max(int(m["end_tick"]) for m in metas)
        wall = max(float(m["wall_s"]) for m in metas)  # from go to each process's last window
        res = merge(self.cfg, parts, end_tick=end_tick, complete=complete, wall_s=wall,
                    rejected=self.rejected)
        res.summary["deploy"] = self._deploy_summary(parts)
        if self.realtime is not None:
            syncs = [m.get("sync", {}) for m, _ in parts]
            res.summary["realtime"] = {
                "factor": self.realtime,
                "late_packets": int(sum(s.get("late", 0) for s in syncs)),
                "missed_ticks": int(sum(s.get("missed_ticks", 0) for s in syncs)),
                "ticks": end_tick * len(parts),
                "max_lag_s": max([float(s.get("max_lag_s", 0.0)) for s in syncs] or [0.0]),
            }
        return res

    def _deploy_summary(self, parts: list[tuple[dict[str, Any], dict[str, Any]]]) -> dict[str, Any]:
        return {
            "run_id": self.keys.run_id,
            "processes": len(self.procs),
            "assignment": {str(p.proc): p.agents for p in self.procs.values()},
            "hosts": sorted({p.host for p in self.procs.values() if p.host}),
            "lookahead_ticks": self.lookahead_ticks,
            "window_ticks": self.window_ticks,
            "windows": self._w,
            "on_agent_loss": self.on_loss,
            "lost_agents": self.lost,
            "reported": sorted(int(m["proc"]) for m, _ in parts),
            "sync": {str(m["proc"]): m.get("sync", {}) for m, _ in parts},
            "rejected_by_coordinator": dict(self.rejected),
            "coordinator_cpu_s": getattr(self, "_cpu_s", None),
            "crashes": self.crash_events,
        }

    # -- 1. join -------------------------------------------------------------------------
    def _join(self) -> None:
        deadline = time.monotonic() + self.startup_timeout_s
        self.log(f"coordinator: waiting for agent processes of run {self.keys.run_id!r} "
                 f"({self.n} agents) on {list(self.spec.listen) or list(self.spec.connect)}")
        started = False
        next_start = 0.0
        while True:
            now = time.monotonic()
            if now > deadline:
                hosted = sorted(a for p in self.procs.values() for a in p.agents)
                missing = sorted(set(range(self.n)) - set(hosted))
                waiting = sorted(p.proc for p in self.procs.values() if not p.ready)
                raise P.DeployError(
                    f"coordinator: agent processes did not {'get ready' if started else 'join'} within "
                    f"{self.startup_timeout_s:g} s (deploy.startup_timeout_s); "
                    + (f"agents without a process: {missing}" if missing else f"processes not ready: {waiting}"))
            if not started and self._covered():
                self._check_crash_hosting()
                started = True
                self.log(f"coordinator: {len(self.procs)} process(es) joined, sending start")
            if started:
                if all(p.ready for p in self.procs.values()):
                    break
                if now >= next_start:  # until each process is ready (its first message may be missed)
                    self._send(self._start_msg())
                    next_start = now + 0.25
            try:
                item = self.q.get(timeout=0.25)
            except queue.Empty:
                continue
            self._joining(item, started)
        t0 = time.time() + (0.2 if self.realtime is not None else 0.0)
        self._send({"type": "go", "t0": t0})
        self._go_wall = time.perf_counter()
        self._n_live = len(self.procs)
        self._w = 0
        if self.out is not None:
            self.write_partial()
        self._win_keys = {p: self.keys.win(p) for p in self.procs}
        for p in self.procs.values():
            self._proc_of[np.asarray(p.agents, dtype=np.int64)] = p.proc
        for p in self.procs.values():
            p.last_seen = time.monotonic()

    def _check_crash_hosting(self) -> None:
        for c in self.crashes:
            info = next(p for p in self.procs.values() if c.agent in p.agents)
            if info.agents != [c.agent]:
                raise P.DeployError(
                    f"coordinator: agent {c.agent} crashes (faults[{c.fault}]), and in a deployment a crash "
                    f"kills its process: it must run alone in one (cosim agent --agents {c.agent}), "
                    f"not with {info.agents}")

    def _covered(self) -> bool:
        hosted = [a for p in self.procs.values() if p.alive for a in p.agents]
        return sorted(hosted) == list(range(self.n))

    def _start_msg(self) -> dict[str, Any]:
        return {
            "type": "start", "protocol": P.PROTOCOL, "run_id": self.keys.run_id,
            "cfg": config.dumps(self.cfg),
            "procs": {str(p.proc): p.agents for p in self.procs.values()},
            "window_ticks": self.window_ticks, "total_ticks": self.total_ticks,
            "timeout_s": 2 * self.timeout_s + 5.0,  # agents wait for the coordinator's own timeout first
            "status_ticks": self.status_ticks, "realtime": self.realtime,
            "crashes": {str(c.agent): c.die_window for c in self.crashes},  # die after this window
        }

    def _joining(self, item: zsession.Item, started: bool) -> None:
        tag, key, payload, _ = item
        if tag == "live":
            p, _ = _proc_life_of_key(key)
            if payload == b"-" and p in self.procs:
                raise P.DeployError(f"coordinator: agent process {p} (agents {self.procs[p].agents}) went away "
                                    f"before the run started")
            return
        if tag != "hello":
            return
        msg = P.loads(payload)
        if msg is None:
            wire.count(self.rejected, "control")
            return
        p = msg.get("proc")
        if not isinstance(p, int) or key != self.keys.hello(p):
            wire.count(self.rejected, "proc")
            return
        if msg["type"] in ("error", "ready") and p in self.procs and not self._from(msg, p):
            wire.count(self.rejected, "control")
            return
        if msg["type"] == "error":
            raise P.DeployError(f"coordinator: agent process {p} failed: {msg.get('message')}")
        if msg["type"] == "ready" and p in self.procs:
            self.procs[p].ready = True
            return
        if msg["type"] != "hello" or p in self.procs:
            return
        agents = msg.get("agents")
        reason = self._bad_hello(p, agents)
        if reason is None and msg.get("protocol") != P.PROTOCOL:
            reason = f"protocol {msg.get('protocol')} (coordinator speaks {P.PROTOCOL})"
        if reason is None and started:
            reason = "the run has started"
        if reason is not None or not isinstance(agents, list):
            self.log(f"coordinator: rejecting process {p}: {reason}")
            self._send({"type": "reject", "proc": p, "reason": reason})
            return
        nonce = msg.get("nonce")
        self.procs[p] = ProcInfo(p, sorted(int(a) for a in agents), msg.get("pid"), msg.get("host"),
                                 nonce=nonce if isinstance(nonce, str) else None)
        self.log(f"coordinator: process {p} joined with agents {sorted(agents)} "
                 f"(pid {msg.get('pid')} on {msg.get('host')})")

    def _bad_hello(self, p: int, agents: Any) -> str | None:
        if not isinstance(agents, list) or not agents or not all(isinstance(a, int) for a in agents):
            return "no agent list"
        if len(set(agents)) != len(agents) or min(agents) != p:
            return "agents must be distinct and the process id its lowest agent"
        if not all(0 <= a < self.n for a in agents):
            return f"the scenario has agents 0 to {self.n - 1}"
        taken = {a for q in self.procs.values() for a in q.agents}
        dup = sorted(taken & set(agents))
        if dup:
            return f"agents {dup} are hosted by another process"
        return None

    # -- 2. windows ----------------------------------------------------------------------
    def _run_phase(self) -> list[tuple[dict[str, Any], dict[str, Any]]]:
        """Aggregate the windows and take the results, until every live process has
        reported (or is lost); returns the results by process."""
        self._w = 0
        self._tick_seen = 0
        self._pending: dict[int, dict[int, bytes]] = {}
        self._stopped: tuple[int, str] | None = None
        t0 = time.perf_counter()
        cpu0 = time.process_time()
        last_progress = last_status = 0.0
        self._changed = True  # a loss or a result: look again at who is still owed
        get = self.q.get
        while True:
            if self._changed:
                self._changed = False
                live = [i for i in self.procs.values() if i.alive]
                if not live:
                    raise P.DeployError("coordinator: every agent process is gone"
                                        + "".join(f"; {x['proc']}: {x['reason']}" for x in self.lost))
                if all(i.result is not None for i in live):
                    break
            try:
                item = get(timeout=0.5)
            except queue.Empty:
                item = None
            if item is not None:
                if item[0] == "win":
                    self._batch(item[1], item[2])
                else:
                    self._running(item)
            now = time.perf_counter()
            if now - last_progress > 0.1 and self.progress is not None:
                last_progress = now
                self.progress(self._progress_tick(), self.total_ticks, now - t0)
            if now - last_status > 0.5:
                last_status = now
                self._check_silence()
                self._status_pub.put(P.dumps(self._status()))
            if self.out is not None and now - self._partial_at > 1.0:
                self.write_partial()
        self._cpu_s = time.process_time() - cpu0
        if self.progress is not None:
            self.progress(self._progress_tick(), self.total_ticks, time.perf_counter() - t0)
        done = self._status()
        done["done"] = True
        self._status_pub.put(P.dumps(done))
        return [i.result for i in sorted(self.procs.values(), key=lambda i: i.proc) if i.result is not None]

    def _progress_tick(self) -> int:
        return min(max(self._w * self.window_ticks, self._tick_seen), self.total_ticks)

    def _status(self) -> dict[str, Any]:
        return {"type": "status", "proc": "coordinator", "window": self._w, "windows": self.n_windows,
                "tick": self._progress_tick(), "total_ticks": self.total_ticks,
                "dt": self.dt, "live": sorted(p.proc for p in self.procs.values() if p.alive),
                "lost": self.lost, "done": False}

    def _running(self, item: zsession.Item) -> None:
        tag, key, payload, _ = item
        if tag == "win":
            self._batch(key, payload)
        elif tag == "live":
            p, life = _proc_life_of_key(key)
            if payload != b"-" or p not in self.procs:
                return
            info = self.procs[p]
            if info.dying and life == info.life:  # the planned death of a crashing agent's process
                info.dying = False
                self._crash_event(p, "died", life)
                self.log(f"coordinator: process {p} (life {life}) died as its crash fault says")
            elif life == info.life and info.alive and info.result is None and not info.down:
                self._lose(p, "its liveliness token was dropped (process died or lost its session)")
        elif tag == "hello":
            msg = P.loads(payload)
            if msg is None:
                wire.count(self.rejected, "control")
            elif msg.get("type") in ("hello", "ready") and isinstance(msg.get("life"), int) and msg["life"] > 0:
                self._new_life(key, msg)
            elif msg.get("type") == "error":
                pe = msg.get("proc")
                if not isinstance(pe, int) or not self._from(msg, pe) or key != self.keys.hello(pe):
                    wire.count(self.rejected, "control")
                elif self.procs[pe].alive and self.procs[pe].result is None:
                    self._lose(pe, f"it failed: {msg.get('message')}")
        elif tag == "status":
            msg = P.loads(payload)
            p = msg.get("proc") if msg else None
            if msg is None or (isinstance(p, int) and not self._from(msg, p)):
                wire.count(self.rejected, "control")
            elif isinstance(p, int) and key == self.keys.status(p):
                self.procs[p].status = msg
                self.procs[p].last_seen = time.monotonic()
                if isinstance(msg.get("tick"), int):
                    self._tick_seen = max(self._tick_seen, msg["tick"])
                    if self.out is not None:
                        self._keep_sample(p, msg)
                    if self.on_status is not None:
                        self.on_status(p, msg)
        elif tag == "result":
            self._result(key, payload)

    def _batch(self, key: str, payload: bytes) -> None:
        """A process's batch: checked (header only: the receivers check the entries) and
        filed; the window's aggregate goes out once every live process's is in."""
        if len(payload) < wire.HEADER_SIZE:
            wire.count(self.rejected, "length")
            return
        magic, version, kind, run, p, _, window, start, end, n = wire.BATCH.unpack_from(payload)
        if magic != wire.MAGIC or version != wire.VERSION or kind != wire.KIND_BATCH or run != self.run_hash:
            wire.preamble(payload, wire.KIND_BATCH, self.rejected, self.run_hash)  # counts the reason
            return
        info = self.procs.get(p)
        if info is None or key != self._win_keys.get(p):
            wire.count(self.rejected, "proc")
            return
        if not info.alive:
            return  # declared lost: its late batches no longer count
        if len(payload) != wire.HEADER_SIZE + n * wire.ENTRY_SIZE:
            wire.count(self.rejected, "length")
            return
        # a process sends window w only after the aggregate of w - 1: any other window is forged
        got = self._pending.get(window)
        if window != self._w or (start, end) != P.window_span(window, self.total_ticks, self.window_ticks) \
                or (got is not None and p in got):
            wire.count(self.rejected, "window")
            return
        if n and not self._entries_ok(payload, n, p, start, end):
            return
        info.last_seen = time.monotonic()
        info.restarting = False
        if got is None:
            got = self._pending[window] = {}
        got[p] = payload
        if window == self._w and len(got) >= self._n_live:
            self._try_publish()

    def _entries_ok(self, payload: bytes, n: int, p: int, start: int, end: int) -> bool:
        """Whether every entry of a batch from process ``p`` passes the integrity checks
        (one of its agents as origin, a send tick in the window, a finite true position,
        sequence numbers growing within the batch); if not, the whole batch is dropped
        and its failures counted by reason (a forged batch must not take the place of
        the real one)."""
        bad: dict[str, int] = {}
        self._bv.last_seq[:] = -1  # per batch: the receivers check the sequence across windows
        self._bv.records(payload, wire.HEADER_SIZE, n, bad, start, end,
                         owner=np.full(n, p, dtype=np.int64), proc_of=self._proc_of)
        for reason, k in bad.items():
            wire.count(self.rejected, reason, k)
        return not bad

    def _barrier(self) -> list[int]:
        """The processes whose batch each window's aggregate waits for."""
        return sorted(p.proc for p in self.procs.values() if p.alive and not p.down)

    def _try_publish(self) -> None:
        while self._stopped is None:
            got = self._pending.get(self._w)
            live = self._barrier()
            if got is None or not all(p in got for p in live):
                return
            start, end = P.window_span(self._w, self.total_ticks, self.window_ticks)
            flags = wire.FLAG_LAST if self._w == self.n_windows - 1 else 0
            agg = wire.encode_aggregate([got[p] for p in live], self.run_hash, self._w, start, end, flags)
            self._sync.put(agg)
            del self._pending[self._w]
            if self._log_file is not None and any(c.back_window > self._w for c in self.crashes):
                self._log_index.append((self._log_file.tell(), len(agg)))  # a new life will replay it
                self._log_file.write(agg)
            self._w += 1
            now = time.monotonic()
            for info in self.procs.values():
                info.last_seen = now
            self._crash_plan(self._w - 1)

    # -- crash faults (cosim.deploy.crashes) -----------------------------------------
    def _crash_plan(self, w: int) -> None:
        """After publishing window ``w``: a crashing process dies now (it holds the
        aggregate of its die window), and a new life is asked for at its back window."""
        for c in self.crashes:
            info = self.procs.get(c.agent)
            if info is None or not info.alive:
                continue
            if c.die_window == w:
                info.down = info.dying = True
                self._crash_event(c.agent, "crash", info.life, c.crash_tick * self.dt, w)
            if c.back_window == w + 1:
                info.down = False
                info.life += 1
                info.restarting, info.ready, info.nonce = True, False, None
                info.deadline = time.monotonic() + self.startup_timeout_s
                info.replay_sent = 0.0
                self._crash_event(c.agent, "restart", info.life,
                                  c.restart_tick * self.dt if c.restart_tick is not None else None, w + 1)
                argv = f"cosim agent --run-id {self.keys.run_id} --agents {c.agent} --life {info.life}"
                if self.spawn is not None:
                    self.log(f"coordinator: starting a new process for agent {c.agent} (life {info.life})")
                    self.spawn(c.agent, list(info.agents), info.life)
                else:
                    self.log(f"coordinator: agent {c.agent} needs a new process now: {argv} (with the zenoh "
                             f"flags of the others), within {self.startup_timeout_s:g} s")
        self._n_live = len(self._barrier())

    def _crash_event(self, p: int, event: str, life: int, sim_time_s: float | None = None,
                     window: int | None = None) -> None:
        """``crash`` (at the end of ``window`` its process dies), ``died`` (its token went),
        ``restart`` (a new life is asked for, to run live from ``window``)."""
        wall = time.perf_counter() - self._go_wall if self._go_wall is not None else 0.0
        self.crash_events.append({"proc": p, "event": event, "life": life,
                                  "window": self._w if window is None else window,
                                  "sim_time_s": sim_time_s, "wall_time_s": wall})

    def _new_life(self, key: str, msg: dict[str, Any]) -> None:
        """A new life's hello (send it the start and the log of the windows to replay)
        or ready."""
        p, life = msg.get("proc"), msg["life"]
        info = self.procs.get(p) if isinstance(p, int) else None
        if info is None or key != self.keys.hello(info.proc) or not info.restarting or life != info.life:
            wire.count(self.rejected, "control")
            return
        if msg["type"] == "ready":
            if self._from(msg, info.proc):
                info.ready = True
                info.last_seen = time.monotonic()
            return
        if info.nonce is None and isinstance(msg.get("nonce"), str):
            info.nonce, info.pid, info.host = msg["nonce"], msg.get("pid"), msg.get("host")
        if not self._from(msg, info.proc) or time.monotonic() - info.replay_sent < 2.0:
            return
        from cosim.deploy import crashes

        info.replay_sent = time.monotonic()
        index = self._log_index[:self._w] if self._log_file is not None else []
        groups = crashes.replay_groups([n for _, n in index])
        self._send({**self._start_msg(), "type": "restart", "proc": info.proc, "life": life,
                    "resume_window": self._w, "replay_chunks": len(groups)})
        pub = self._replay_pubs.get(info.proc)
        if pub is None:
            import zenoh

            pub = self._replay_pubs[info.proc] = self._z.declare_publisher(
                self.keys.replay(info.proc), congestion_control=zenoh.CongestionControl.BLOCK)
        for i, g in enumerate(groups):  # read from disk one chunk at a time
            pub.put(crashes.pack_chunk(i, len(groups), self._logged(index[g.start:g.stop])))

    def _logged(self, entries: list[tuple[int, int]]) -> list[bytes]:
        """The logged aggregates at ``entries`` (offset, length) of the log file."""
        if self._log_file is None:
            return []
        out = []
        for off, n in entries:
            self._log_file.seek(off)
            out.append(self._log_file.read(n))
        self._log_file.seek(0, 2)
        return out

    def _check_silence(self) -> None:
        """A live process that owes the current window's batch (or its results) and has
        sent nothing for ``timeout_s`` is lost."""
        now = time.monotonic()
        got = self._pending.get(self._w, {})
        if any(i.restarting and i.alive for i in self.procs.values()):
            self._send({"type": "hold"})  # the others: wait on, a new life is joining
        for info in list(self.procs.values()):
            if info.restarting and info.alive and info.result is None:
                if now > info.deadline:
                    self._lose(info.proc, f"its new life (after a crash) did not join within "
                                          f"{self.startup_timeout_s:g} s (deploy.startup_timeout_s)")
                continue
            if info.down:
                continue
            if info.alive and info.result is None and info.proc not in got \
                    and now - info.last_seen > self.timeout_s:
                self._lose(info.proc, f"no batch for window {self._w} within {self.timeout_s:g} s "
                                      f"(deploy.timeout_s)")
                self._send({"type": "lost", "proc": info.proc, "reason": "timeout"})

    def _lose(self, p: int, why: str) -> None:
        info = self.procs[p]
        info.alive = False
        info.restarting = False
        self._changed = True
        self._n_live = len(self._barrier())
        tick = self._progress_tick()
        wall = time.perf_counter() - self._go_wall if self._go_wall is not None else 0.0
        self.lost.append({"proc": p, "agents": info.agents, "tick": tick, "sim_time_s": tick * self.dt,
                          "wall_time_s": wall, "reason": why})
        self.log(f"coordinator: lost process {p} (agents {info.agents}) at t = {tick * self.dt:.3f} s: {why}")
        if self.on_loss == "stop":
            if self._stopped is None:
                self._stopped = (self._w, f"process {p} lost: {why}")
                self._send({"type": "stop", "window": self._w, "reason": self._stopped[1]})
        else:
            self._send({"type": "lost", "proc": p, "reason": why})
            self._try_publish()

    def _result(self, key: str, payload: bytes) -> None:
        got = P.unpack_result(payload)
        if got is None:
            wire.count(self.rejected, "result")
            return
        meta, arrays = got
        p = meta.get("proc")
        if not isinstance(p, int) or p not in self.procs or key != self.keys.result(p):
            wire.count(self.rejected, "proc")
            return
        if not self._from(meta, p):
            wire.count(self.rejected, "result")
            return
        info = self.procs[p]
        if info.result is None and info.alive:
            info.restarting = False
            info.result = (meta, arrays)
            info.last_seen = time.monotonic()
            self._changed = True
        self._send({"type": "ack", "proc": p})


    # -- partial outputs -------------------------------------------------------------
    def _keep_sample(self, p: int, msg: dict[str, Any]) -> None:
        """File the agents' states of a status (what the partial time series is made of)."""
        hosted = set(self.procs[p].agents)
        row = self._samples.setdefault(int(msg["tick"]), {})
        for a in msg.get("agents", []) if isinstance(msg.get("agents"), list) else []:
            if isinstance(a, dict) and a.get("id") in hosted:
                row[int(a["id"])] = a

    def partial_series(self) -> dict[str, np.ndarray]:
        """The time series so far, from the agent processes' statuses (every
        ``deploy.status_interval_s`` of simulated time): ``t`` (s), ``positions`` (m,
        NaN where no status came), and one row per link and sample: ``link_sample``,
        ``link_i``, ``link_j``, ``r_hat`` (m), ``outage_est``."""
        ticks = sorted(self._samples)
        pos = np.full((len(ticks), self.n, 2), np.nan)
        li: list[int] = []
        lj: list[int] = []
        rh: list[float] = []
        oe: list[float] = []
        ls: list[int] = []
        for k, t in enumerate(ticks):
            for a, st in sorted(self._samples[t].items()):
                try:
                    pos[k, a] = float(st["x"]), float(st["y"])
                    links = [(int(r[0]), float(r[1]), float(r[2])) for r in st.get("links", [])]
                except (KeyError, TypeError, ValueError, IndexError):
                    continue
                for j, r_hat, est in links:
                    ls.append(k)
                    li.append(a)
                    lj.append(j)
                    rh.append(r_hat)
                    oe.append(est)
        return {"t": np.asarray(ticks, dtype=np.float64) * self.dt, "positions": pos,
                "link_sample": np.asarray(ls, dtype=np.int64), "link_i": np.asarray(li, dtype=np.int64),
                "link_j": np.asarray(lj, dtype=np.int64), "r_hat": np.asarray(rh, dtype=np.float64),
                "outage_est": np.asarray(oe, dtype=np.float64)}

    def write_partial(self) -> None:
        """Write ``config.toml``, ``summary.json`` (``complete: false``, ``partial: true``)
        and ``timeseries.npz`` (see :meth:`partial_series`) into :attr:`out`, each
        atomically, so that a coordinator killed at any moment leaves readable outputs
        marked incomplete; the run's own outputs replace them at its end."""
        from cosim.io import write_json, write_text
        from cosim.output import write_timeseries

        if self.out is None:
            return
        self._partial_at = time.perf_counter()
        seed = int(self.cfg["run"]["seed"])
        if not (self.out / "config.toml").exists():
            write_text(self.out / "config.toml", config.dumps(self.cfg))
        ts = self.partial_series()
        write_timeseries(self.out / "timeseries.npz", ts, seed)
        tick = self._progress_tick()
        write_json(self.out / "summary.json", {
            "seed": seed, "complete": False, "partial": True, "n_agents": self.n,
            "incomplete_reason": "written while the run went on: the coordinator did not finish it",
            "sim_time_s": tick * self.dt, "transport": "zenoh-deploy",
            "wall_time_s": time.perf_counter() - self._go_wall if self._go_wall is not None else 0.0,
            "timeseries": {"source": "the agent processes' status messages", "samples": int(ts["t"].size),
                           "status_interval_s": self.status_ticks * self.dt},
            "deploy": {"run_id": self.keys.run_id, "processes": len(self.procs),
                       "assignment": {str(p.proc): p.agents for p in self.procs.values()},
                       "window_ticks": self.window_ticks, "windows": self._w, "lost_agents": self.lost,
                       "rejected_by_coordinator": dict(self.rejected)},
        })


def _proc_life_of_key(key: str) -> tuple[int | None, int]:
    """(process, life) of a token ``.../alive/proc/<p>`` (life 0) or ``.../alive/proc/<p>/<life>``."""
    _, _, tail = key.partition("/alive/proc/")
    p, _, life = tail.partition("/")
    if not p.isdigit() or (life and not life.isdigit()):
        return None, 0
    return int(p), int(life) if life else 0


def _proc_of_key(key: str) -> int | None:
    tail = key.rsplit("/", 1)[-1]
    return int(tail) if tail.isdigit() else None


def default_run_id() -> str:
    """A fresh run id: the time and 4 hex digits."""
    import secrets

    return f"{time.strftime('%Y%m%d-%H%M%S')}-{secrets.token_hex(2)}"


def host() -> str:
    return socket.gethostname()
