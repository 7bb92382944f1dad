"""Benchmark of ``cosim sweep``'s parallelism: the same sweep with 1 job and with 2 jobs.

The sweep is the paper's scenario over ``--runs`` latencies (one seed each, a
``--duration`` s horizon), run into a fresh temporary folder each time, so
nothing is skipped. The wall time includes starting the worker processes (each
imports cosim and loads its compiled kernels) and writing every run folder.
Reported: both wall times and the speed-up (target >= 1.7x on two cores).

It also measures the ceiling that the machine itself puts on any parallel
sweep: the same simulation run alone, then as ``--jobs`` copies at once in
separate, already warmed-up processes with no sweep machinery at all. The ratio
of throughputs is the most any sweep engine can reach on these cores (on a
virtual machine whose cores share a physical core it is well short of the core
count), and the sweep's speed-up is judged against it as well.

    python experiments/bench/bench_sweep.py [--runs 8] [--duration 5] [--jobs 2] [--repeat 1]

The machine must be otherwise idle for the figure to mean anything: the
speed-up of two jobs is bounded by the cores that are actually free.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from cosim import sweep

TARGET = 1.7  #: speed-up two jobs must reach on two cores


def time_sweep(runs: int, duration: float, jobs: int) -> tuple[float, float]:
    """Wall seconds of one sweep of ``runs`` runs with ``jobs`` local processes, and
    the occupancy of its workers: the runs' own wall time (``wall_time_s`` of their
    summaries) over ``jobs`` x the sweep's wall time. An occupancy near 1 means the
    workers were simulating all the time (no overhead of the engine); a speed-up
    short of ``jobs`` then comes from the cores not being free."""
    axis = sweep.Axis("radio.latency_ms", tuple(float(5 * k) for k in range(runs)))
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
        plan = sweep.make_plan({}, [axis], 1, Path(tmp), [f"sim.duration={duration}"])
        t0 = time.perf_counter()
        stats = sweep.run_plan(plan, jobs=jobs)
        wall = time.perf_counter() - t0
        busy = sum(float((sweep.read_summary(plan.run_dir(s)) or {}).get("wall_time_s") or 0.0)
                   for s in plan.runs)
    if stats.done != runs:
        raise RuntimeError(f"only {stats.done} of {runs} runs completed ({stats.failed} failed)")
    return wall, busy / (jobs * wall)


def _timed_run(duration: float, barrier: Any, out: Any) -> None:
    """Worker of :func:`ceiling`: warm up, wait for the others, time one run."""
    from cosim import config
    from cosim.sim.kernel import Simulation

    def run(d: float) -> float:
        sim = Simulation(config.resolve({}, [f"sim.duration={d}"]))
        t0 = time.perf_counter()
        try:
            sim.run()
        finally:
            sim.close()
        return time.perf_counter() - t0

    run(0.2)  # imports and compiled kernels are loaded before the clock starts
    if barrier is not None:
        barrier.wait()
    out.put(run(duration))


def ceiling(duration: float, jobs: int) -> tuple[float, float]:
    """Wall seconds of one run alone, and of the slowest of ``jobs`` identical runs
    started together in separate warmed-up processes."""
    ctx = multiprocessing.get_context("spawn")
    walls = []
    for n in (1, jobs):
        out = ctx.Queue()
        barrier = ctx.Barrier(n) if n > 1 else None
        procs = [ctx.Process(target=_timed_run, args=(duration, barrier, out)) for _ in range(n)]
        for p in procs:
            p.start()
        walls.append(max(out.get(timeout=600) for _ in procs))
        for p in procs:
            p.join()
    return walls[0], walls[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8, help="runs in the sweep")
    ap.add_argument("--duration", type=float, default=5.0, help="simulated horizon of each run, s")
    ap.add_argument("--jobs", type=int, default=2, help="jobs of the parallel sweep")
    ap.add_argument("--repeat", type=int, default=1, help="repetitions of each (median reported)")
    ap.add_argument("--no-ceiling", action="store_true", help="skip the measurement of the machine's ceiling")
    args = ap.parse_args()
    load = os.getloadavg()[0]
    one = [time_sweep(args.runs, args.duration, 1) for _ in range(args.repeat)]
    many = [time_sweep(args.runs, args.duration, args.jobs) for _ in range(args.repeat)]
    t1, tn = statistics.median(w for w, _ in one), statistics.median(w for w, _ in many)
    speedup = t1 / tn
    print(f"sweep of {args.runs} runs x {args.duration:g} s simulated on {os.cpu_count()} cores "
          f"(load average at start {load:.2f}, at end {os.getloadavg()[0]:.2f})")
    for label, res, t in ((" 1 job ", one, t1), (f"{args.jobs} jobs", many, tn)):
        occ = ", ".join(f"{w:.2f} s (workers busy {o:.0%})" for w, o in res)
        print(f"  {label}: {t:7.2f} s wall  [{occ}]")
    verdict = "meets" if speedup >= TARGET else "misses"
    print(f"  speed-up {speedup:.2f}x ({verdict} the {TARGET}x target)")
    if not args.no_ceiling:
        alone, together = ceiling(2.0 * args.duration, args.jobs)
        top = args.jobs * alone / together
        print(f"  ceiling of these cores: one run of {2.0 * args.duration:g} s alone {alone:.2f} s, "
              f"{args.jobs} at once {together:.2f} s each -> at most {top:.2f}x; "
              f"the sweep reached {speedup / top:.0%} of it")


if __name__ == "__main__":
    main()
