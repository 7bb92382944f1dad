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
   (:mod:`cosim.deploy.merge`) into the very :class:`cosim.sim.kernel.Result` an
   in-process run gives, plus ``summary["deploy"]`` (and ``summary["realtime"]``);
5. **interrupt** (:meth:`Coordinator.interrupt`, from the commands' SIGINT and SIGTERM
   handlers): as a loss with ``"stop"``, the others stop at the current window and
   report, and the merged outputs say ``complete: false`` and why.

Every message it takes or sends is authenticated (:mod:`cosim.net.auth`, the run's
secret); one whose tag does not check, or that does not fit (another instance than
the one admitted for its process id, another window, an older status), is dropped
and counted by reason in ``summary["deploy"]["rejected_by_coordinator"]``. The first
instance to say hello for a process id is admitted; another claiming its agents is
rejected (``reject``, addressed to that instance).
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

from cosim import config
from cosim.config import build
from cosim.deploy import protocol as P
from cosim.deploy.sync import window_ticks
from cosim.net import auth, wire, zsession
from cosim.sim.kernel import Result

Cfg = dict[str, dict[str, Any]]
Progress = Callable[[int, int, float], None]  # (tick reached, total ticks, wall seconds)
Log = Callable[[str], None]


def _nolog(_: str) -> None:
    return None


class Interrupted(Exception):
    """The run was interrupted (:meth:`Coordinator.interrupt`) before it started: nothing to gather."""


@dataclass
class ProcInfo:
    proc: int
    agents: list[int]
    pid: int | None = None
    host: str | None = None
    #: the random id of the process that said hello (from its hello): its later messages name it, and
    #: its batches' and replay's tags are bound to it; another process claiming the same agents is rejected
    instance: str | None = None
    batch_ch: auth.Channel | None = None  #: the tags of its batches (bound to its instance)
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
    status_tick: int = -1  #: tick of its latest status: an older (replayed) one refreshes nothing
    last_seen: float = field(default_factory=time.monotonic)


