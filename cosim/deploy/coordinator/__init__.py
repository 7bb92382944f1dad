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
   (its going alone is a hint: :meth:`Liveness._liveliness`), or that sends nothing for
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

The class is built in layers, one concern per module, each using only the ones below it:
:mod:`.state` (the processes, the session, the messages), :mod:`.partial` (partial
outputs), :mod:`.replay` (crash faults), :mod:`.windows` (the log of the windows), :mod:`.liveness`
(losses, stop, results), :mod:`.join`, and here the run itself.
"""

from __future__ import annotations

import queue
import time
from typing import Any

from cosim.deploy import protocol as P
from cosim.deploy.coordinator.join import Join
from cosim.deploy.coordinator.state import (
    Cfg,
    Interrupted,
    Log,
    ProcInfo,
    Progress,
    default_run_id,
    host,
)
from cosim.deploy.protocol import proc_life_of_key, proc_of_key
from cosim.net import wire, zsession
from cosim.sim.kernel import Result

__all__ = ["Cfg", "Coordinator", "Interrupted", "Log", "ProcInfo", "Progress", "default_run_id", "host",
           "proc_life_of_key", "proc_of_key"]


class Coordinator(Join):
    """Coordinates run ``run_id`` of configuration ``cfg`` over a zenoh session ``spec``.

    ``realtime``: pace the run at ``realtime`` times the wall clock (None: virtual
    time, as fast as possible). ``lookahead_ms`` overrides ``deploy.lookahead_ms``.
    ``secret``: the run's secret (:mod:`cosim.net.auth`), which every agent process must
    hold (None: a fresh one, :attr:`secret`).
    """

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
        res = merge(self.runspec, parts, end_tick=end_tick, complete=complete, wall_s=wall,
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
                # the slowest process's speed without the waits (its work per window, exchange included)
                "unpaced_rtf": min((float(s["unpaced_rtf"]) for s in syncs if "unpaced_rtf" in s), default=None),
                "slow_processes": sorted(int(m["proc"]) for m, _ in parts if "slow" in m.get("sync", {})),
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
            "windows": max((int(m.get("sync", {}).get("windows", 0)) for m, _ in parts), default=0),
            "on_agent_loss": self.on_loss,
            "lost_agents": self.lost,
            "reported": sorted(int(m["proc"]) for m, _ in parts),
            "sync": {str(m["proc"]): m.get("sync", {}) for m, _ in parts},
            "rejected_by_coordinator": dict(self.rejected),
            "coordinator_cpu_s": self._cpu_s,
            "startup_s": (self._go_wall or self._opened_at) - self._opened_at,
            "crashes": self.crash_events,
            "external": {a: x for m, _ in parts for a, x in m["summary"].get("external", {}).items()},
        }

    def _run_phase(self) -> list[tuple[dict[str, Any], dict[str, Any]]]:
        """Aggregate the windows and take the results, until every live process has
        reported (or is lost); returns the results by process."""
        self._reset_windows()
        t0 = time.perf_counter()
        cpu0 = time.process_time()
        last_progress = last_status = 0.0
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
            if self.partial_due(now):
                self.write_partial()
        self._cpu_s = time.process_time() - cpu0
        if self.progress is not None:
            self.progress(self._progress_tick(), self.total_ticks, time.perf_counter() - t0)
        done = self._status()
        done["done"] = True
        self._status_pub.put(P.seal_msg(self._cstatus_ch, done))
        return [i.result for i in sorted(self.procs.values(), key=lambda i: i.proc) if i.result is not None]

    def _running(self, item: zsession.Item) -> None:
        tag, key, payload, _ = item
        if tag == "win":
            self._batch(key, payload)
        elif tag == "live":
            self._liveliness(key, payload)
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
            elif msg["beat"] <= sender.status_beat:
                wire.count(self.rejected, "seq")  # a replay: it proves nothing about the process now
            else:
                sender.status, sender.status_beat = msg, msg["beat"]
                sender.last_seen = time.monotonic()
                self._warn_slow(p, msg["sync"])
                self._tick_seen = max(self._tick_seen, msg["tick"])
                if self.out is not None:
                    self._keep_sample(p, msg)
                if self.on_status is not None:
                    self.on_status(p, msg)
        elif tag == "result":
            self._result(key, payload)
        elif tag == "interrupt":
            self.log(f"coordinator: {payload.decode()}: stopping at window {self._window_seen()} (or the next "
                     f"one: the processes agree on it) and gathering the results")
            self._stop(payload.decode())
