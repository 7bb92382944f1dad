"""The kernel's floor (issues 18 and 26): how much of the paper run is SimPy's own machinery,
how much the compiled calls, and what that leaves as the fastest the design could go.
Prints figures; not a test.

    python experiments/bench/bench_floor.py [--horizon 5] [--rounds 3] [--grid N] [--set KEY=VALUE ...]

Pinned to one core. Three measures of the paper scenario (10 agents, dt = 1 ms, 1 kHz
beacons, J from packets), each the minimum over ``--rounds``:

* the run itself (``Simulation.run``);
* SimPy's floor: the same processes (the team's, which is the clock; a control and a
  beacon process per agent the team does not run; the recorder) yielding the same
  re-armed events at the same ticks and doing nothing else, so the same number of
  SimPy events;
* the compiled share: the run again with every compiled function the Python code calls
  (``cosim.model.tick``, ``cosim.net._medium_kernel``; with a MAC ``cosim.net._access_kernel``,
  ``cosim.net._csma_kernel``) wrapped in a timer, the time
  inside them summed, less the timer's own cost per call (measured on a no-op); and of
  it, numba's dispatch alone: the team's compiled tick called with its own arguments but
  no agent due, which does nothing once inside.

SimPy's floor plus the compiled share is what the design costs with no Python glue at
all: its inverse is the ceiling on the real-time factor.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Generator
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from compiled_timer import timed_compiled  # a sibling module (imports nothing of cosim)

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import simpy
from rich.console import Console
from rich.table import Table
from simpy.core import NORMAL

from cosim import config
from cosim.model import tick as K
from cosim.net import _access_kernel as AK
from cosim.net import _csma_kernel as CK
from cosim.net import _medium_kernel as MK
from cosim.sim.events import Tick
from cosim.sim.kernel import Simulation


def paper(horizon: float, grid: int = 0, sets: tuple[str, ...] = ()) -> dict:
    """The paper scenario (or, ``grid`` > 0, the jittered grid of that many agents, as
    ``bench_kernel.py``'s scale runs) over ``horizon`` s, J from packets; ``sets``: more
    configuration keys, as ``cosim run --set``."""
    team = ['scenario.name="grid"', f"scenario.n={grid}", "sim.sample_interval=0.05"] if grid else []
    return config.resolve({}, [*team, "sim.dt=0.001", "radio.beacon_hz=1000", f"sim.duration={horizon}",
                               'esc.j_source="packets"', *sets])


def run_wall(cfg: dict) -> float:
    sim = Simulation(config.resolve(cfg, []))
    t0 = time.perf_counter()
    sim.run()
    return time.perf_counter() - t0


def skeleton_wall(cfg: dict) -> tuple[float, int]:
    """The run's processes with nothing in them: wall time (s) and SimPy events."""
    sim = Simulation(config.resolve(cfg, []))
    alone, total = sum(a.team is None for a in sim.agents), sim.total_ticks
    every = sim.recorder.every
    period = sim.agents[0].p.beacon_ticks
    env = simpy.Environment()
    count = [0]

    def control() -> Generator[simpy.events.Event, Any, None]:
        ev = Tick(env)
        while True:
            count[0] += 1
            yield ev.again(1)

    def beacon() -> Generator[simpy.events.Event, Any, None]:
        ev = Tick(env, NORMAL)
        yield ev.again(0)
        while True:
            count[0] += 1
            yield ev.again(period)

    def recorder() -> Generator[simpy.events.Event, Any, None]:
        ev = Tick(env, NORMAL)
        while True:
            count[0] += 1
            yield ev.again(every)

    env.process(control())  # the clock, and the team's ticks and beacons
    for _ in range(alone):
        env.process(control())
        env.process(beacon())
    env.process(recorder())
    t0 = time.perf_counter()
    env.run(until=total)
    return time.perf_counter() - t0, count[0]


def compiled_share(cfg: dict) -> tuple[float, dict[str, tuple[int, float]]]:
    """The run with the compiled functions timed: wall (s), and per function its calls and
    the time inside it (s)."""
    return timed_compiled((K, MK, AK, CK), lambda: run_wall(cfg))


def dispatch_cost(cfg: dict) -> float:
    """Seconds per call of the team's compiled tick with no agent due (numba's dispatch of
    its fifteen arguments, almost all of it)."""
    import numpy as np

    sim = Simulation(config.resolve(cfg, []))
    tm, t = sim.team, sim.tables
    none = np.zeros(0, dtype=np.int64)
    rows = np.zeros((0, 12))
    n = 100_000
    t0 = time.perf_counter()
    for _ in range(n):
        K.team_tick(none, tm.G, t.S, t.O, t.W, t.slot_of, t.allowed, rows, none, none, tm._pa, tm._ep, tm._pe,
                    0.0, True)
    return (time.perf_counter() - t0) / n


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--horizon", type=float, default=5.0, help="simulated seconds")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--grid", type=int, default=0, help="agents on the jittered grid instead of the paper's ten")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="a configuration key of the measured runs (repeatable)")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    cfg = paper(args.horizon, args.grid, tuple(args.sets))
    run_wall(paper(0.05))  # loads the compiled kernels
    run_wall(paper(0.01, 100))
    load0 = os.getloadavg()[0]
    full = min(run_wall(cfg) for _ in range(args.rounds))
    skel = [skeleton_wall(cfg) for _ in range(args.rounds)]
    floor, events = min(w for w, _ in skel), skel[0][1]
    comp = [compiled_share(cfg)[1] for _ in range(args.rounds)]
    per = {k: (comp[0][k][0], min(c[k][1] for c in comp)) for k in comp[0]}
    inside = sum(t for _, t in per.values())
    calls = sum(n for n, _ in per.values())
    dispatch = min(dispatch_cost(cfg) for _ in range(args.rounds))
    load1 = os.getloadavg()[0]
    h = args.horizon
    what = f"grid of {args.grid}" if args.grid else "paper scenario"
    t = Table(title=f"{what}, J from packets, {h:g} s simulated, one core, "
                    f"min of {args.rounds}; load {load0:.2f} -> {load1:.2f}")
    for c in ("part", "wall (s)", "per simulated s", "RTF if it were all"):
        t.add_column(c)
    glue = full - floor - inside
    rows = [("the run", full), (f"SimPy's floor ({events} events)", floor),
            (f"compiled calls ({calls})", inside),
            *((f"  {k} ({n})", t) for k, (n, t) in sorted(per.items(), key=lambda kv: -kv[1][1])),
            (f"  of them, dispatch ({dispatch * 1e6:.2f} us a call)", dispatch * calls),
            ("the rest: Python glue", glue),
            ("SimPy floor + compiled (no glue)", floor + inside)]
    for name, w in rows:
        t.add_row(name, f"{w:.3f}", f"{w / h:.4f}", f"{h / w:.3g}" if w > 0 else "-")
    Console().print(t)


if __name__ == "__main__":
    main()
