"""The join: processes say hello, are admitted or rejected, get ``start`` until each is
ready (then the coordinator sends ``go``)."""

from __future__ import annotations

import queue
import time
from typing import Any

from cosim import config
from cosim.deploy import protocol as P
from cosim.deploy.coordinator.bus import Bus
from cosim.deploy.coordinator.plan import Log, Plan
from cosim.deploy.coordinator.roster import ProcInfo, Roster
from cosim.deploy.protocol import proc_life_of_key
from cosim.net import zsession


class Interrupted(Exception):
    """The run was interrupted (:meth:`Coordinator.interrupt`) before it started: nothing to gather."""


def start_msg(plan: Plan, roster: Roster) -> dict[str, Any]:
    """The ``start`` message: the resolved configuration, the processes, the windows."""
    return {
        "type": "start", "protocol": P.PROTOCOL, "run_id": plan.run_id,
        "cfg": config.dumps(plan.cfg),
        "procs": roster.assignment(),
        "instances": roster.instances(),
        "window_ticks": plan.window_ticks, "total_ticks": plan.total_ticks,
        "window_rule": plan.window_rule(),
        "timeout_s": plan.run.deploy.process_wait_s,  # 2T + 5: the coordinator's own timeout first
        "status_ticks": plan.status_ticks, "realtime": plan.realtime,
        "crashes": {str(c.agent): c.die_window for c in plan.crashes},  # die after this window
        "restarts": {str(c.agent): c.back_window for c in plan.crashes},  # its new life from this window
    }


class Join:
    """Admits the processes of ``plan``'s run into ``roster`` from what comes on
    ``bus``, and sends them ``start`` until each is ready."""

    def __init__(self, plan: Plan, bus: Bus, roster: Roster, say: Log) -> None:
        self.plan = plan
        self.bus = bus
        self.roster = roster
        self.say = say

    def wait(self) -> None:
        """Until every agent is hosted exactly once and each process is ready
        (:class:`cosim.deploy.protocol.DeployError` after ``deploy.startup_timeout_s``;
        :class:`Interrupted` on an interrupt)."""
        plan, bus, roster = self.plan, self.bus, self.roster
        deadline = time.monotonic() + plan.startup_timeout_s
        self.say(f"coordinator: waiting for agent processes of run {plan.run_id!r} "
                 f"({plan.n} agents) on {bus.where()}")
        started = False
        next_start = 0.0
        while True:
            now = time.monotonic()
            if now > deadline:
                missing = sorted(set(range(plan.n)) - set(roster.hosted()))
                waiting = sorted(p.proc for p in roster if not p.ready)
                raise P.DeployError(
                    f"coordinator: agent processes did not {'get ready' if started else 'join'} within "
                    f"{plan.startup_timeout_s:g} s (deploy.startup_timeout_s); "
                    + (f"agents without a process: {missing}" if missing else f"processes not ready: {waiting}"))
            if not started and roster.covered():
                self.check_crash_hosting()
                started = True
                self.say(f"coordinator: {len(roster)} process(es) joined, sending start")
            if started:
                if all(p.ready for p in roster):
                    return
                if now >= next_start:  # until each process is ready (its first message may be missed)
                    bus.send(start_msg(plan, roster))
                    next_start = now + 0.25
            try:
                item = bus.get(timeout=0.25)
            except queue.Empty:
                continue
            if item[0] == "interrupt":
                raise Interrupted(f"{item[2].decode()} before the run started")
            self.take(item, started)

    def check_crash_hosting(self) -> None:
        """A crashing agent runs alone in its process (DeployError if not)."""
        for c in self.plan.crashes:
            info = next(p for p in self.roster if c.agent in p.agents)
            if info.agents != [c.agent]:
                raise P.DeployError(
                    f"coordinator: agent {c.agent} crashes (faults[{c.fault}]), and in a deployment a crash "
                    f"kills its process: it must run alone in one (cosim agent --agents {c.agent}), "
                    f"not with {info.agents}")

    def take(self, item: zsession.Item, started: bool) -> None:
        """One item of the queue while joining (``started``: ``start`` is being sent)."""
        tag, key, payload, _ = item
        bus, roster = self.bus, self.roster
        if tag == "live":
            p, life = proc_life_of_key(key)
            if p is None:
                bus.count("proc")  # not a token of a process as the keys spell it
                return
            info = roster.get(p)  # admitted: it declared its token before its hello
            if payload == b"-" and info is not None and life == info.life and bus.token_gone(key):
                raise P.DeployError(f"coordinator: agent process {p} (agents {info.agents}) went away "
                                    f"before the run started")
            return
        if tag != "hello":
            return
        p, msg = bus.open_msg("hello", key, payload, P.HELLO_TYPES)
        if p is None or msg is None:
            return
        if msg["type"] in ("error", "ready"):
            if not roster.is_from(msg, p):  # not a process of the run (a rejected one, or an earlier run's)
                bus.count("control")
            elif msg["type"] == "error":
                raise P.DeployError(f"coordinator: agent process {p} failed: {msg['message']}")
            else:
                roster[p].ready = True
            return
        if p in roster and roster.is_from(msg, p):
            return  # its hello again
        agents = msg["agents"]
        reason = self._bad_hello(p, agents)
        if reason is None and msg["protocol"] != P.PROTOCOL:
            reason = f"protocol {msg['protocol']} (coordinator speaks {P.PROTOCOL})"
        if reason is None and started:
            reason = "the run has started"
        if reason is not None:
            bus.reject(p, msg, reason)
            return
        roster.add(ProcInfo(p, sorted(agents), msg["pid"], msg["host"]), msg["instance"])
        self.say(f"coordinator: process {p} joined with agents {sorted(agents)} "
                 f"(pid {msg['pid']} on {msg['host']})")

    def _bad_hello(self, p: int, agents: list[int]) -> str | None:
        n = self.plan.n
        if not agents:
            return "no agent list"
        if len(set(agents)) != len(agents) or min(agents) != p:
            return "agents must be distinct and the process id its lowest agent"
        if not all(0 <= a < n for a in agents):
            return f"the scenario has agents 0 to {n - 1}"
        dup = sorted(set(self.roster.hosted()) & set(agents))
        if dup:
            return f"agents {dup} are hosted by another process, which joined first"
        return None
