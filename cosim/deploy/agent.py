"""An agent process: hosts some agents of a deployed run (``cosim agent``).

1. opens its zenoh session, subscribes to the coordinator's control messages and
   statuses and to the other processes' batches, declares its liveliness token
   ``cosim/<run>/alive/proc/<p>`` (``p`` is its lowest agent id), and says hello (its
   agents) until the coordinator's ``start`` comes: the configuration, the processes,
   the windows;
2. builds its part of the simulation (:class:`cosim.sim.kernel.Simulation` with its
   agents and a :class:`cosim.deploy.sync.WindowTransport`), says ``ready`` and
   waits for ``go``;
3. runs to the horizon (or to the coordinator's ``stop``), publishing a status and
   its agents' latest states every ``deploy.status_interval_s`` of simulated time;
4. sends its recordings and counters (``cosim/<run>/result/<p>``) until the
   coordinator acknowledges them, and closes its session.
"""

from __future__ import annotations

import dataclasses
import os
import queue
import secrets
import socket
import time
import tomllib
from collections.abc import Callable, Sequence
from typing import Any, cast

from cosim import config
from cosim.config.runspec import RunSpec
from cosim.deploy import protocol as P
from cosim.deploy.control import ControlReader, coordinator_gone
from cosim.deploy.cputime import threads_cpu
from cosim.deploy.early import EarlyBatches
from cosim.deploy.inbox import Inbox
from cosim.deploy.peers import Peers, batch_channels
from cosim.deploy.plan import WindowPlan
from cosim.deploy.schedule import WindowSchedule
from cosim.deploy.sync import WindowTransport
from cosim.net import auth, wire, zsession

Log = Callable[[str], None]


def _nolog(_: str) -> None:
    return None


def _drop(_: Any) -> None:
    return None