class Coordinator:
    """Coordinates run ``run_id`` of configuration ``cfg`` over a zenoh session ``spec``.

    ``realtime``: pace the run at ``realtime`` times the wall clock (None: virtual
    time, as fast as possible). ``lookahead_ms`` overrides ``deploy.lookahead_ms``.
    ``secret``: the run's secret (:mod:`cosim.net.auth`), which every agent process must
    hold (None: a fresh one, :attr:`secret`).
    """

    def __init__(self, cfg: Cfg, run_id: str, spec: zsession.SessionSpec, *,
                 realtime: float | None = None, lookahead_ms: float | None = None,
                 progress: Progress | None = None, log: Log = _nolog, out: str | Path | None = None,
                 secret: bytes | None = None) -> None:
        build.validate(cfg)
        self.out = Path(out) if out is not None else None  #: where partial outputs go while running
        self.cfg = cfg
        self.keys = zsession.Keys(run_id)
        self.run_hash = wire.run_hash(run_id)
        self.spec = spec
        self.realtime = realtime
        if realtime is not None and not realtime > 0:
            raise config.ConfigError(f"--realtime factor must be > 0, got {realtime!r}")
        d = cfg["deploy"]
        self.on_loss = d["on_agent_loss"]
        self.timeout_s = float(d["timeout_s"])
        self.startup_timeout_s = float(d["startup_timeout_s"])
        self.n = len(cfg["scenario"]["positions"])
        self.dt = float(cfg["sim"]["dt"])
        self.total_ticks = build.ticks(cfg, cfg["sim"]["duration"])
        medium = build.medium(cfg)
        self.lookahead_ticks = medium.lookahead_ticks()
        la = d["lookahead_ms"] if lookahead_ms is None else lookahead_ms
        self.window_ticks = window_ticks(medium, self.dt, float(la))
        self.n_windows = P.windows(self.total_ticks, self.window_ticks)
        self.status_ticks = max(1, build.ticks(cfg, d["status_interval_s"]))
        from cosim.deploy import crashes

        self.crashes = crashes.schedule(cfg, self.total_ticks, self.window_ticks)
        if self.crashes and realtime is not None:
            raise config.ConfigError("crash faults and --realtime cannot be combined in a deployment (a new "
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
        self.secret = secret if secret is not None else auth.new_secret()
        self.auth = auth.RunAuth(self.secret, run_id)
        #: this coordinator's random id, in every control message (with a count, ``seq``) and bound
        #: to the aggregates' tags: what a coordinator of an earlier run of the same id sent is stale
        self.session = secrets.token_hex(8)
        self._seq = 0
        self.secret_file: str | None = None  #: where agent processes read the secret, for the messages
        a, k = self.auth, self.keys
        self._ctl_ch = a.channel("ctl", k.ctl)
        self._sync_ch = a.channel("sync", k.sync, self.session)
        self._cstatus_ch = a.channel("status", k.status("coordinator"))
        self._hello_ch = [a.channel("hello", k.hello(p)) for p in range(self.n)]
        self._status_ch = [a.channel("status", k.status(p)) for p in range(self.n)]
        self._result_ch = [a.channel("result", k.result(p)) for p in range(self.n)]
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

    def interrupt(self, reason: str) -> None:
        """Stop the run at the current window and gather what the agent processes
        computed, as a loss with ``deploy.on_agent_loss = "stop"`` (before the run
        starts: :class:`Interrupted`). Only puts on the coordinator's queue, so a
        signal handler may call it."""
        self.q.put(("interrupt", "", reason.encode(), 0.0))

    def _send(self, msg: dict[str, Any]) -> None:
        self._seq += 1
        msg["session"], msg["seq"] = self.session, self._seq
        self._ctl.put(P.seal_msg(self._ctl_ch, msg))

    def _from(self, msg: dict[str, Any], p: int) -> bool:
        """Whether ``msg`` (authenticated) names the instance that joined as process ``p``
        (another process claiming the same id, or an earlier life, is not it)."""
        info = self.procs.get(p)
        return info is not None and info.instance is not None and msg["instance"] == info.instance

    def _open(self, chans: list[auth.Channel], key: str, payload: bytes,
              schemas: frozenset[str]) -> tuple[int, dict[str, Any]] | tuple[None, None]:
        """(process, message) of a JSON message on ``.../<p>`` whose tag checks on
        ``chans[p]``, of one of ``schemas``, naming ``p``; else (None, None), counted."""
        p = _proc_of_key(key)
        if p is None or p >= self.n:
            wire.count(self.rejected, "proc")
            return None, None
        msg = P.open_msg(chans[p], payload, schemas, self.rejected)
        if msg is None:
            return None, None
        if msg["proc"] != p:
            wire.count(self.rejected, "proc")
            return None, None
        return p, msg

    def _admit(self, info: ProcInfo, instance: str) -> None:
        info.instance = instance
        info.batch_ch = self.auth.channel("batch", self.keys.win(info.proc), instance)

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
                self._send({"type": "abort", "reason": reason,
                            "to": [p.instance for p in self.procs.values() if p.instance]})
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
        if self._stopped is not None:
            res.summary["incomplete_reason"] = self._stopped[1]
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
            if item[0] == "interrupt":
                raise Interrupted(f"{item[2].decode()} before the run started")
            self._joining(item, started)
        t0 = time.time() + (0.2 if self.realtime is not None else 0.0)
        self._send({"type": "go", "t0": t0})
        self._go_wall = time.perf_counter()
        self.log(f"coordinator: running {self.n_windows} window(s) of {self.window_ticks} tick(s)")
        self._n_live = len(self.procs)
        self._w = 0
        if self.out is not None:
            self.write_partial()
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
            "instances": {str(p.proc): p.instance for p in self.procs.values() if p.instance},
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
        p, msg = self._open(self._hello_ch, key, payload, P.HELLO_TYPES)
        if p is None or msg is None:
            return
        if msg["type"] in ("error", "ready"):
            if not self._from(msg, p):  # not a process of the run (a rejected one, or an earlier run's)
                wire.count(self.rejected, "control")
            elif msg["type"] == "error":
                raise P.DeployError(f"coordinator: agent process {p} failed: {msg['message']}")
            else:
                self.procs[p].ready = True
            return
        if p in self.procs and self._from(msg, p):
            return  # its hello again
        agents = msg["agents"]
        reason = self._bad_hello(p, agents)
        if reason is None and msg["protocol"] != P.PROTOCOL:
            reason = f"protocol {msg['protocol']} (coordinator speaks {P.PROTOCOL})"
        if reason is None and started:
            reason = "the run has started"
        if reason is not None:
            self._reject(p, msg, reason)
            return
        info = self.procs[p] = ProcInfo(p, sorted(agents), msg["pid"], msg["host"])
        self._admit(info, msg["instance"])
        self.log(f"coordinator: process {p} joined with agents {sorted(agents)} "
                 f"(pid {msg['pid']} on {msg['host']})")

    def _reject(self, p: int, msg: dict[str, Any], reason: str) -> None:
        """Tell the process that sent ``msg`` (its instance) that it is not part of the run."""
        wire.count(self.rejected, "proc")
        self.log(f"coordinator: rejecting process {p} (pid {msg.get('pid')} on {msg.get('host')}): {reason}")
        self._send({"type": "reject", "proc": p, "instance": msg["instance"], "reason": reason})

    def _bad_hello(self, p: int, agents: list[int]) -> str | None:
        if not agents:
            return "no agent list"
        if len(set(agents)) != len(agents) or min(agents) != p:
            return "agents must be distinct and the process id its lowest agent"
        if not all(0 <= a < self.n for a in agents):
            return f"the scenario has agents 0 to {self.n - 1}"
        taken = {a for q in self.procs.values() for a in q.agents}
        dup = sorted(taken & set(agents))
        if dup:
            return f"agents {dup} are hosted by another process, which joined first"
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
                self._status_pub.put(P.seal_msg(self._cstatus_ch, self._status()))
            if self.out is not None and now - self._partial_at > 1.0:
                self.write_partial()
        self._cpu_s = time.process_time() - cpu0
        if self.progress is not None:
            self.progress(self._progress_tick(), self.total_ticks, time.perf_counter() - t0)
        done = self._status()
        done["done"] = True
        self._status_pub.put(P.seal_msg(self._cstatus_ch, done))
        return [i.result for i in sorted(self.procs.values(), key=lambda i: i.proc) if i.result is not None]

    def _progress_tick(self) -> int:
        return min(max(self._w * self.window_ticks, self._tick_seen), self.total_ticks)

    def _status(self) -> dict[str, Any]:
        return {"type": "status", "proc": "coordinator", "session": self.session,
                "window": self._w, "windows": self.n_windows,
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
            p, msg = self._open(self._hello_ch, key, payload, P.HELLO_TYPES)
            if p is None or msg is None:
                return
            if msg["type"] in ("hello", "ready") and msg.get("life", 0) > 0:
                self._new_life(p, msg)
            elif msg["type"] == "error":
                if not self._from(msg, p):
                    wire.count(self.rejected, "control")
                elif self.procs[p].alive and self.procs[p].result is None:
                    self._lose(p, f"it failed: {msg['message']}")
            elif msg["type"] == "hello" and not self._from(msg, p):
                self._reject(p, msg, "the run has started")
        elif tag == "status":
            if key == self.keys.status("coordinator"):
                return  # its own
            p, msg = self._open(self._status_ch, key, payload, frozenset({"status"}))
            if p is None or msg is None:
                return
            sender = self.procs.get(p)
            if sender is None or not self._from(msg, p):
                wire.count(self.rejected, "control")
            elif msg["tick"] <= sender.status_tick:
                wire.count(self.rejected, "seq")  # a replay: it proves nothing about the process now
            else:
                sender.status, sender.status_tick = msg, msg["tick"]
                sender.last_seen = time.monotonic()
                self._tick_seen = max(self._tick_seen, msg["tick"])
                if self.out is not None:
                    self._keep_sample(p, msg)
                if self.on_status is not None:
                    self.on_status(p, msg)
        elif tag == "result":
            self._result(key, payload)
        elif tag == "interrupt":
            self.log(f"coordinator: {payload.decode()}: stopping at window {self._w} and gathering the results")
            self._stop(payload.decode())

    def _batch(self, key: str, payload: bytes) -> None:
        """A process's batch: its tag checked (bound to the instance that joined as that
        process), its header checked (the receivers check the entries) and filed; the
        window's aggregate goes out once every live process's is in."""
        p = _proc_of_key(key)
        info = self.procs.get(p) if p is not None else None
        if p is None or info is None:
            wire.count(self.rejected, "proc")
            return
        if not info.alive:
            return  # declared lost: its late batches no longer count
        body = info.batch_ch.open(payload) if info.batch_ch is not None else None
        if body is None:
            wire.count(self.rejected, "mac")
            return
        payload = body
        if len(payload) < wire.HEADER_SIZE:
            wire.count(self.rejected, "length")
            return
        magic, version, kind, run, hp, _, window, start, end, n = wire.BATCH.unpack_from(payload)
        if magic != wire.MAGIC or version != wire.VERSION or kind != wire.KIND_BATCH or run != self.run_hash:
            wire.preamble(payload, wire.KIND_BATCH, self.rejected, self.run_hash)  # counts the reason
            return
        if hp != p:
            wire.count(self.rejected, "proc")
            return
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
            self._sync.put(self._sync_ch.seal(agg))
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
                info.restarting, info.ready, info.instance, info.batch_ch = True, False, None, None
                info.deadline = time.monotonic() + self.startup_timeout_s
                info.replay_sent = 0.0
                self._crash_event(c.agent, "restart", info.life,
                                  c.restart_tick * self.dt if c.restart_tick is not None else None, w + 1)
                argv = (f"cosim agent --run-id {self.keys.run_id} --agents {c.agent} --life {info.life}"
                        + (f" --secret-file {self.secret_file}" if self.secret_file else ""))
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

    def _new_life(self, p: int, msg: dict[str, Any]) -> None:
        """A new life's hello (send it the start and the log of the windows to replay)
        or ready."""
        life = msg["life"]
        info = self.procs.get(p)
        if info is None or not info.restarting or life != info.life:
            wire.count(self.rejected, "control")
            return
        if msg["type"] == "ready":
            if self._from(msg, p):
                info.ready = True
                info.last_seen = time.monotonic()
            return
        if info.instance is None:
            self._admit(info, msg["instance"])
            info.pid, info.host = msg["pid"], msg["host"]
        if not self._from(msg, p):
            self._reject(p, msg, f"another process took life {life} of process {p}")
            return
        if time.monotonic() - info.replay_sent < 2.0:
            return
        from cosim.deploy import crashes

        info.replay_sent = time.monotonic()
        index = self._log_index[:self._w] if self._log_file is not None else []
        groups = crashes.replay_groups([n for _, n in index])
        self._send({**self._start_msg(), "type": "restart", "proc": info.proc, "life": life,
                    "resume_window": self._w, "replay_chunks": len(groups)})
        replay_ch = self.auth.channel("replay", self.keys.replay(info.proc), msg["instance"])
        pub = self._replay_pubs.get(info.proc)
        if pub is None:
            import zenoh

            pub = self._replay_pubs[info.proc] = self._z.declare_publisher(
                self.keys.replay(info.proc), congestion_control=zenoh.CongestionControl.BLOCK)
        for i, g in enumerate(groups):  # read from disk one chunk at a time
            pub.put(replay_ch.seal(crashes.pack_chunk(i, len(groups), self._logged(index[g.start:g.stop]))))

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
            if info.alive and info.result is None and (info.proc not in got or self._stopped is not None) \
                    and now - info.last_seen > self.timeout_s:
                owed = "results" if self._stopped is not None else f"batch for window {self._w}"
                self._lose(info.proc, f"no {owed} within {self.timeout_s:g} s (deploy.timeout_s)")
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
            self._stop(f"process {p} lost: {why}")
        else:
            self._send({"type": "lost", "proc": p, "reason": why})
            self._try_publish()

    def _stop(self, why: str) -> None:
        """Stop the run at the current window (once): each live process reports at its
        boundary, and has ``deploy.timeout_s`` from now to do so. A process that is
        down or restarting (a crash fault) cannot: it is lost at once."""
        if self._stopped is not None:
            return
        self._stopped = (self._w, why)
        self._send({"type": "stop", "window": self._w, "reason": why})
        now = time.monotonic()
        for info in list(self.procs.values()):
            info.last_seen = max(info.last_seen, now)
            if info.alive and info.result is None and (info.down or info.restarting):
                self._lose(info.proc, "the run stopped while its agent was down (crash fault)")
        self._changed = True

    def _result(self, key: str, payload: bytes) -> None:
        p = _proc_of_key(key)
        if p is None or p >= self.n:
            wire.count(self.rejected, "proc")
            return
        got = P.unpack_result(self._result_ch[p], payload, self.rejected)
        if got is None:
            return
        meta, arrays = got
        if meta["proc"] != p or p not in self.procs:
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
        from cosim.outputs.io import write_json, write_text
        from cosim.outputs.run_folder import write_timeseries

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


def _digits(s: str) -> bool:
    return 0 < len(s) <= 9 and s.isascii() and s.isdigit()


def _proc_life_of_key(key: str) -> tuple[int | None, int]:
    """(process, life) of a token ``.../alive/proc/<p>`` (life 0) or ``.../alive/proc/<p>/<life>``."""
    _, _, tail = key.partition("/alive/proc/")
    p, _, life = tail.partition("/")
    if not _digits(p) or (life and not _digits(life)):
        return None, 0
    return int(p), int(life) if life else 0


def _proc_of_key(key: str) -> int | None:
    """The process id at the end of a key expression (``.../<p>``), or None."""
    tail = key.rsplit("/", 1)[-1]
    return int(tail) if _digits(tail) else None


def default_run_id() -> str:
    """A fresh run id: the time and 4 hex digits."""
    import secrets

    return f"{time.strftime('%Y%m%d-%H%M%S')}-{secrets.token_hex(2)}"


def host() -> str:
    return socket.gethostname()
