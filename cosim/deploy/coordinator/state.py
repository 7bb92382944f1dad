"""The coordinator's state and its messages: the processes (:class:`ProcInfo`), the
run's plan (windows, crashes), the zenoh session, the authenticated channels, and the
small messages every phase sends (start, reject, status)."""

from __future__ import annotations

import queue
import secrets
import socket
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Self

import numpy as np

from cosim import config
from cosim.config import build
from cosim.config.runspec import RunSpec
from cosim.deploy import protocol as P
from cosim.deploy.protocol import proc_of_key
from cosim.net import auth, wire, zsession

Cfg = dict[str, dict[str, Any]]
Progress = Callable[[int, int, float], None]  # (tick reached, total ticks, wall seconds)
Log = Callable[[str], None]


def _nolog(_: str) -> None:
    return None


def _check_external(ext: list[int], realtime: float | None) -> None:
    """External agents (``scenario.external``) live on the wall clock: real time at factor 1."""
    if ext and realtime != 1.0:
        raise config.ConfigError(
            f"scenario.external = {ext!r}: external agents live on the wall clock: the run needs --realtime "
            f"(factor 1), got " + ("no --realtime" if realtime is None else f"--realtime {realtime:g}"))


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
    last_batch: bytes = b""  #: the last of its batches that passed the tag, as it came
    life: int = 0  #: 0, then +1 each time a new process takes over after a crash
    down: bool = False  #: crashed as planned: not part of the barrier until its new life's back window
    #: the life that is about to kill itself (crash fault): its token's going is expected (a new life may
    #: have been asked for meanwhile)
    dying: int | None = None
    restart_due: bool = False  #: its new life is to be asked for once the dying one is gone
    restarting: bool = False  #: a new life was asked for and has not sent its first batch (or results)
    deadline: float = 0.0  #: time.monotonic() by which a restarting life must have joined
    replay_sent: float = 0.0  #: time.monotonic() of the last replay sent to its new life
    ready: bool = False
    alive: bool = True
    result: tuple[dict[str, Any], dict[str, Any]] | None = None
    status: dict[str, Any] | None = None
    status_beat: int = -1  #: count of its latest status: an older (replayed) one refreshes nothing
    last_seen: float = field(default_factory=time.monotonic)