class AgentProcess:
    """One agent process of run ``run_id`` hosting ``agents``; ``secret``: the run's
    (:mod:`cosim.net.auth`), the coordinator's."""

    def __init__(self, agents: Sequence[int], run_id: str, spec: zsession.SessionSpec, *, secret: bytes,
                 startup_timeout_s: float = 120.0, log: Log = _nolog, life: int = 0) -> None:
        self.check_args(agents, startup_timeout_s, life)
        self.agents = sorted(int(a) for a in agents)
        self.proc = self.agents[0]
        self.keys = zsession.Keys(run_id)
        # reaching the coordinator is part of the wait for its start: one bound for both
        self.spec = dataclasses.replace(spec, connect_timeout_s=startup_timeout_s)
        self.startup_timeout_s = startup_timeout_s
        self.log = log
        #: what it reads: its Inbox once the session is open (the others' batches from a FIFO channel, the rest
        #: through callbacks into ``_cb``)
        self.q: zsession.ItemQueue = queue.SimpleQueue()
        self._cb: queue.SimpleQueue[zsession.Item] = queue.SimpleQueue()
        self.transport: WindowTransport | None = None
        #: this process's random id, in every message it sends and bound to its batches' tags: the
        #: coordinator admits one instance per process id (a second one claiming the agents is rejected)
        self.instance = secrets.token_hex(8)
        self.life = life  #: 0, or the new life of a crashed agent's process (see cosim.deploy.crashes)
        a, k = auth.RunAuth(secret, run_id), self.keys
        self.auth = a
        self._hello_ch = a.channel("hello", k.hello(self.proc))
        self._status_ch = a.channel("status", k.status(self.proc))
        self._result_ch = a.channel("result", k.result(self.proc))
        self._replay_ch = a.channel("replay", k.replay(self.proc), self.instance)
        self._coord_ch = a.channel("status", k.status("coordinator"))
        self.rejected: dict[str, int] = {}  #: what failed a check before the transport (then its counters)
        self.ctl = ControlReader(a.channel("ctl", k.ctl), self.rejected)
        self._given_away = False  # a start gave this process id to another instance
        self._replay: dict[int, bytes] = {}
        self._early = EarlyBatches()  # the others' batches come while joining (a new life)
        self._beat = 0  # counts its statuses (the coordinator takes only newer ones)
        self._declared: list[Any] = []  # external agents' subscribers and publishers, undeclared at the end

    @staticmethod
    def check_args(agents: Sequence[int], startup_timeout_s: float, life: int) -> None:
        """Refuse bad arguments (ConfigError naming the flag), before any secret is read."""
        if not agents:
            raise config.ConfigError("--agents: an agent process needs at least one agent")
        if len(set(agents)) != len(agents) or min(agents) < 0:
            raise config.ConfigError(f"--agents: agent ids must be distinct and >= 0, got {list(agents)}")
        if not startup_timeout_s > 0:
            raise config.ConfigError(f"--startup-timeout must be > 0 s, got {startup_timeout_s!r}")
        if life < 0:
            raise config.ConfigError(f"--life must be >= 0, got {life!r}")

    # -- the whole life --------------------------------------------------------------------
    def run(self) -> int:
        """Join, run, report. Returns the process exit code (0: complete, 1: stopped early)."""
        self._born = time.monotonic()
        with zsession.open_session(self.spec) as z:
            self._z = z
            import zenoh

            # before the hello: a new life must not miss a batch the others send once it is admitted
            inbox = Inbox(z, self.keys, self.proc)
            self.q, self._cb = inbox, inbox.callbacks
            subs = [
                z.declare_subscriber(self.keys.ctl, zsession.queue_handler(self._cb, "ctl")),
                z.declare_subscriber(self.keys.status("coordinator"), zsession.queue_handler(self._cb, "coord")),
                # the others' warm-up puts (cosim.deploy.sync.warm_path): a route to take them, never read
                z.declare_subscriber(self.keys.warm("*"), _drop, allowed_origin=zenoh.Locality.REMOTE),
                z.liveliness().declare_subscriber(self.keys.alive("coordinator"),
                                                  zsession.liveliness_handler(self._cb, "live"), history=True),
            ]
            if self.life:
                subs.append(z.declare_subscriber(self.keys.replay(self.proc),
                                                 zsession.queue_handler(self._cb, "replay")))
            who = f"proc/{self.proc}" + (f"/{self.life}" if self.life else "")
            token = z.liveliness().declare_token(self.keys.alive(who))
            self._hello = z.declare_publisher(self.keys.hello(self.proc))
            try:
                return self._life()
            except P.DeployError as e:
                self._say({"type": "error", "message": str(e)})
                raise
            finally:
                if self.transport is not None:
                    self.transport.close()
                token.undeclare()
                for s in [*subs, *self._declared]:
                    s.undeclare()
                self._hello.undeclare()
                inbox.close()

    def _tr(self) -> WindowTransport:
        if self.transport is None:  # pragma: no cover - built before the clock starts
            raise P.DeployError(f"process {self.proc}: no transport yet")
        return self.transport

    def _say(self, msg: dict[str, Any]) -> None:
        msg["proc"], msg["instance"] = self.proc, self.instance
        if self.life:
            msg["life"] = self.life
        self._hello.put(P.seal_msg(self._hello_ch, msg))

    def _life(self) -> int:
        start = self._join()
        sim = self._build(start)
        self._warm_up(sim.spec)
        self._say({"type": "ready"})
        tr = self._tr()
        if self.life:  # a new life: the others wait for it, no go
            tr.replay = self._replay
            self._replay = {}
        else:
            go = self._wait_ctl("go", self.startup_timeout_s, "the coordinator's go")
            tr.start_clock(go.get("t0"))
        direct = len(list(self._z.info.peers_zid()))
        self.log(f"process {self.proc}: running agents {self.agents}, {time.monotonic() - self._born:.2f} s after "
                 f"its start (CPU {time.process_time():.2f} s)"
                 + (f", linked to {direct} zenoh peer(s) directly" if direct else ""))
        t_start = time.perf_counter()
        threads0 = threads_cpu()
        cpu0, main0 = time.process_time(), time.thread_time()
        try:
            res = sim.run(metrics=False)  # the coordinator summarizes the merged run
        except P.StopRun as e:
            self.log(f"process {self.proc}: {e}")
            sim.complete = False
            res = sim.result(metrics=False)
        if sim.error is not None:  # a component failed (cosim.model.components): the run stopped there
            self.log(f"process {self.proc}: {sim.error}")
        wall = time.perf_counter() - t_start
        tr.stats.extra["cpu_s"] = time.process_time() - cpu0  # every thread of the process
        tr.stats.extra["main_cpu_s"] = time.thread_time() - main0  # the simulation's thread alone
        for name, cpu in threads_cpu().items():  # and each other thread's (zenoh's), by name
            tr.stats.extra[f"thread_cpu_s:{name}"] = cpu - threads0.get(name, 0.0)
        if tr.external:  # the sync section holds numbers alone: the summary carries these
            res.summary["external"] = {str(k.agent): k.summary() for k in tr.external.values()}
        self._status(int(sim.env.now))  # the last one, with the counters of the results (a stop sends none)
        return self._report(sim, res, wall)

    # -- joining ---------------------------------------------------------------------------
    def _join(self) -> dict[str, Any]:
        hello = {"type": "hello", "protocol": P.PROTOCOL, "agents": self.agents, "pid": os.getpid(),
                 "host": socket.gethostname()}
        deadline = self._born + self.startup_timeout_s  # from before the session was opened
        next_hello = 0.0
        start: dict[str, Any] | None = None
        chunks: dict[int, list[bytes]] = {}
        early: list[bytes] = []  # replay chunks come before the restart: authentic ones only
        while True:
            now = time.monotonic()
            if now >= next_hello:  # until the coordinator's start proves the path works
                self._say(dict(hello))
                next_hello = now + 0.25
            if now > deadline:
                raise self._no_start()
            try:
                item = self.q.get(timeout=min(0.25, max(0.0, deadline - now)))
            except queue.Empty:
                continue
            tag, _, payload, _ = item
            if tag in ("win", "coord"):
                self._early_item(item)
                continue
            if tag == "replay":
                if start is None:  # the chunks may overtake the restart message
                    if self._replay_ch.open(payload) is None:  # bound to this instance: checked at once
                        wire.count(self.rejected, "mac")
                    else:
                        early.append(payload)
                    continue
                self._replay_chunk(payload, start, chunks)
                if len(chunks) == start["replay_chunks"]:
                    return start
                continue
            if tag != "ctl":
                continue
            msg = self.ctl.read(payload)
            if msg is None:
                continue
            t = msg["type"]
            self._check_refused(msg)
            if t not in ("start", "restart"):
                continue
            if msg["instances"].get(str(self.proc)) != self.instance:
                self._given_away |= str(self.proc) in msg["instances"]
                continue  # not for this process: another one's, or stale
            if self.life and t == "restart" and msg["proc"] == self.proc and msg["life"] == self.life:
                if start is None:
                    self.ctl.adopt(msg)
                    start = msg
                    self._early.know(self._batch_channels(msg), self.rejected)
                    for c in early:
                        self._replay_chunk(c, start, chunks)
                    if len(chunks) == start["replay_chunks"]:
                        return start
                next_hello = now + 3.0  # the replay is on its way; ask again if it does not come
                continue
            if not self.life and t == "start":
                self.ctl.adopt(msg)
                return msg

    def _check_refused(self, msg: dict[str, Any]) -> None:
        """A DeployError if the control message ``msg`` rejects this process or aborts the run."""
        if msg["type"] == "reject" and msg["proc"] == self.proc and msg["instance"] == self.instance:
            raise P.DeployError(f"process {self.proc}: the coordinator rejected it: {msg['reason']}")
        if msg["type"] == "abort" and self.instance in msg["to"]:
            raise P.DeployError(f"the coordinator aborted the run: {msg['reason']}")

    def _early_item(self, item: zsession.Item) -> None:
        """While joining: another process's batch (kept for the transport, once built, as
        :class:`EarlyBatches` keeps them: a new life's first ones may come now), or the
        coordinator's status (a run under way: its tag at least says whether this
        process's secret is the run's)."""
        if item[0] == "win":
            self._early.add(item, self.rejected)
        elif self._coord_ch.open(item[2]) is None:
            wire.count(self.rejected, "mac")

    def _batch_channels(self, start: dict[str, Any]) -> dict[str, auth.Channel]:
        """The tags of the other processes' batches that ``start`` names, by key."""
        instances = {p: str(i) for k, i in start["instances"].items() if (p := zsession.key_id(k)) is not None}
        return {self.keys.win(p): ch for p, ch in batch_channels(self.auth, self.keys, self.proc, instances).items()}

    def _no_start(self) -> P.DeployError:
        """The error of a join that got no start in time, with what this process saw."""
        bad = self.rejected.get("mac", 0)
        return P.DeployError(
            f"process {self.proc}: no start from a coordinator of run {self.keys.run_id!r} within "
            f"{self.startup_timeout_s:g} s (is it running, and reachable at {list(self.spec.connect)}?)"
            + (f"; {bad} message(s) from the coordinator (on {self.keys.ctl} or "
               f"{self.keys.status('coordinator')}) were not authentic with this process's secret "
               f"(is it the coordinator's? see --secret-file)" if bad else "")
            + ("; the coordinator gave this process id to another process" if self._given_away else ""))

    def _replay_chunk(self, payload: bytes, start: dict[str, Any], chunks: dict[int, list[bytes]]) -> None:
        """File one chunk of the log of windows to replay (see :mod:`cosim.deploy.crashes`)."""
        from cosim.deploy import crashes

        body = self._replay_ch.open(payload)
        if body is None:
            wire.count(self.ctl.rejected, "mac")
            return
        got = crashes.unpack_replay(body)
        if got is None or got[1] != start["replay_chunks"]:
            wire.count(self.ctl.rejected, "control")
            return
        chunks[got[0]] = got[2]
        if len(chunks) == got[1]:
            aggs = [a for i in range(got[1]) for a in chunks[i]]
            if len(aggs) != int(start["resume_window"]):
                raise P.DeployError(f"process {self.proc}: the replay holds {len(aggs)} windows, "
                                    f"{start['resume_window']} expected")
            self._replay = dict(enumerate(aggs))

    def _build(self, start: dict[str, Any]) -> Any:
        from cosim.sim.kernel import Simulation

        if start["protocol"] != P.PROTOCOL:
            raise P.DeployError(f"coordinator speaks protocol {start['protocol']}, this process {P.PROTOCOL}")
        try:
            run = config.spec(config.resolve(tomllib.loads(start["cfg"])))
        except (config.ConfigError, tomllib.TOMLDecodeError, KeyError, TypeError, ValueError) as e:
            raise P.DeployError(f"process {self.proc}: bad configuration from the coordinator: {e}") from None
        try:
            procs = {int(p): [int(a) for a in ids] for p, ids in start["procs"].items()}
        except ValueError:
            raise P.DeployError(f"process {self.proc}: bad process ids from the coordinator: "
                                f"{sorted(start['procs'])}") from None
        if procs.get(self.proc) != self.agents:
            raise P.DeployError(f"process {self.proc}: the coordinator assigned {procs.get(self.proc)}, "
                                f"this process hosts {self.agents}")
        plan = self._plan(start, procs)
        n = run.team.n
        if max(self.agents) >= n:
            raise P.DeployError(f"process {self.proc}: agent {max(self.agents)} does not exist ({n} agents)")
        dt = run.time.dt
        batch_ch = self.auth.channel("batch", self.keys.win(self.proc), self.instance)
        instances = {int(p): str(i) for p, i in start["instances"].items() if p.isdigit() and int(p) in procs}
        peers = Peers(self.auth, self.keys, self.proc, instances, plan.schedule, self.rejected, plan.down,
                      wire.layout(run.team.dims))

        def transport(medium: Any) -> WindowTransport:
            return WindowTransport(medium, self._z, self.keys, plan, self.q, n, dt, on_status=self._status,
                                   batch_ch=batch_ch, peers=peers, ctl=self.ctl, coord_ch=self._coord_ch)

        sim = Simulation(run, agent_ids=self.agents, transport=transport)
        tr = cast(WindowTransport, sim.transport)  # built by the factory above
        self.transport = tr
        for reason, k in self.rejected.items():  # from now on they are counted with the medium's
            wire.count(sim.medium.counters.foreign, reason, k)
        self.ctl.rejected = peers.rejected = sim.medium.counters.foreign
        if sim.total_ticks != plan.total_ticks:
            raise P.DeployError(f"process {self.proc}: horizon {sim.total_ticks} ticks, coordinator says "
                                f"{plan.total_ticks}")
        self._sim = sim
        self._externals(sim, tr)
        self._state_pubs = {i: self._z.declare_publisher(self.keys.state(i)) for i in self.agents}
        self._state_ch = {i: self.auth.channel("state", self.keys.state(i)) for i in self.agents}
        self._status_pub = self._z.declare_publisher(self.keys.status(self.proc))
        for item in self._early.take():
            tr._handle(item)
        return sim

    def _externals(self, sim: Any, tr: WindowTransport) -> None:
        """The links of the hosted external agents (:mod:`cosim.deploy.external`): each
        alone in its process, its beacons taken in, its inbox published."""
        from cosim.deploy.external import ExternalLink
        from cosim.sim.external import ExternalAgent

        slots = [a for a in sim.agents if isinstance(a, ExternalAgent)]
        if slots and len(self.agents) > 1:
            raise P.DeployError(f"process {self.proc}: an external agent (scenario.external) runs alone in its "
                                f"process; this one hosts {self.agents}")
        offsets = sim.params.beacon_offsets
        for a in slots:
            link = ExternalLink(a.id, self.keys, self.auth, sim.dt, sim.params.beacon_ticks,
                                offsets[a.id] if offsets else 0, sim.spec.deploy.silence_s)
            link.slot, a.forward = a, link.publish
            link.pub = self._z.declare_publisher(link.inbox)
            tr.external[link.key] = link
            self._declared += [link.pub, self._z.declare_subscriber(link.key, zsession.queue_handler(self._cb, "ext"))]
            self.log(f"process {self.proc}: external agent {a.id}: beacons on {link.key}, inbox on {link.inbox}")

    def _plan(self, start: dict[str, Any], procs: dict[int, list[int]]) -> WindowPlan:
        """This process's plan from the coordinator's start: the windows (their rule,
        :mod:`cosim.deploy.schedule`), the crash faults, the bounds."""
        rule, rt, total = start["window_rule"], start["realtime"], int(start["total_ticks"])
        try:
            windows = WindowSchedule.build(total, rule["lookahead"], beacon_ticks=rule["beacon_ticks"],
                                           phases=rule["phases"], cap=rule["cap"])
            down = {int(p): (int(d), int(start["restarts"][p])) for p, d in start["crashes"].items()}
        except (ValueError, KeyError) as e:
            raise P.DeployError(f"process {self.proc}: implausible windows or crashes from the coordinator: "
                                f"{e}") from None
        plan = WindowPlan(proc=self.proc, procs=procs, window_ticks=int(start["window_ticks"]), total_ticks=total,
                          timeout_s=float(start["timeout_s"]), status_ticks=int(start["status_ticks"]),
                          realtime=float(rt) if rt else None, resume_window=int(start.get("resume_window", 0)),
                          die_after=down[self.proc][0] if self.proc in down and not self.life else None,
                          schedule=windows, down=down)
        if plan.window_ticks != windows.longest or plan.status_ticks < 1:
            raise P.DeployError(f"process {self.proc}: implausible windows from the coordinator: {plan}")
        return plan

    def _warm_up(self, run: RunSpec) -> None:
        """Load every compiled kernel before the clock starts (:mod:`cosim.deploy.warm`),
        saying so if they compile (numba's cache missing or out of date: many seconds)."""
        from cosim.deploy import warm

        said: list[str] = []

        def compiling(done: int, total: int, name: str) -> None:
            if not said:
                said.append(name)
                self.log(f"process {self.proc}: compiling the kernels, once (numba keeps them in its cache)")

        took = warm.warm_up(run, compiling)
        self.log(f"process {self.proc}: warmed up in {took:.2f} s")

    def _wait_ctl(self, kind: str, timeout: float, what: str) -> dict[str, Any]:
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise P.DeployError(f"process {self.proc}: no {what} within {timeout:g} s")
            try:
                tag, key, payload, arrived = self.q.get(timeout=left)
            except queue.Empty:
                continue
            if coordinator_gone(self._z, self.keys, (tag, key, payload, arrived), self.ctl.rejected):
                raise P.DeployError(f"process {self.proc}: the coordinator went away while waiting for {what}")
            if tag != "ctl":
                if tag in ("win", "coord") and self.transport is not None:
                    self.transport._handle((tag, key, payload, arrived))  # a faster process's first batch
                continue
            msg = self.ctl.read(payload)
            if msg is None:
                continue
            if msg["type"] == kind:
                return msg
            if self.transport is not None:
                self.transport.control(msg)

    # -- while running ---------------------------------------------------------------------
    def _status(self, tick: int) -> None:
        """Status (JSON) and the latest state of each hosted agent (beacon records)."""
        tr = self._tr()
        sim = self._sim
        agents = []
        for a in sim.agents:
            row = tr.last_row(a.id)
            if row is not None:
                self._state_pubs[a.id].put(self._state_ch[a.id].seal(wire.encode_beacon(row, tr.run)))
            agents.append(P.agent_state(a))
        pk = sim.packets()  # as the results will count them (delivered: what the agents took)
        self._beat += 1
        self._status_pub.put(P.seal_msg(self._status_ch, {
            "type": "status", "proc": self.proc, "instance": self.instance, "beat": self._beat, "tick": tick,
            "t": tick * sim.dt,
            "total_ticks": sim.total_ticks, "agents": agents, "packets": pk,
            "sync": tr.stats.as_dict(), "in_flight": tr.in_flight(), **({"life": self.life} if self.life else {}),
        }))

    # -- reporting -------------------------------------------------------------------------
    def _report(self, sim: Any, res: Any, wall: float) -> int:
        tr = self._tr()
        meta = {
            "type": "result", "proc": self.proc, "instance": self.instance, "agents": self.agents,
            "complete": bool(sim.complete), **({"life": self.life} if self.life else {}),
            "end_tick": int(sim.env.now), "wall_s": wall, "sim_wall_s": float(sim.wall_s),
            "summary": res.summary, "in_flight": int(tr.in_flight()), "sync": tr.stats.as_dict(),
        }
        payload = P.pack_result(self._result_ch, meta, res.timeseries)
        pub = self._z.declare_publisher(self.keys.result(self.proc),
                                        congestion_control=_block())
        deadline = time.monotonic() + tr.plan.timeout_s  # as for an aggregate: the coordinator's wait first
        next_send = 0.0
        try:
            while True:
                now = time.monotonic()
                if now >= next_send:
                    pub.put(payload)
                    next_send = now + 0.5  # until acknowledged: a lost one costs half a second of the gathering
                if now > deadline:
                    raise P.DeployError(f"process {self.proc}: the coordinator did not acknowledge the results")
                try:
                    tag, key, body, _ = self.q.get(timeout=max(0.0, min(next_send, deadline) - now))
                except queue.Empty:
                    continue
                if coordinator_gone(self._z, self.keys, (tag, key, body, 0.0), self.ctl.rejected):
                    raise P.DeployError(f"process {self.proc}: the coordinator went away before taking the results")
                if tag == "ctl":
                    msg = self.ctl.read(body)
                    if msg is not None and msg["type"] == "ack" and msg["proc"] == self.proc:
                        break
        finally:
            pub.undeclare()
        self.log(f"process {self.proc}: done at tick {meta['end_tick']} "
                 f"({'complete' if sim.complete else 'stopped'}), {tr.stats.windows} windows, "
                 f"waited {tr.stats.wait_s:.2f} s of {wall:.2f} s")
        return 0 if sim.complete else 1


def _block() -> Any:
    import zenoh

    return zenoh.CongestionControl.BLOCK
