"""The run's plan, fixed before any process joins: the agents, the time grid, the
windows (:func:`cosim.deploy.schedule.plan`), the crash faults
(:func:`cosim.deploy.crashes.schedule`) and the deployment's bounds. Every part of the
coordinator is given it; none changes it."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from cosim import config
from cosim.config import build
from cosim.config.runspec import RunSpec
from cosim.deploy.crashes import ProcessCrash
from cosim.deploy.schedule import WindowSchedule

Cfg = dict[str, dict[str, Any]]
Log = Callable[[str], None]


def nolog(_: str) -> None:
    """A log that says nothing."""
    return None


def _check_external(ext: list[int], realtime: float | None) -> None:
    """External agents (``scenario.external``) live on the wall clock: real time at factor 1."""
    if ext and realtime != 1.0:
        raise config.ConfigError(
            f"scenario.external = {ext!r}: external agents live on the wall clock: the run needs --realtime "
            f"(factor 1), got " + ("no --realtime" if realtime is None else f"--realtime {realtime:g}"))


def check_space(run: RunSpec) -> None:
    """A deployment of a team in space has no faults yet, as in process (a
    :class:`cosim.config.ConfigError` naming ``[[faults]]``, before any process starts)."""
    if run.team.dims == 3 and run.faults:
        raise config.ConfigError("[[faults]] are not supported with scenario.dimensions = 3 yet (a run in space "
                                 "has no faults)")


@dataclass(frozen=True)
class Plan:
    """What a coordinator knows of its run before it starts (times in s, ticks of ``dt`` s)."""

    run: RunSpec  #: the run (its table is sent to the processes and merged into the outputs)
    run_id: str
    n: int  #: agents of the scenario
    dt: float  #: s per tick
    total_ticks: int
    status_ticks: int  #: ticks between the processes' statuses (``deploy.status_interval_s``)
    on_loss: str  #: ``deploy.on_agent_loss``: "continue" or "stop"
    timeout_s: float  #: ``deploy.timeout_s`` T, s (wall): a live process silent this long is lost
    startup_timeout_s: float  #: ``deploy.startup_timeout_s``: to join, and for a new life to join
    realtime: float | None  #: the pacing factor (None: virtual time)
    lookahead_ticks: int  #: the medium's lookahead
    beacon_ticks: int  #: ticks between send ticks (1 with a MAC: every tick is one)
    phases: tuple[int, ...]  #: the ticks from which restarted agents beacon
    schedule: WindowSchedule
    window_cap: int  #: the windows' cap from ``lookahead_ms``, ticks (0: none)
    crashes: tuple[ProcessCrash, ...]

    @classmethod
    def of(cls, cfg: RunSpec | Cfg, run_id: str, *, realtime: float | None = None,
           lookahead_ms: float | None = None) -> Plan:
        """The plan of run ``run_id`` of ``cfg`` (a :class:`~cosim.config.runspec.RunSpec` or a
        resolved table, made a spec once here; validated: :class:`cosim.config.ConfigError`
        if it cannot be deployed so), paced at ``realtime`` x the wall clock (None: as fast as
        possible), windows at most ``lookahead_ms`` ms long (None: ``deploy.lookahead_ms``)."""
        from cosim.deploy import crashes, schedule

        run = config.spec(cfg)
        check_space(run)
        if run.execution.radio_backend != "emulated":
            raise config.ConfigError(f"radio.backend = {run.execution.radio_backend!r} runs in one process: "
                                     f"run it with cosim run (cosim deploy has the emulated radio only)")
        build.validate(run.table)
        if realtime is not None and not realtime > 0:
            raise config.ConfigError(f"--realtime factor must be > 0, got {realtime!r}")
        _check_external(list(run.team.external), realtime)
        d, g = run.deploy, run.time
        total = g.total_ticks
        ms = d.lookahead_ms if lookahead_ms is None else float(lookahead_ms)
        medium = build.medium(run.table)
        lookahead = medium.lookahead_ticks()
        # with a MAC a frame goes on air at any tick, not at its beacon's: every tick is a send tick
        beacon = g.beacon_ticks if medium.access is None else 1
        phases = crashes.restart_ticks(run, total)  # restarted agents beacon from there
        sched = schedule.plan(total, lookahead, beacon, phases, g.dt, ms, medium.radio.params.delay.min,
                              mac=None if medium.access is None else medium.access.kind)
        planned = crashes.schedule(run, total, sched)
        if planned and realtime is not None:
            raise config.ConfigError("crash faults and --realtime cannot be combined in a deployment (a new "
                                     "process cannot join in real time)")
        return cls(run=run, run_id=run_id, n=run.team.n, dt=g.dt, total_ticks=total,
                   status_ticks=g.ticks(d.status_interval_s), on_loss=d.on_agent_loss,
                   timeout_s=d.silence_s, startup_timeout_s=d.startup_timeout_s,
                   realtime=realtime, lookahead_ticks=lookahead, beacon_ticks=beacon, phases=tuple(phases),
                   schedule=sched, window_cap=0 if ms == 0 else round(ms * 1e-3 / g.dt),  # checked by plan
                   crashes=tuple(planned))

    @property
    def cfg(self) -> Cfg:
        """The resolved table (sent to the processes as TOML, written as ``config.toml``)."""
        return self.run.table

    @property
    def window_ticks(self) -> int:
        """The longest window, ticks."""
        return self.schedule.longest

    @property
    def n_windows(self) -> int:
        return len(self.schedule)

    def crash_of(self, p: int) -> ProcessCrash:
        """The crash fault of the agent that process ``p`` hosts alone."""
        return next(c for c in self.crashes if c.agent == p)

    def window_rule(self) -> dict[str, Any]:
        """How the processes cut the windows (in the ``start`` message)."""
        return {"lookahead": self.lookahead_ticks, "beacon_ticks": self.beacon_ticks,
                "phases": list(self.phases), "cap": self.window_cap}
