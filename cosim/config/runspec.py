"""A run's specification, typed and frozen: what the layers below the configuration
(``sim``, ``net``, ``deploy``, ``sweep``, ``env``) read instead of the nested table.

:func:`spec` builds a :class:`RunSpec` once from a resolved, validated table
(:func:`cosim.config.resolve`). Its :class:`TimeGrid` owns the tick ``dt``, the horizon
in ticks, the sample and beacon periods in ticks, and the seconds-to-ticks rules
(:mod:`radios.ticks`: one tolerance, for Python and the compiled kernels alike). The
table itself stays on the spec (:attr:`RunSpec.table`), a copy taken when the spec is
built, for writing ``config.toml``, hashing and the builders of
:mod:`cosim.config.build` only.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from cosim import faults as F
from cosim.config.checks import beacon_ticks, sample_ticks
from radios.ticks import first_tick_py, ticks_in_py

#: the slack, s (wall), an agent process allows the coordinator on top of twice
#: ``deploy.timeout_s`` before it gives up waiting (the coordinator's own timeout first)
PROCESS_WAIT_SLACK_S = 5.0


@dataclass(frozen=True)
class TimeGrid:
    """The run's clock: tick ``k`` is at ``k dt`` s (``sim.dt``, ``sim.duration``,
    ``sim.sample_interval``, ``radio.beacon_hz``)."""

    dt: float  #: the control tick, s
    duration: float  #: the simulated horizon, s
    sample_interval: float  #: between two samples of the time series, s
    total_ticks: int  #: the horizon, ticks (at least 1)
    sample_ticks: int  #: between two samples of the time series, ticks
    beacon_ticks: int  #: between two beacons of an agent, ticks

    @classmethod
    def of(cls, table: Mapping[str, Any]) -> TimeGrid:
        """The time grid of a resolved table."""
        sim = table["sim"]
        dt = float(sim["dt"])
        return cls(dt=dt, duration=float(sim["duration"]), sample_interval=float(sim["sample_interval"]),
                   total_ticks=max(1, ticks_in_py(sim["duration"], dt)), sample_ticks=sample_ticks(table),
                   beacon_ticks=beacon_ticks(table))

    def first_tick(self, t: float) -> int:
        """The first tick at or after ``t`` s (:func:`radios.ticks.first_tick`)."""
        return int(first_tick_py(t, self.dt))

    def ticks_in(self, seconds: float) -> int:
        """The whole ticks in ``seconds`` s (:func:`radios.ticks.ticks_in`)."""
        return int(ticks_in_py(seconds, self.dt))

    def ticks(self, seconds: float) -> int:
        """:meth:`ticks_in`, at least 1: the tick of an event at ``seconds`` s (a fault's
        start, a restart) or the length of a span of ``seconds`` s (the horizon, the
        status interval), never tick 0."""
        return max(1, self.ticks_in(seconds))


@dataclass(frozen=True)
class Team:
    """The agents of the scenario (``scenario.positions``, ``scenario.external``)."""

    positions: tuple[tuple[float, ...], ...]  #: each agent's initial position, m
    external: tuple[int, ...]  #: ids of the agents run outside the co-simulation
    dimensions: int = 2  #: 2 (a plane) or 3 (space: positions and distances in x, y, z)

    @property
    def n(self) -> int:
        """The number of agents."""
        return len(self.positions)

    @property
    def dims(self) -> int:
        """2: agents in the plane; 3: in space (``scenario.dimensions``, which every position matches)."""
        return len(self.positions[0]) if self.positions else 2


@dataclass(frozen=True)
class Execution:
    """How the run executes in one process (``sim.transport``, ``sim.threads``, ``radio.backend``)."""

    transport: str  #: the packet transport: ``inproc`` or ``zenoh``
    threads: int  #: threads that share the team's compiled tick
    radio_backend: str = "emulated"  #: the radio: ``emulated`` (radios) or ``ns3`` (ns-3 in lock step)


@dataclass(frozen=True)
class DeploySpec:
    """A deployment's settings (``[deploy]``); wall-clock bounds in s."""

    on_agent_loss: str  #: when an agent process dies: ``stop`` or ``continue``
    #: ``deploy.timeout_s`` T, s (wall): the coordinator loses a running process silent this long
    silence_s: float
    startup_timeout_s: float  #: longest wait for the agent processes to join and be ready, s (wall)
    lookahead_ms: float  #: the synchronization window, ms (0: the smallest packet delay)
    status_interval_s: float  #: simulated time between status and live-state messages, s

    @property
    def process_wait_s(self) -> float:
        """2T + 5, s (wall): the longest an agent process waits for anything of the run
        (a peer's batch, an acknowledgement, a word of the coordinator) before it gives
        up; twice the coordinator's silence bound T and :data:`PROCESS_WAIT_SLACK_S`, so
        that the coordinator's own timeout (which it reports) comes first."""
        return 2 * self.silence_s + PROCESS_WAIT_SLACK_S


@dataclass(frozen=True)
class RunSpec:
    """A resolved run, typed; built by :func:`spec`."""

    seed: int  #: the run's one seed (``run.seed``)
    time: TimeGrid
    team: Team
    execution: Execution
    deploy: DeploySpec
    faults: tuple[F.Fault, ...]  #: the run's faults (``[[faults]]``)
    #: the resolved table (a copy), for ``config.toml``, hashing and :mod:`cosim.config.build`
    table: dict[str, dict[str, Any]] = field(repr=False, compare=False)


def spec(table: Mapping[str, Any] | RunSpec) -> RunSpec:
    """The :class:`RunSpec` of a resolved, validated table (:func:`cosim.config.resolve`);
    a spec is returned as it is."""
    if isinstance(table, RunSpec):
        return table
    return _of(copy.deepcopy(dict(table)))


def _of(t: dict[str, dict[str, Any]]) -> RunSpec:
    """The spec of table ``t``, which it keeps (a copy no one else holds)."""
    sc, sim, d = t["scenario"], t["sim"], t["deploy"]
    return RunSpec(
        seed=int(t["run"]["seed"]),
        time=TimeGrid.of(t),
        team=Team(positions=tuple(tuple(float(c) for c in p) for p in sc["positions"]),
                  external=tuple(int(i) for i in sc["external"]), dimensions=int(sc["dimensions"])),
        execution=Execution(transport=str(sim["transport"]), threads=int(sim["threads"]),
                            radio_backend=str(t["radio"]["backend"])),
        deploy=DeploySpec(on_agent_loss=str(d["on_agent_loss"]), silence_s=float(d["timeout_s"]),
                          startup_timeout_s=float(d["startup_timeout_s"]), lookahead_ms=float(d["lookahead_ms"]),
                          status_interval_s=float(d["status_interval_s"])),
        faults=F.of(t),
        table=t,
    )


def replaced(run: RunSpec, changes: Mapping[str, Any]) -> RunSpec:
    """The spec of ``run``'s table with the values of ``changes`` (``"section.key"``:
    value) put in, not checked again: a run derived from a valid one, such as a
    warm-up's (shorter, in process)."""
    from cosim.config.schema import put

    t = copy.deepcopy(dict(run.table))
    for key, value in changes.items():
        sec, k = key.split(".", 1)
        put(t, sec, k, value)
    return _of(t)
