"""The coordinator of a deployed run (``cosim coordinator``; ``cosim deploy`` runs one).

It holds the configuration, lets the agent processes join, watches liveliness, keeps
the log a new life replays after a crash, and writes the outputs:

1. **join**: agent processes say hello with their agents; once every agent of the
   scenario is hosted exactly once it sends ``start`` (the resolved configuration,
   the processes, the window) until each process is ``ready``, then ``go``;
2. **run**: the processes exchange their batches among themselves
   (:mod:`cosim.deploy.sync`); the coordinator is off that path. It takes their
   statuses (every ``deploy.status_interval_s`` of simulated time, and a heartbeat
   every 0.5 s while a process waits), publishes its own every 0.5 s (the
   processes' proof that it is there) and, with crash faults only, logs the
   batches for the new lives to replay;
3. **loss**: a process whose liveliness token goes, no token being left on its key
   (its going alone is a hint: :meth:`.liveness.Liveness.liveliness`), or that sends nothing for
   ``deploy.timeout_s``, is lost (``lost``, to every process). ``deploy.on_agent_loss =
   "continue"``: the windows go on without it (its agents' links time out); ``"stop"``:
   the others stop at a window boundary they agree on and report what they computed;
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

The coordinator is a composition of parts, each a class with its own state, given
what it needs when it is made and asked through its methods (none reads another's
attributes): :class:`.plan.Plan` (what is fixed before the run: the windows, the crash
faults, the bounds; frozen), :class:`.bus.Bus` (the session, the channels, what is
sent), :class:`.roster.Roster` (the processes that joined), :class:`.join.Join`
(admission and start), :class:`.windows.Windows` (the batches and the log of the
windows), :class:`.replay.Replay` (crash faults: deaths, new lives, their replay),
:class:`.liveness.Liveness` (losses, the stop, the results), :class:`.statuses.Statuses`
(the processes' statuses) and :class:`.partial.Partial` (the partial outputs); at the
end :mod:`.gather` merges the results. :class:`Coordinator` wires them, routes each
message to its part and runs the loop.
"""

from __future__ import annotations

import queue
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Self

from cosim.config.runspec import RunSpec
from cosim.deploy import protocol as P
from cosim.deploy.coordinator.bus import Bus, Clock
from cosim.deploy.coordinator.gather import Parts, deploy_summary, merged
from cosim.deploy.coordinator.join import Interrupted, Join, start_msg
from cosim.deploy.coordinator.liveness import Liveness
from cosim.deploy.coordinator.partial import Partial
from cosim.deploy.coordinator.plan import Cfg, Log, Plan, nolog
from cosim.deploy.coordinator.replay import Replay, Spawn
from cosim.deploy.coordinator.roster import ProcInfo, Roster
from cosim.deploy.coordinator.statuses import OnStatus, Statuses
from cosim.deploy.coordinator.windows import WindowLog, Windows
from cosim.deploy.protocol import proc_life_of_key, proc_of_key
from cosim.net import auth, zsession
from cosim.sim.kernel import Result

__all__ = ["Cfg", "Coordinator", "Interrupted", "Log", "Plan", "ProcInfo", "Progress", "default_run_id", "host",
           "proc_life_of_key", "proc_of_key"]

Progress = Callable[[int, int, float], None]  # (tick reached, total ticks, wall seconds)


