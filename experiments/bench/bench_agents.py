"""Cost of the agents' components (issue 15). Prints figures; not a test.

    python experiments/bench/bench_agents.py [--base DIR] [--code DIR] [--horizon 3] [--repeats 5]

Every figure is the wall time of the paper scenario (10 agents, dt = 1 ms, 1 kHz
beacons, J from the model) run in a fresh process pinned to one core, after a warm-up
run there that loads the compiled kernels; the variants are interleaved and repeated.
The figure compared is the run's CPU time (``time.process_time``), least and median
over the repeats: on a shared machine the wall time measures the others' load too (it
is printed as well, with the load average before and after).

* ``--base DIR``: a checkout of the code before the components (for example
  ``git archive <commit> | tar -x -C DIR``): its default run against this one's, the
  cost of the built-in path;
* this code: the built-in ``paper`` (compiled in the tick) against the same eq. (10)
  written in plain Python against the observation (``cosim.model.controllers:Paper``,
  which gives the same run bit for bit), the compiled ``potential`` (a ``jit = True``
  controller) and the ``double`` and ``unicycle`` bodies; the built-in ``newton`` seeker
  against the tutorial's in plain Python (``experiments/agents/newton_seeker.py``, the
  same run bit for bit) and the built-in ``classic`` one against the same compiled step
  called from Python per link (``tests/cosim/user_parts.py``: the cost of the Python path
  alone) and to the same compiled with ``jit = True``; J from packets with the built-in
  ``ewma`` estimator against the tutorial's Kalman filter in plain Python
  (``experiments/agents/kalman_outage.py``) and a counting estimator compiled with
  ``jit = True`` (``tests/cosim/user_parts.py``). ``--only NAME ...``: those variants (and
  the reference) only.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]

CHILD = """
import json, os, sys, time
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
from cosim import config
from cosim.sim.kernel import Simulation
sets = json.loads(sys.argv[1])
Simulation(config.resolve({}, ["sim.duration=0.05", *sets])).run()  # load the compiled kernels
sim = Simulation(config.resolve({}, sets))
t0, c0 = time.perf_counter(), time.process_time()
sim.run()
print(json.dumps([time.perf_counter() - t0, time.process_time() - c0]))
"""

VARIANTS: dict[str, list[str]] = {
    "paper (built in, compiled)": [],
    "paper in plain Python (user code)": ['agent.controller="cosim.model.controllers:Paper"'],
    "potential (jit = True)": ['agent.controller="potential"'],
    "double integrator": ['agent.dynamics="double"'],
    "unicycle": ['agent.dynamics="unicycle"'],
    "newton seeker (built in, compiled)": ['esc.variant="newton"'],
    "newton seeker in plain Python (user code)": ['esc.variant="newton_seeker:Newton"'],
    "classic seeker's compiled step, called from Python (user code)": ['esc.variant="tests.cosim.user_parts:classic"'],
    "classic seeker, jit = True (user code)": ['esc.variant="tests.cosim.user_parts:CompiledClassic"'],
    "Kalman estimator in plain Python (user code)": ['esc.j_source="packets"',
                                                     'estimator.kind="kalman_outage:Kalman"'],
    "J from packets, ewma (built in, compiled)": ['esc.j_source="packets"'],
    "counting estimator, jit = True (user code)": ['esc.j_source="packets"',
                                                   'estimator.kind="tests.cosim.user_parts:CompiledCounting"'],
}


def measure(root: Path, sets: list[str]) -> tuple[float, float]:
    """Wall and CPU seconds of one run of ``sets`` with the code at ``root``."""
    path = os.pathsep.join([str(root), str(root / "experiments" / "agents")])  # the tutorial's user code
    env = {**os.environ, "PYTHONPATH": path, "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", CHILD, json.dumps(sets)], env=env, check=True,
                         capture_output=True, text=True, timeout=3600)
    w, c = json.loads(out.stdout.strip().splitlines()[-1])
    return float(w), float(c)


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--base", type=Path, help="a checkout of the code before the components")
    ap.add_argument("--code", type=Path, default=ROOT, help="the code with the components (default: this checkout)")
    ap.add_argument("--horizon", type=float, default=3.0, help="simulated seconds per run")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--only", nargs="*", default=None, help="these variants only (and the built-in paper)")
    a = ap.parse_args()
    common = [f"sim.duration={a.horizon}"]
    runs: dict[str, tuple[Path, list[str]]] = {}
    if a.base is not None:
        runs["before the components: paper"] = (a.base.resolve(), [])
    ref = "paper (built in, compiled)"
    runs.update({k: (a.code.resolve(), v) for k, v in VARIANTS.items() if a.only is None or k in (ref, *a.only)})
    print(f"load average before: {load()}")
    walls: dict[str, list[float]] = {k: [] for k in runs}
    cpus: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(a.repeats):
        for name, (root, sets) in runs.items():
            w, c = measure(root, [*common, *sets])
            walls[name].append(w)
            cpus[name].append(c)
    print(f"load average after: {load()}")
    print(f"\npaper scenario, {a.horizon:g} s simulated, {a.repeats} runs each, one core each; CPU s of the run\n")
    print("| agents | CPU (s), least | CPU, median | vs built-in paper (least / median) | wall (s), median |")
    print("| --- | --- | --- | --- | --- |")
    med = {k: float(np.median(v)) for k, v in cpus.items()}
    for name in runs:
        c = cpus[name]
        print(f"| {name} | {min(c):.3f} | {med[name]:.3f} | {min(c) / min(cpus[ref]):.3f}x / "
              f"{med[name] / med[ref]:.3f}x | {float(np.median(walls[name])):.3f} |")


if __name__ == "__main__":
    main()
