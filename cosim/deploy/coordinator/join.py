"""The join: processes say hello, are admitted or rejected, get ``start`` until each is
ready, then ``go``."""

from __future__ import annotations

import queue
import time

import numpy as np

from cosim.deploy import protocol as P
from cosim.deploy.coordinator.liveness import Liveness
from cosim.deploy.coordinator.state import Interrupted, ProcInfo
from cosim.deploy.protocol import proc_life_of_key
from cosim.net import wire, zsession


class Join(Liveness):
    """Admits the processes of the run and starts them."""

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

    def _joining(self, item: zsession.Item, started: bool) -> None:
        tag, key, payload, _ = item
        if tag == "live":
            p, life = proc_life_of_key(key)
            if p is None:
                wire.count(self.rejected, "proc")  # not a token of a process as the keys spell it
                return
            info = self.procs.get(p)  # admitted: it declared its token before its hello
            if payload == b"-" and info is not None and life == info.life \
                    and P.token_gone(self._z, key, self.rejected):
                raise P.DeployError(f"coordinator: agent process {p} (agents {info.agents}) went away "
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