class Coordinator:
    """Coordinates run ``run_id`` of configuration ``cfg`` over a zenoh session ``spec``.

    ``realtime``: pace the run at ``realtime`` times the wall clock (None: virtual
    time, as fast as possible). ``lookahead_ms`` overrides ``deploy.lookahead_ms``.
    ``secret``: the run's secret (:mod:`cosim.net.auth`), which every agent process must
    hold (None: a fresh one, :attr:`secret`). ``out``: where partial outputs go while
    running. ``progress(tick, total ticks, wall s)`` every 0.1 s; ``log`` a line for the user.
    """

    def __init__(self, cfg: RunSpec | Cfg, run_id: str, spec: zsession.SessionSpec, *,
                 realtime: float | None = None, lookahead_ms: float | None = None,
                 progress: Progress | None = None, log: Log = nolog, out: str | Path | None = None,
                 secret: bytes | None = None) -> None:
        self.plan = plan = Plan.of(cfg, run_id, realtime=realtime, lookahead_ms=lookahead_ms)
        self.runspec = plan.run  #: the run (the table made a spec once, in the plan)
        self.cfg = plan.cfg  #: the resolved table, for ``config.toml`` and the processes (as TOML)
        self.realtime = realtime
        self.keys = zsession.Keys(run_id)
        self.secret = secret if secret is not None else auth.new_secret()
        self.progress = progress
        self.log = log
        self.rejected: dict[str, int] = {}  #: what was dropped, by reason (every part counts into it)
        self.clock = Clock()
        self.bus = Bus(self.keys, spec, self.secret, plan.n, self.rejected, self.clock, self._say,
                       replays=bool(plan.crashes))
        self.roster = Roster(plan.n, self.bus.batch_channel)
        self._log = WindowLog() if plan.crashes else None  # every aggregate published
        self.windows = Windows(plan, self.bus.run_hash, self.roster, self.rejected, self._log, self._logged)
        self.replay = Replay(plan, self.bus, self.roster, self.windows, self._log, self.clock,
                             lambda: start_msg(plan, self.roster), self._say)
        self.liveness = Liveness(plan, self.bus, self.roster, self.windows, self.replay, self.clock, self._say)
        self.join = Join(plan, self.bus, self.roster, self._say)
        self.partial = Partial(plan, Path(out) if out is not None else None, self._say)
        self.statuses = Statuses(plan, self.bus, self.roster, self.windows, self.partial, self._say)
        self._beat = 0  #: counts the coordinator's statuses (the agent processes' proof that it is there)
        self._cpu_s: float | None = None  #: the coordinator's CPU time over the windows (s)

    # -- the wiring: what one part hands another ----------------------------------------------
    def _say(self, line: str) -> None:
        self.log(line)

    def _logged(self, w: int) -> None:
        self.replay.logged(w)

    # -- what the commands use -------------------------------------------------------------------
    @property
    def out(self) -> Path | None:
        """Where the partial outputs go while the run goes on (None: nowhere); the commands set it."""
        return self.partial.out

    @out.setter
    def out(self, out: str | Path | None) -> None:
        self.partial.out = Path(out) if out is not None else None

    @property
    def procs(self) -> dict[int, ProcInfo]:
        return self.roster.procs

    @property
    def lost(self) -> list[dict[str, Any]]:
        return self.liveness.lost

    @property
    def crash_events(self) -> list[dict[str, Any]]:
        return self.replay.events

    @property
    def spawn(self) -> Spawn | None:
        """Starts a new life of a process: (process, its agents, life); None: logged for the user to start."""
        return self.replay.spawn

    @spawn.setter
    def spawn(self, spawn: Spawn | None) -> None:
        self.replay.spawn = spawn

    @property
    def secret_file(self) -> str | None:
        """Where agent processes read the secret, for the messages."""
        return self.replay.secret_file

    @secret_file.setter
    def secret_file(self, path: str | None) -> None:
        self.replay.secret_file = path

    @property
    def on_status(self) -> OnStatus | None:
        """Called with (process, status message) for each status of a run's process (``--live``)."""
        return self.statuses.on_status

    @on_status.setter
    def on_status(self, hook: OnStatus | None) -> None:
        self.statuses.on_status = hook

    @property
    def window_ticks(self) -> int:
        return self.plan.window_ticks

    @property
    def dt(self) -> float:
        """The run's tick, s."""
        return self.plan.dt

    @property
    def timeout_s(self) -> float:
        return self.plan.timeout_s

    @property
    def startup_timeout_s(self) -> float:
        return self.plan.startup_timeout_s

    def open(self) -> None:
        """Open the session and subscribe (before any agent process starts)."""
        self.bus.open()

    def close(self) -> None:
        """Undeclare everything and close the session (idempotent)."""
        if not self.bus.is_open:
            return
        try:
            self.bus.close()
        finally:
            if self._log is not None:
                self._log.close()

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
        self.bus.interrupt(reason)

    # -- the run ---------------------------------------------------------------------------------
    def run(self) -> Result:
        """Join, run and gather; the merged result (``complete`` False if stopped early)."""
        self.open()
        try:
            self.join.wait()
            self._go()
            parts = self._run_phase()
        except BaseException as e:
            reason = str(e) if isinstance(e, P.DeployError) else f"coordinator interrupted ({type(e).__name__})"
            if self.bus.is_open:
                self.bus.send({"type": "abort", "reason": reason,
                               "to": [p.instance for p in self.roster if p.instance]})
            raise
        c = self.clock
        deploy = deploy_summary(self.plan, self.roster, parts, lost=self.lost, rejected=self.rejected,
                                cpu_s=self._cpu_s, startup_s=(c.go or c.opened_at) - c.opened_at,
                                crashes=self.crash_events)
        return merged(self.plan, parts, self.liveness.stopped, self.rejected, deploy)

    def _go(self) -> None:
        """Every process is ready: ``go`` (at ``t0``, wall clock, a little ahead in real time)."""
        t0 = time.time() + (0.2 if self.realtime is not None else 0.0)
        self.bus.send({"type": "go", "t0": t0})
        self.clock.go = time.perf_counter()
        self.log(f"coordinator: running {self.plan.n_windows} window(s) of {self.plan.window_ticks} tick(s)")
        if self.out is not None:
            self._write_partial()
        self.roster.went()

    def _write_partial(self) -> None:
        r = self.roster
        self.partial.write(self.windows.progress_tick(), self.clock.since_go(), {
            "run_id": self.keys.run_id, "processes": len(r), "assignment": r.assignment(),
            "pids": {str(p.proc): p.pid for p in r}, "window_ticks": self.plan.window_ticks,
            "windows": self._window_seen(), "lost_agents": self.lost,
            "rejected_by_coordinator": dict(self.rejected)})

    def _window_seen(self) -> int:
        return self.roster.window_seen(self.windows.window)

    def _status(self) -> dict[str, Any]:
        self._beat += 1
        return {"type": "status", "proc": "coordinator", "session": self.bus.session, "beat": self._beat,
                "window": self._window_seen(), "windows": self.plan.n_windows,
                "tick": self.windows.progress_tick(), "total_ticks": self.plan.total_ticks,
                "dt": self.plan.dt, "live": sorted(p.proc for p in self.roster.live()),
                "lost": self.lost, "done": False}

    def _run_phase(self) -> Parts:
        """Aggregate the windows and take the results, until every live process has
        reported (or is lost); returns the results by process."""
        self.windows.reset()
        self.liveness.reset()
        t0 = time.perf_counter()
        cpu0 = time.process_time()
        last_progress = last_status = 0.0
        get = self.bus.get
        while True:
            if self.liveness.done():
                break
            try:
                item = get(timeout=0.5)
            except queue.Empty:
                item = None
            if item is not None:
                self._running(item)
            now = time.perf_counter()
            if now - last_progress > 0.1 and self.progress is not None:
                last_progress = now
                self.progress(self.windows.progress_tick(), self.plan.total_ticks, now - t0)
            if now - last_status > 0.5:
                last_status = now
                self.liveness.check_silence()
                self.bus.publish_status(self._status())
            if self.partial.due(now):
                self._write_partial()
        self._cpu_s = time.process_time() - cpu0
        if self.progress is not None:
            self.progress(self.windows.progress_tick(), self.plan.total_ticks, time.perf_counter() - t0)
        done = self._status()
        done["done"] = True
        self.bus.publish_status(done)
        return self.roster.results()

    def _running(self, item: zsession.Item) -> None:
        """One item of the queue while the run goes on: to the part it is for."""
        tag, key, payload, _ = item
        bus, roster = self.bus, self.roster
        if tag == "win":
            self.windows.batch(key, payload)
        elif tag == "live":
            self.liveness.liveliness(key, payload)
        elif tag == "hello":
            p, msg = bus.open_msg("hello", key, payload, P.HELLO_TYPES)
            if p is None or msg is None:
                return
            if msg["type"] in ("hello", "ready") and msg.get("life", 0) > 0:
                self.replay.new_life(p, msg)
            elif msg["type"] == "error":
                if not roster.is_from(msg, p):
                    bus.count("control")
                elif roster[p].alive and roster[p].result is None:
                    self.liveness.lose(p, f"it failed: {msg['message']}")
            elif msg["type"] == "hello" and not roster.is_from(msg, p):
                bus.reject(p, msg, "the run has started")
        elif tag == "status":
            if key != self.keys.status("coordinator"):  # not its own
                self.statuses.take(key, payload)
        elif tag == "result":
            self.liveness.result(key, payload)
        elif tag == "interrupt":
            self.log(f"coordinator: {payload.decode()}: stopping at window {self._window_seen()} (or the next "
                     f"one: the processes agree on it) and gathering the results")
            self.liveness.stop(payload.decode())


def default_run_id() -> str:
    """A fresh run id: the time and 4 hex digits."""
    import secrets

    return f"{time.strftime('%Y%m%d-%H%M%S')}-{secrets.token_hex(2)}"


def host() -> str:
    return socket.gethostname()
