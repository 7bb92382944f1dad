"""The co-simulation kernel: one SimPy environment, one control and one beacon
process per agent, a transport between them, and a recorder.

SimPy time is counted in ticks of ``sim.dt``. At every tick, in this order:
the clock process (the transport's per-tick hook), every agent's control step
(URGENT priority), then the recorder and the beacons (NORMAL priority).

Time spent compiling kernels (numba, the first run after an install or an edit) is not
the run's: :func:`warm_up` loads or compiles them before the clock starts, and what
compiles during a run is left out of its wall time (``compile_s`` in the summary).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Generator
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import simpy

from cosim import config
from cosim import faults as F
from cosim.config import build
from cosim.config.runspec import RunSpec, replaced
from cosim.model.components import ComponentError, UserCode
from cosim.model.tick import Own
from cosim.net.medium import Medium, PacketCounters
from cosim.net.transport import InProcess, Transport
from cosim.sim import summary
from cosim.sim.agent import Agent, Override
from cosim.sim.external import ExternalAgent
from cosim.sim.pacing import Pacer
from cosim.sim.recorder import Recorder
from cosim.sim.team import Tables, Team, TeamOverride
from radios import kernels as E
from radios.channel import outage

Cfg = dict[str, dict[str, Any]]
Progress = Callable[[int, int, float], None]  # (tick, total ticks, wall seconds)


@dataclass
class Result:
    cfg: Cfg
    summary: dict[str, Any]
    timeseries: dict[str, npt.NDArray[Any]] = field(repr=False)


#: builds the transport of a simulation around its medium
TransportFactory = Callable[[Medium], Transport]


def transport_for(run: RunSpec) -> TransportFactory:
    """The transport ``sim.transport`` names: ``inproc`` or ``zenoh`` (one process)."""
    kind = run.execution.transport
    if kind == "inproc":
        return InProcess
    if kind == "zenoh":
        from cosim.net.zenoh_transport import ZenohTransport

        return ZenohTransport
    raise ValueError(f"sim.transport must be inproc or zenoh, got {kind!r}")


def in_space(transport: Transport, faults: tuple[F.Fault, ...]) -> None:
    """Place ``transport`` in space (its positions with the altitudes, its wire's records
    with them: :data:`cosim.net.wire.SPACE`), or a :class:`ConfigError` for what a run in
    space does not have yet: faults, a transport that cannot carry the altitude."""
    place = getattr(transport, "in_space", None)
    if faults or place is None:
        what = "[[faults]]" if faults else f"the {transport.name!r} transport"
        raise config.ConfigError(f"scenario.dimensions = 3: {what} is not supported in space yet "
                                 f"(a run in space has no faults)")
    place()


class Simulation:
    """A run of a resolved configuration (see :func:`cosim.config.resolve`), or of its
    spec (:func:`cosim.config.spec`: a table is made one, once, here).

    Built once, in one direction: the fault log, the medium (radio, receivers' checks,
    faults on the medium: :func:`cosim.config.build.medium`), the transport around it
    (``transport``, a factory; default: :func:`transport_for`), then the agents
    ``agent_ids`` (default: all) with their send and inbox and their faults, and
    ``override``, an external policy's hook on every agent's control ticks (None: the
    paper's controller; see :data:`cosim.sim.agent.Override`), which makes every agent run
    its own processes; or ``team_override``, the same hook for the whole team at once
    (:class:`cosim.sim.team.TeamOverride`: the team's members keep their compiled ticks
    and the hook acts on all of them after each; the other agents get it as their
    ``override``). The results are the same, bit for bit, if the two hooks do the same.

    :meth:`run` runs to the horizon; :meth:`advance` runs to a given tick and pauses
    there, for a caller that acts between ticks (:mod:`cosim.env`)."""

    def __init__(self, run: RunSpec | Cfg, agent_ids: list[int] | None = None,
                 transport: TransportFactory | None = None, override: Override | None = None,
                 team_override: TeamOverride | None = None) -> None:
        if override is not None and team_override is not None:
            raise ValueError("Simulation: give override or team_override, not both")
        self.spec = s = config.spec(run)
        cfg = s.table  # for the builders of the parts only
        build.validate(cfg)
        self.cfg = cfg  #: the resolved table, for ``config.toml``
        self.seed = s.seed
        positions = np.array(s.team.positions, dtype=np.float64)
        self.n = s.team.n
        self.dt = s.time.dt
        self.total_ticks = s.time.total_ticks
        self.env = simpy.Environment()
        self.faults = s.faults
        self.fault_log = F.FaultLog(self.faults)
        self.medium = build.medium(cfg, self.fault_log)
        self.transport = (transport or transport_for(s))(self.medium)
        if s.team.dims == 3:
            in_space(self.transport, self.faults)
        ap = build.agent(cfg)
        self.params = ap
        ids = sorted(agent_ids) if agent_ids is not None else list(range(self.n))
        self.state = np.zeros((len(ids), len(Own)))  # one row per hosted agent, in id order
        self.transport.attach(ids, self.state)
        tr = self.transport
        external = set(s.team.external) & set(ids)
        if external and not getattr(tr, "hosts_external", False):
            raise config.ConfigError(
                f"scenario.external = {sorted(s.team.external)}: agents run outside the "
                f"co-simulation need a real-time deployment (cosim deploy --realtime), not {tr.name!r}")
        self.user = UserCode()  #: its agents' calls into user code (halted when the run is interrupted)
        self.tables = Tables(len(ids), self.n, ap.estimator.window, ap.nbr.rule == "fixed")
        self.agents = [(ExternalAgent if i in external else Agent)(
                           self.env, i, positions[i], ap, self.n, tr.broadcast, tr.inbox, self.state[k],
                           tuple(f for f in self.faults if isinstance(f, F.AgentFault) and f.agent == i),
                           self.fault_log, override, self.user, self.tables, k)
                       for k, i in enumerate(ids)]
        #: the clock, and the agents with nothing of their own in Python, run by compiled calls
        crashes: dict[int, int] = {}  # each agent's first crash, tick
        for f in self.faults:
            if isinstance(f, F.Crash):
                crashes[f.agent] = min(crashes.get(f.agent, self.total_ticks + 1), s.time.ticks(f.start))
        self.team = Team(self.env, self.agents, self.state, self.tables, ap, tr, crashes,
                         threads=s.execution.threads, override=team_override)
        if team_override is not None:  # the agents the team does not run get the hook one by one
            for a in self.agents:
                if a.team is None:
                    a.override = team_override
        self.recorder = Recorder(self.agents, self.n, self.dt,
                                 s.time.sample_ticks, ap.channel, s.team.dims)
        self.wall_s = 0.0  #: wall time of the run so far, compiling left out, s
        self.compile_s = 0.0  #: spent compiling kernels for it: :meth:`warm_up` and during the run, s
        self.pacer: Pacer | None = None  #: the pacing of the last run (None: as fast as it goes)
        self.complete = False
        self.error: str | None = None  #: why the run stopped early, if a component failed (cosim.model.components)
        self._started = False

    @property
    def r_star(self) -> float:
        """The optimal spacing argmax J, m (computed when first asked for)."""
        return self.params.channel.r_star

    def _crash(self, f: F.Crash, agent: Agent) -> Generator[simpy.events.Event, Any, None]:
        grid = self.spec.time
        yield self.env.timeout(grid.ticks(f.start))
        agent.crash()
        self.fault_log.event(self.env.now * self.dt, f.index, "crash", agent.id)
        if f.restart is not None:
            yield self.env.timeout(grid.ticks(f.restart) - grid.ticks(f.start))
            agent.restart()
            self.fault_log.event(self.env.now * self.dt, f.index, "restart", agent.id)

    def warm_up(self, progress: E.CompileProgress | None = None) -> None:
        """:func:`warm_up` of this simulation's configuration, before it runs (its seconds
        in :attr:`compile_s`, not in the run's wall time)."""
        self.compile_s += warm_up(self.spec, progress)

    def start(self) -> None:
        """Start the processes, once: the clock, the agents, the crash faults, the recorder."""
        if self._started:
            return
        self.team.start()  # the clock first: every tick starts with the transport's deliveries
        for a in self.agents:
            a.start()
        by_id = {a.id: a for a in self.agents}
        for f in self.faults:
            if isinstance(f, F.Crash) and f.agent in by_id:
                self.env.process(self._crash(f, by_id[f.agent]))
        self.env.process(self.recorder.process(self.env))
        self._started = True

    def advance(self, until: int) -> int:
        """Run up to tick ``until`` (at most the horizon) and pause there, before anything of
        that tick runs; returns the tick reached. Pausing changes nothing: a run advanced
        in any steps is the run in one go (SimPy keeps the order of what is scheduled)."""
        self.start()
        until = min(int(until), self.total_ticks)
        t0, c0 = time.perf_counter(), E.compile_seconds()
        try:
            if until > int(self.env.now):
                self.env.run(until=until)
        finally:
            compiled = E.compile_seconds() - c0  # a kernel first called now (not by warm_up)
            self.compile_s += compiled
            self.wall_s += time.perf_counter() - t0 - compiled
        self.complete = int(self.env.now) >= self.total_ticks
        return int(self.env.now)

    def run(self, progress: Progress | None = None, chunk: int = 250, pace: Pacer | None = None,
            metrics: bool = True, interruptible: Callable[[], AbstractContextManager[Any]] | None = None) -> Result:
        """Run to the horizon (or until interrupted: Ctrl-C, or a component's
        :class:`~cosim.model.components.ComponentError`, in ``summary["error"]``, gives a
        result with ``complete = False``; an interrupt after the last tick leaves it
        complete); with ``pace``, held to its factor of the wall clock (the same result;
        ``summary["realtime"]`` says how well it kept time); ``metrics``: see :meth:`result`.
        ``interruptible``: the context within which the ticks run, and nothing else (the
        commands' signal handling: :mod:`cosim.cli.signals`), so that a signal never
        interrupts the making of the result."""
        t0 = time.perf_counter()
        self.pacer = pace
        if pace is not None:
            chunk = pace.chunk
        try:
            with interruptible() if interruptible is not None else contextlib.nullcontext():
                now = int(self.env.now)
                if pace is not None and now == 0:
                    now = self.advance(1)  # loads the compiled kernels: not paced
                while now < self.total_ticks:
                    if pace is not None:
                        pace.before(now)
                    first, now = now, self.advance(now + chunk)
                    if pace is not None:
                        pace.after(first, now)
                    if progress is not None:
                        progress(now, self.total_ticks, time.perf_counter() - t0)
        except KeyboardInterrupt:
            self.complete = int(self.env.now) >= self.total_ticks  # every tick done: nothing lost
        except ComponentError as e:  # user code failed: the run stops where it was, its outputs kept
            self.complete = False
            self.error = str(e)
            self.transport.stop(self.error)  # in a deployment, the other processes stop with it
        return self.result(metrics)

    def close(self) -> None:
        self.team.close()
        self.transport.close()
        self.medium.close()

    def counters(self) -> PacketCounters:
        return self.medium.counters

    def packets(self) -> dict[str, Any]:
        """The summary's ``packets`` section as it stands now (:func:`cosim.sim.summary.packets`):
        the medium's counters with what the agents took as ``delivered``; what a deployed
        process's status carries too."""
        ring = self.transport.ring
        dead_open = ring.open_for({a.id for a in self.agents if not a.alive})
        return summary.packets(self.counters().as_dict(), [a.counters() for a in self.agents],
                               self.transport.in_flight(), receiver_down=ring.untaken + dead_open,
                               down_in_flight=dead_open)

    def result(self, metrics: bool = True) -> Result:
        """The run's result as it stands now (the last window flushed, a final sample);
        without ``metrics`` its summary holds the counters alone (``packets``, ``faults``,
        ``links_born``, ``links_died``, ``coherence``, the coherence time (s) each of its
        links measured, and ``dither``, the amplitude (m) each ran: what a deployment takes of each
        process's part)."""
        tick = int(self.env.now)
        self.transport.flush()
        self.recorder.sample(tick)
        ts = self.recorder.arrays()
        ac = [a.counters() for a in self.agents]
        counts: dict[str, Any] = {"packets": self.packets(), "links_born": sum(c["links_born"] for c in ac),
                                  "links_died": sum(c["links_died"] for c in ac),
                                  "faults": {"injected": self.fault_log.as_list(), "events": self.fault_log.events}}
        if (medium := self.medium.summary()) is not None:  # a MAC or shadowing: its raw counters
            counts["medium"] = medium
        coherence = np.concatenate([a.coherence() for a in self.agents] or [np.empty(0)])
        dither = np.concatenate([a.dither() for a in self.agents] or [np.empty(0)])
        if not metrics:  # a deployment's part: the coherence times and dithers of its links, for the merge
            return Result(self.cfg, {**counts, "coherence": coherence.tolist(), "dither": dither.tolist(),
                                     **self._error()}, ts)
        wall = self.pacer.elapsed_s if self.pacer is not None else self.wall_s  # paced: waits included
        ts.update(summary.seen_series(self.spec, self.params, ts))
        s = summary.summarize(self.spec, self.params, ts, end_tick=tick, wall_s=wall, compile_s=self.compile_s,
                              complete=self.complete, transport=self.transport.name, **counts, coherence=coherence,
                              dither=dither)
        if self.pacer is not None:
            s["realtime"] = self.pacer.report()
        s.update(self._error())
        return Result(self.cfg, s, ts)

    def _error(self) -> dict[str, str]:
        return {} if self.error is None else {"error": self.error}


def warm_up(run: RunSpec | Cfg, progress: E.CompileProgress | None = None) -> float:
    """Load every compiled kernel a run of ``run`` calls from numba's cache, or compile
    those it does not hold (after an install or an edit: about 10 s in all), before a
    clock starts: the whole team in process (external agents simulated here), long enough
    for the first beacons to be delivered (the medium's lookahead and a few ticks: ticks
    with an inbox, the ring, link births, a sample every tick), and a link's outage.
    ``progress`` is called as kernels compile (:func:`radios.kernels.compiling`; never
    when they all load). Returns the seconds it took."""
    t0 = time.perf_counter()
    s = config.spec(run)
    dt = s.time.dt
    c = replaced(s, {"sim.transport": "inproc", "scenario.external": [], "sim.sample_interval": dt,
                     "sim.duration": (3 + build.medium(s.table).lookahead_ticks() + 2) * dt})
    with E.compiling(progress):
        sim = Simulation(c)
        try:
            sim.run(metrics=False)
        finally:
            sim.close()
        outage(np.array([50.0, 100.0]), sim.params.channel)
    return time.perf_counter() - t0
