"""Kernel benchmark (issue 3): real-time factor, ratio to the direct integration and to
the plain numpy integration of ``bench_numpy.py`` (both measured as that script does:
warm, the minimum of 3 runs), and cost per delivered packet from 10 to 1000 agents.
Prints figures; not a test.

    python experiments/bench/bench_kernel.py [--horizon 30] [--quick] [--set KEY=VALUE ...]

``--set`` (as ``cosim run``'s) applies to every kernel run, e.g. the estimator and tuning
the issue-18 figures were first measured with: ``--set estimator.kind='"ewma"' --set
esc.tuning='"measured-2026"'``.

Pinned to one core. Every figure comes from runs made in this process, after a
warm-up run that loads the compiled kernels.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

from rich.console import Console
from rich.table import Table

from cosim import config
from cosim.sim.kernel import Simulation

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_numpy  # the yardsticks, measured as that script does


def kernel_run(sets: list[str], extra: list[str] | None = None) -> dict:
    sim = Simulation(config.resolve({}, [*sets, *(extra or [])]))
    r = sim.run()
    return r.summary


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--horizon", type=float, default=30.0, help="simulated seconds of the paper run")
    ap.add_argument("--quick", action="store_true", help="short horizons (a smoke run)")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="a configuration key for every kernel run (repeatable)")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    horizon = 2.0 if args.quick else args.horizon
    con = Console()
    kernel_run(["sim.duration=0.05", 'esc.j_source="packets"'])  # load compiled kernels
    kernel_run(['scenario.name="grid"', "scenario.n=100", "sim.duration=0.01"])

    paper = ["sim.dt=0.001", "radio.beacon_hz=1000", f"sim.duration={horizon}"]
    res = {}
    for src in ("packets", "model"):
        s = kernel_run([*paper, f'esc.j_source="{src}"'], args.sets)
        res[src] = s
    # the yardsticks as bench_numpy.py measures them: warm, the minimum of 3 runs in turn
    cm = config.resolve({}, [*paper, 'esc.j_source="model"'])
    yard = {"cosim.sim.direct (J model)": bench_numpy.direct_run, "plain numpy (J model)": bench_numpy.numpy_run}
    for f in yard.values():
        f(config.resolve(cm, ["sim.duration=0.05"]))
    walls, _ = bench_numpy.timed({k: (lambda f=f: f(cm)) for k, f in yard.items()}, 3)
    best = {k: min(x[0] for x in v) for k, v in walls.items()}
    direct_wall, numpy_wall = best["cosim.sim.direct (J model)"], best["plain numpy (J model)"]

    t = Table(title=f"paper scenario, dt = 1 ms, 1 kHz beacons, {horizon:g} s simulated, one core")
    for c in ("run", "wall (s)", "RTF", "vs direct", "vs numpy"):
        t.add_column(c)
    for src, s in res.items():
        t.add_row(f"kernel, J from {src}", f"{s['wall_time_s']:.2f}", f"{s['rtf']:.2f}",
                  f"{s['wall_time_s'] / direct_wall:.2f}x", f"{s['wall_time_s'] / numpy_wall:.2f}x")
    for k, w in best.items():
        t.add_row(k, f"{w:.3f}", f"{horizon / w:.1f}", f"{w / direct_wall:.2f}x", f"{w / numpy_wall:.2f}x")
    con.print(t)

    t2 = Table(title="scale: jittered grid at 60 m, J from packets, range rule")
    for c in ("agents", "simulated (s)", "wall (s)", "delivered", "us / delivered packet", "vs n = 10"):
        t2.add_column(c)
    base = None
    for n, dur in ((10, 2.0), (100, 0.5), (1000, 0.1)):
        if args.quick:
            dur = dur / 4
        s = kernel_run(['scenario.name="grid"', f"scenario.n={n}", f"sim.duration={dur}",
                        'esc.j_source="packets"', "sim.sample_interval=0.05"], args.sets)
        per = s["wall_time_s"] / max(1, s["packets"]["delivered"]) * 1e6
        base = base or per
        t2.add_row(str(n), f"{dur:g}", f"{s['wall_time_s']:.2f}", str(s["packets"]["delivered"]),
                   f"{per:.2f}", f"{per / base:.2f}x")
    con.print(t2)


if __name__ == "__main__":
    main()
