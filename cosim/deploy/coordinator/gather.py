"""The gathering: the processes' results merged (:mod:`cosim.deploy.merge`) into the very
:class:`cosim.sim.kernel.Result` an in-process run gives, plus ``summary["deploy"]`` and,
in a paced run, ``summary["realtime"]``."""

from __future__ import annotations

from typing import Any

from cosim.deploy import protocol as P
from cosim.deploy.coordinator.plan import Plan
from cosim.deploy.coordinator.roster import Roster
from cosim.sim.kernel import Result

Parts = list[tuple[dict[str, Any], dict[str, Any]]]  #: (meta, arrays) of each process's results


def merged(plan: Plan, parts: Parts, stopped: tuple[int, str] | None, rejected: dict[str, int],
           deploy: dict[str, Any]) -> Result:
    """The run's result from ``parts`` (``complete`` False if ``stopped``: (window, why)),
    ``deploy`` as its ``summary["deploy"]``; DeployError if no process reported."""
    from cosim.deploy.merge import merge

    if not parts:
        raise P.DeployError("coordinator: no agent process reported results")
    metas = [m for m, _ in parts]
    complete = stopped is None and all(bool(m["complete"]) for m in metas)
    end_tick = max(int(m["end_tick"]) for m in metas)
    wall = max(float(m["wall_s"]) for m in metas)  # from go to each process's last window
    res = merge(plan.run, parts, end_tick=end_tick, complete=complete, wall_s=wall, rejected=rejected)
    res.summary["deploy"] = deploy
    if stopped is not None:
        res.summary["incomplete_reason"] = stopped[1]
    if plan.realtime is not None:
        syncs = [m.get("sync", {}) for m, _ in parts]
        res.summary["realtime"] = {
            "factor": plan.realtime,
            "late_packets": int(sum(s.get("late", 0) for s in syncs)),
            "missed_ticks": int(sum(s.get("missed_ticks", 0) for s in syncs)),
            "ticks": end_tick * len(parts),
            "max_lag_s": max([float(s.get("max_lag_s", 0.0)) for s in syncs] or [0.0]),
            # the slowest process's speed without the waits (its work per window, exchange included)
            "unpaced_rtf": min((float(s["unpaced_rtf"]) for s in syncs if "unpaced_rtf" in s), default=None),
            "slow_processes": sorted(int(m["proc"]) for m, _ in parts if "slow" in m.get("sync", {})),
        }
    return res


def deploy_summary(plan: Plan, roster: Roster, parts: Parts, *, lost: list[dict[str, Any]],
                   rejected: dict[str, int], cpu_s: float | None, startup_s: float,
                   crashes: list[dict[str, Any]]) -> dict[str, Any]:
    """``summary["deploy"]``: who ran what where, the windows, the losses and what was
    refused (``cosim/docs/deployment.md``); ``cpu_s``, ``startup_s`` in s."""
    return {
        "run_id": plan.run_id,
        "processes": len(roster),
        "assignment": roster.assignment(),
        "hosts": sorted({p.host for p in roster if p.host}),
        "lookahead_ticks": plan.lookahead_ticks,
        "window_ticks": plan.window_ticks,
        "windows": max((int(m.get("sync", {}).get("windows", 0)) for m, _ in parts), default=0),
        "on_agent_loss": plan.on_loss,
        "lost_agents": lost,
        "reported": sorted(int(m["proc"]) for m, _ in parts),
        "sync": {str(m["proc"]): m.get("sync", {}) for m, _ in parts},
        "rejected_by_coordinator": dict(rejected),
        "coordinator_cpu_s": cpu_s,
        "startup_s": startup_s,
        "crashes": crashes,
        "external": {a: x for m, _ in parts for a, x in m["summary"].get("external", {}).items()},
    }