class State:
    """What a coordinator holds, its session and its messages (see :class:`cosim.deploy.coordinator.Coordinator`)."""

    def __init__(self, cfg: RunSpec | Cfg, run_id: str, spec: zsession.SessionSpec, *,
                 realtime: float | None = None, lookahead_ms: float | None = None,
                 progress: Progress | None = None, log: Log = _nolog, out: str | Path | None = None,
                 secret: bytes | None = None) -> None:
        self.runspec = run = config.spec(cfg)  #: the run (the table made a spec once, here)
        build.validate(run.table)
        self.out = Path(out) if out is not None else None  #: where partial outputs go while running
        self.cfg = run.table  #: the resolved table, for ``config.toml`` and the processes (as TOML)
        self.keys = zsession.Keys(run_id)
        self.run_hash = wire.run_hash(run_id)
        self.spec = spec
        self.realtime = realtime
        if realtime is not None and not realtime > 0:
            raise config.ConfigError(f"--realtime factor must be > 0, got {realtime!r}")
        _check_external(list(run.team.external), realtime)
        d = run.deploy
        self.on_loss = d.on_agent_loss
        self.timeout_s = d.silence_s  #: T: a running process silent this long is lost, s (wall)
        self.startup_timeout_s = d.startup_timeout_s
        self.n = run.team.n
        self.dt = run.time.dt
        self.total_ticks = run.time.total_ticks
        self.status_ticks = run.time.ticks(d.status_interval_s)
        self._plan_windows(d.lookahead_ms if lookahead_ms is None else float(lookahead_ms))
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
        self._opened_at = 0.0  #: time.perf_counter() when the session was opened (before any process started)
        self.secret = secret if secret is not None else auth.new_secret()
        self.auth = auth.RunAuth(self.secret, run_id)
        #: this coordinator's random id, in every control message (with a count, ``seq``) and bound
        #: to the aggregates' tags: what a coordinator of an earlier run of the same id sent is stale
        self.session = secrets.token_hex(8)
        self._seq = 0
        self._beat = 0  #: counts the coordinator's statuses (the agent processes' proof that it is there)
        self.secret_file: str | None = None  #: where agent processes read the secret, for the messages
        self._channels()
        self._bv = wire.Validator(self.run_hash, self.n, self.dt, semantic=False)  # batch entries
        self._proc_of = np.full(self.n, -1, dtype=np.int64)
        self._samples: dict[int, dict[int, dict[str, Any]]] = {}  # tick -> agent -> its state in a status
        self._partial_at = 0.0
        self._partial_failed = False  #: writing them failed once (a full disk): not tried again
        self._cpu_s: float | None = None  #: the coordinator's CPU time over the windows (s)
        self._warned: set[int] = set()  #: processes said to be too slow for real time
        self._reset_windows()

    def _warn_slow(self, p: int, sync: dict[str, Any]) -> None:
        """Once per process: the warning that it cannot keep real time (its pacer's
        calibration: :mod:`cosim.deploy.realtime`)."""
        from cosim.deploy.realtime import SETTLE_S
        from cosim.sim.pacing import CALIBRATION_S, HEADROOM

        rtf = sync.get("slow")
        if rtf is None or p in self._warned or self.realtime is None:
            return
        self._warned.add(p)
        self.log(f"coordinator: warning: process {p} cannot keep real time: without the waits it runs at "
                 f"{rtf:.2f} x the wall clock (over {CALIBRATION_S:g} s of its work after the run's first "
                 f"{SETTLE_S:g} s, exchanges included), under the {HEADROOM:g} x {self.realtime:g} a paced run needs; it will fall "
                 f"behind (longer windows: radio latency or --lookahead-ms; fewer agents per process; a less "
                 f"loaded machine)")

    def _reset_windows(self) -> None:
        """Back to before the first window."""
        self._w = 0  #: the window whose batches are being logged (crash faults only)
        self._tick_seen = 0
        self._pending: dict[int, dict[int, bytes]] = {}  #: window -> process -> its batch
        self._stopped: tuple[int, str] | None = None  #: (window, why) once the run is stopping
        self._changed = True  #: a loss or a result: look again at who is still owed

    def _plan_windows(self, lookahead_ms: float) -> None:
        """The windows (:func:`cosim.deploy.schedule.plan`: as long as the medium's
        lookahead and the beacon schedule allow, or at most ``lookahead_ms``) and the
        crash faults' plan (:func:`cosim.deploy.crashes.schedule`)."""
        from cosim.deploy import crashes, schedule

        medium = build.medium(self.cfg)
        self.lookahead_ticks = medium.lookahead_ticks()
        # with a MAC a frame goes on air at any tick, not at its beacon's: every tick is a send tick
        self.beacon_ticks = self.runspec.time.beacon_ticks if medium.access is None else 1
        self.phases = crashes.restart_ticks(self.runspec, self.total_ticks)  # restarted agents beacon from there
        self.schedule = schedule.plan(self.total_ticks, self.lookahead_ticks, self.beacon_ticks, self.phases,
                                      self.dt, lookahead_ms, medium.radio.params.delay.min,
                                      mac=None if medium.access is None else medium.access.kind)
        self.window_cap = 0 if lookahead_ms == 0 else round(lookahead_ms * 1e-3 / self.dt)  # checked by plan
        self.window_ticks = self.schedule.longest
        self.n_windows = len(self.schedule)
        self.crashes = crashes.schedule(self.runspec, self.total_ticks, self.schedule)
        if self.crashes and self.realtime is not None:
            raise config.ConfigError("crash faults and --realtime cannot be combined in a deployment (a new "
                                     "process cannot join in real time)")

    def _channels(self) -> None:
        """The authenticated channels of the control messages, bound to the run's secret."""
        a, k = self.auth, self.keys
        self._ctl_ch = a.channel("ctl", k.ctl)
        self._cstatus_ch = a.channel("status", k.status("coordinator"))
        self._hello_ch = [a.channel("hello", k.hello(p)) for p in range(self.n)]
        self._status_ch = [a.channel("status", k.status(p)) for p in range(self.n)]
        self._result_ch = [a.channel("result", k.result(p)) for p in range(self.n)]

    def open(self) -> None:
        """Open the session and subscribe (before any agent process starts)."""
        if self._z is not None:
            return
        import zenoh

        self._opened_at = time.perf_counter()
        z = zsession.open_session(self.spec)
        self._z = z
        k, q = self.keys, self.q
        self._opened = [
            z.declare_subscriber(k.hello("*"), zsession.queue_handler(q, "hello")),
            z.declare_subscriber(k.result("*"), zsession.queue_handler(q, "result")),
            z.declare_subscriber(k.status("*"), zsession.queue_handler(q, "status")),
            z.liveliness().declare_subscriber(k.alive("proc/**"), zsession.liveliness_handler(q, "live"),
                                              history=True),
        ]
        if self.crashes:  # the log a new life replays: off the processes' path (they do not wait for it)
            self._opened.append(z.declare_subscriber(k.win("*"), zsession.queue_handler(q, "win")))
        self._token = z.liveliness().declare_token(k.alive("coordinator"))
        block = zenoh.CongestionControl.BLOCK
        self._ctl = z.declare_publisher(k.ctl, congestion_control=block)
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
            for p in (self._ctl, self._status_pub, *self._replay_pubs.values()):
                p.undeclare()
        finally:
            z.close()
            if self._log_file is not None:
                self._log_file.close()

    def __enter__(self) -> Self:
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
        """(process, message) of a JSON message on ``.../<p>`` (``p`` spelled as the keys
        spell it) whose tag checks on ``chans[p]`` for that key, of one of ``schemas``,
        naming ``p``; else (None, None), counted."""
        p = proc_of_key(key)
        if p is None or p >= self.n:
            wire.count(self.rejected, "proc")
            return None, None
        msg = P.open_msg(chans[p], payload, schemas, self.rejected, came_on=key)
        if msg is None:
            return None, None
        if msg["proc"] != p:
            wire.count(self.rejected, "proc")
            return None, None
        return p, msg

    def _admit(self, info: ProcInfo, instance: str) -> None:
        info.instance = instance
        info.batch_ch = self.auth.channel("batch", self.keys.win(info.proc), instance)

    def _reject(self, p: int, msg: dict[str, Any], reason: str) -> None:
        """Tell the process that sent ``msg`` (its instance) that it is not part of the run."""
        wire.count(self.rejected, "proc")
        self.log(f"coordinator: rejecting process {p} (pid {msg.get('pid')} on {msg.get('host')}): {reason}")
        self._send({"type": "reject", "proc": p, "instance": msg["instance"], "reason": reason})

    def _start_msg(self) -> dict[str, Any]:
        return {
            "type": "start", "protocol": P.PROTOCOL, "run_id": self.keys.run_id,
            "cfg": config.dumps(self.cfg),
            "procs": {str(p.proc): p.agents for p in self.procs.values()},
            "instances": {str(p.proc): p.instance for p in self.procs.values() if p.instance},
            "window_ticks": self.window_ticks, "total_ticks": self.total_ticks,
            "window_rule": {"lookahead": self.lookahead_ticks, "beacon_ticks": self.beacon_ticks,
                            "phases": self.phases, "cap": self.window_cap},
            "timeout_s": self.runspec.deploy.process_wait_s,  # 2T + 5: the coordinator's own timeout first
            "status_ticks": self.status_ticks, "realtime": self.realtime,
            "crashes": {str(c.agent): c.die_window for c in self.crashes},  # die after this window
            "restarts": {str(c.agent): c.back_window for c in self.crashes},  # its new life from this window
        }

    def _progress_tick(self) -> int:
        logged = self.schedule.span(self._w)[0] if self._w < self.n_windows else self.total_ticks
        return min(max(logged, self._tick_seen), self.total_ticks)

    def _status(self) -> dict[str, Any]:
        self._beat += 1
        return {"type": "status", "proc": "coordinator", "session": self.session, "beat": self._beat,
                "window": self._window_seen(), "windows": self.n_windows,
                "tick": self._progress_tick(), "total_ticks": self.total_ticks,
                "dt": self.dt, "live": sorted(p.proc for p in self.procs.values() if p.alive),
                "lost": self.lost, "done": False}

    def _window_seen(self) -> int:
        """The furthest window the processes' statuses (or the log) have reached."""
        return max([self._w, *(int(p.status.get("sync", {}).get("windows", 0)) for p in self.procs.values()
                               if p.status is not None)])

    def _barrier(self) -> list[int]:
        """The processes whose batch each window of the log waits for."""
        return sorted(p.proc for p in self.procs.values() if p.alive and not p.down)

    def _crash_event(self, p: int, event: str, life: int, sim_time_s: float | None = None,
                     window: int | None = None) -> None:
        """``crash`` (at the end of ``window`` its process dies), ``died`` (its token went),
        ``restart`` (a new life is asked for, to run live from ``window``)."""
        wall = time.perf_counter() - self._go_wall if self._go_wall is not None else 0.0
        self.crash_events.append({"proc": p, "event": event, "life": life,
                                  "window": self._w if window is None else window,
                                  "sim_time_s": sim_time_s, "wall_time_s": wall})



def default_run_id() -> str:
    """A fresh run id: the time and 4 hex digits."""
    import secrets

    return f"{time.strftime('%Y%m%d-%H%M%S')}-{secrets.token_hex(2)}"


def host() -> str:
    return socket.gethostname()
