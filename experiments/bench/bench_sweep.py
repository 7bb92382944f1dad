"""Benchmark of ``cosim sweep``'s parallelism: the same sweep with 1 job and with 2 jobs.

The sweep is the paper's scenario over ``--runs`` latencies (one seed each, a
``--duration`` s horizon), run into a fresh temporary folder each time, so
nothing is skipped. The wall time includes starting the worker processes (each
imports cosim and loads its compiled kernels) and writing every run folder.
Reported: both wall times and the speed-up (target >= 1.7x on two cores).

    python experiments/bench/bench_sweep.py [--runs 8] [--duration 5] [--jobs 2] [--repeat 1]

The machine must be otherwise idle for the figure to mean anything: the
speed-up of two jobs is bounded by the cores that are actually free.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8, help="runs in the sweep")
    ap.add_argument("--duration", type=float, default=5.0, help="simulated horizon of each run, s")
    ap.add_argument("--jobs", type=int, default=2, help="jobs of the parallel sweep")
    ap.add_argument("--repeat", type=int, default=1, help="repetitions of each (median reported)")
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


if __name__ == "__main__":
    main()
