"""Soak: 10 agents under 20 % extra loss with two crashes and restarts.

In process and deployed as 10 agent processes (each crash kills and restarts
its real process). CI runs short versions (20 s simulated in process, 4 s
deployed); ``pytest -m soak`` runs the long ones (5 simulated minutes each).
All report the resident memory at the start, half way and at the end (printed
with ``-s``), and assert that it stays bounded: the run keeps only its time
series (sampled every 0.1 s), so the second half may not grow a process by more
than a few MB.
"""

from __future__ import annotations

import copy
import math
import os
import resource
from pathlib import Path

import pytest

from cosim import config
from cosim.sim.kernel import Simulation
from tests.robustness.rhelpers import conserved


def rss_mb(pid: int | str = "self") -> float:
    """Resident memory of a process (this one by default), MB."""
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def soak_config(duration: float, down: float = 2.0, sets: tuple[str, ...] = ()) -> dict:
    """The chain of 10 under 20 % extra loss, J from packets, agents 3 and 7 down for
    ``down`` s each (at a quarter and at 60 % of the run)."""
    faults = [
        {"kind": "crash", "agent": 3, "start": 0.25 * duration, "restart": 0.25 * duration + down},
        {"kind": "crash", "agent": 7, "start": 0.6 * duration, "restart": 0.6 * duration + down},
    ]
    return config.resolve({"faults": faults}, [
        f"sim.duration={duration}", "radio.extra_loss=0.2", 'esc.j_source="packets"',
        "sim.sample_interval=0.1", 'scenario.name="chain"', *sets])


def soak(duration: float) -> tuple[dict, list[float]]:
    cfg = soak_config(duration)
    sim = Simulation(copy.deepcopy(cfg))
    marks = [rss_mb()]
    half = sim.total_ticks // 2

    def progress(tick: int, total: int, wall: float) -> None:
        if tick >= half and len(marks) == 1:
            marks.append(rss_mb())

    r = sim.run(progress, chunk=1000)
    marks.append(rss_mb())
    return r.summary, marks


def check_run(s: dict) -> None:
    """What every soak must show, in process or deployed."""
    assert s["complete"] and conserved(s)
    assert [e["event"] for e in s["faults"]["events"]] == ["crash", "restart", "crash", "restart"]
    # sane: 20 % more loss and two agents down for a while, yet the chain holds together
    p = s["packets"]
    # extra loss is drawn for what survived the outage draw
    assert 0.18 < p["lost_by_cause"]["extra"] / (p["sent"] - p["lost_by_cause"]["outage"]) < 0.22
    assert s["links_final"] == 18  # every chain link re-formed after the restarts
    assert s["spacing_min"] > 1.0 and s["spacing_max"] < 450.0  # within the seeker's bounds


def check_team(s: dict) -> None:
    """The team as a whole stays at its optimum (for runs long enough to get there)."""
    # single links need not: a link re-born
    # after a crash at 150 to 180 m sits in J's flat tail (J' is 1/5 of its value at
    # 120 m) where, with 90 % of its packets lost, the demodulated gradient is buried in
    # estimate noise, so it recovers slowly or wanders (seeds 1 to 3 at 20 s: longest
    # link 203, 92, 97 m; one link closed to 7 m in seed 2). Bounded, not converged.
    # esc.birth_clamp = true removes the 7 m link (shortest 65 to 67 m) but not the long
    # ones (172, 158, 82 m): the two ends' estimates of a link disagree under this loss
    # (76.6 against 63.2 m for link 1-2 at 9 s in seed 1), and mismatched distances make
    # the chain translate (about 14 m/s), which stretches the weakest links.
    assert abs(s["spacing_median"] / s["r_star"] - 1.0) < 0.1
    assert s["estimate_error_median"] < 0.1


def check(s: dict, marks: list[float]) -> None:
    print(f"RSS start {marks[0]:.1f} MB, half way {marks[1]:.1f} MB, end {marks[2]:.1f} MB")
    check_run(s)
    check_team(s)
    assert marks[2] - marks[1] < 30.0


def test_soak_short() -> None:
    check(*soak(20.0))


@pytest.mark.soak
def test_soak_long() -> None:
    check(*soak(300.0))


def deployed_soak(duration: float, down: float, tmp: Path) -> tuple[dict, dict[str, dict[int, list[float]]]]:
    """The soak on 10 agent processes; RSS (MB) of the coordinator (this process) and
    of each agent process (by pid: a crash's new life is a new pid) at the start of
    the run, half way and at the end (just before the last window)."""
    from cosim.deploy.launch import Deployment

    # a cold start compiles the kernels in ten processes at once: give it time
    cfg = soak_config(duration, down, ("deploy.timeout_s=60", "deploy.startup_timeout_s=600"))
    marks: dict[str, dict[int, list[float]]] = {"coordinator": {}, "agents": {}}
    taken: list[int] = []
    dep: Deployment | None = None

    def mark(k: int) -> None:
        assert dep is not None
        marks["coordinator"].setdefault(os.getpid(), [math.nan] * 3)[k] = rss_mb()
        for child in dep.children.values():
            try:
                marks["agents"].setdefault(child.pid, [math.nan] * 3)[k] = rss_mb(child.pid)
            except OSError:  # a life that just ended
                pass
        taken.append(k)

    def progress(tick: int, total: int, wall: float) -> None:
        k = len(taken)
        if (k == 0 and tick > 0) or (k == 1 and tick >= total // 2) or (k == 2 and tick >= total - 100):
            mark(k)

    dep = Deployment(cfg, 10, log_dir=tmp / "logs", progress=progress)
    with dep:
        res = dep.run()
    assert taken == [0, 1, 2], taken
    return res.summary, marks


def check_deployed(s: dict, marks: dict[str, dict[int, list[float]]]) -> None:
    for who, per in marks.items():
        for m in per.values():
            print(f"{who}: RSS start {m[0]:.1f} MB, half way {m[1]:.1f} MB, end {m[2]:.1f} MB")
    check_run(s)
    d = s["deploy"]
    assert d["lost_agents"] == []
    # the crashes killed real processes (SIGKILL), and their new lives finished cleanly
    assert d["former_exit_codes"] == {"3": [-9], "7": [-9]}, d["former_exit_codes"]
    assert set(d["exit_codes"].values()) == {0}, d["exit_codes"]
    # no process grows by more than a few MB over the second half; a new life started
    # after half way has no half-way figure (it starts holding its replay log, see README)
    for per in marks.values():
        for m in per.values():
            if not math.isnan(m[1]) and not math.isnan(m[2]):
                assert m[2] - m[1] < 30.0, m


def test_deployed_soak_short(tmp_path: Path) -> None:
    """10 agent processes, 4 s simulated, each crash 0.5 s long."""
    check_deployed(*deployed_soak(4.0, 0.5, tmp_path))


@pytest.mark.soak
def test_deployed_soak_long(tmp_path: Path) -> None:
    s, marks = deployed_soak(300.0, 2.0, tmp_path)
    check_deployed(s, marks)
    check_team(s)
