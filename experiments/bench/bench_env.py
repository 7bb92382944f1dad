"""The RL environment's speed (issue 26): steps per second of the PettingZoo ParallelEnv
and agent-steps per second of N teams at once, one core, before and after, side by side.
Prints figures; not a test.

    python experiments/bench/bench_env.py [--before DIR] [--rounds 5] [--teams 64] [--steps 1000]

The paper's scenario (ten agents, 1 ms ticks, 1 kHz beacons, J from the model), random
actions drawn for every agent by one numpy call a step (the policy's cost, a few us, is
in the figures; the row "gymnasium sample()" draws them agent by agent from the action
spaces instead, as ``experiments/env/random_policy.py`` does). Each measure is the
fastest of ``--rounds`` runs (wall time, policy included), with the load average (1 min)
read at the end of that run beside it. Every run is a fresh process pinned to one core,
the trees taking turns: ``--before DIR`` is a source tree of the code before (e.g.
``git archive COMMIT | tar -x -C DIR``), measured through the same public API
(``cosim.env.parallel_env``; ``cosim.env.vector_env`` where it exists, else the same
number of ParallelEnvs stepped in a loop, which is also measured on both).

The floors, on the tree measured last (this one): the Simulation alone advanced one tick
at a time (no environment: what the ParallelEnv can never beat), and the share of the
vector step spent inside compiled calls (every numba kernel the Python code calls,
timed; what the vector environment would cost with no Python at all).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from compiled_timer import timed_compiled  # a sibling module (imports nothing of cosim)

ROOT = Path(__file__).resolve().parents[2]


def _pin() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})


def _load() -> float:
    return os.getloadavg()[0]


def _parallel(env: Any, mode: str, ticks: int, steps: int, sample: bool = False) -> dict[str, float]:
    """One episode of ``steps`` steps of a ParallelEnv under random actions."""
    import numpy as np

    e = env.parallel_env(action=mode, ticks_per_step=ticks)
    names = list(e.possible_agents)
    limit, k = (20.0, 2) if mode == "velocity" else (10.0, 1)
    rng = np.random.default_rng(0)
    for i, a in enumerate(names):
        e.action_space(a).seed(i)
    e.reset(seed=1)
    t0 = time.perf_counter()
    for _ in range(steps):
        if sample:
            acts = {a: e.action_space(a).sample() for a in names}
        else:
            acts = dict(zip(names, rng.uniform(-limit, limit, (len(names), k)).astype(np.float32), strict=True))
        e.step(acts)
    wall = time.perf_counter() - t0
    e.close()
    return {"wall_s": wall, "steps": steps, "agents": len(names), "load": _load()}


def _teams_in_a_loop(env: Any, teams: int, steps: int) -> dict[str, float]:
    """``teams`` ParallelEnvs (seeds 1 ...) stepped one after the other, dict actions."""
    import numpy as np

    es = [env.parallel_env(action="velocity") for _ in range(teams)]
    names = list(es[0].possible_agents)
    rng = np.random.default_rng(0)
    for k, e in enumerate(es):
        e.reset(seed=1 + k)
    t0 = time.perf_counter()
    for _ in range(steps):
        a = rng.uniform(-20.0, 20.0, (teams, len(names), 2)).astype(np.float32)
        for k, e in enumerate(es):
            e.step(dict(zip(names, a[k], strict=True)))
    wall = time.perf_counter() - t0
    for e in es:
        e.close()
    return {"wall_s": wall, "steps": steps, "agents": teams * len(names), "load": _load()}


def _vector(env: Any, teams: int, steps: int) -> dict[str, float]:
    """``teams`` teams in one vector environment (seeds 1 ...), random actions."""
    import numpy as np

    v = env.vector_env(None, num_teams=teams, action="velocity")
    rng = np.random.default_rng(0)
    v.reset(seed=1)
    t0 = time.perf_counter()
    for _ in range(steps):
        v.step(rng.uniform(-20.0, 20.0, (v.num_envs, 2)).astype(np.float32))
    wall = time.perf_counter() - t0
    v.close()
    return {"wall_s": wall, "steps": steps, "agents": v.num_envs, "load": _load()}


def _bare(steps: int) -> dict[str, float]:
    """The paper's Simulation alone, advanced one tick at a time (no environment)."""
    from cosim import config
    from cosim.sim.kernel import Simulation

    sim = Simulation(config.load(None, [f"sim.duration={steps * 1e-3}"]))
    t0 = time.perf_counter()
    for k in range(1, steps + 1):
        sim.advance(k)
    wall = time.perf_counter() - t0
    sim.close()
    return {"wall_s": wall, "steps": steps, "agents": sim.n, "load": _load()}


def _compiled_share(env: Any, teams: int, steps: int) -> dict[str, Any]:
    """The vector step with every compiled function the Python code calls timed: wall (s)
    and per function its calls and time inside (s), less the timer's own cost."""
    from cosim.env import actions, observe
    from cosim.model import tick as K
    from cosim.net import _medium_kernel as MK

    row, inside = timed_compiled((K, MK, observe, actions), lambda: _vector(env, teams, steps))
    row["inside"] = {k: [n, t] for k, (n, t) in inside.items()}
    return row


def worker(a: argparse.Namespace) -> None:
    """One round of every measure in this process; a JSON line on stdout."""
    _pin()
    import cosim
    from cosim import env

    has_vector = hasattr(env, "vector_env")
    for _ in range(2):  # loads (or compiles) every kernel of every measure, before any is measured
        _parallel(env, "velocity", 1, 50)
        _parallel(env, "rhat_bias", 1, 50)
        _parallel(env, "velocity", 10, 5)
        _teams_in_a_loop(env, 2, 5)
        _bare(50)
        if has_vector:
            _vector(env, 2, 5)
    rows = {"parallel, velocity, 1 tick a step": _parallel(env, "velocity", 1, a.steps),
            "parallel, rhat_bias, 1 tick a step": _parallel(env, "rhat_bias", 1, a.steps),
            "parallel, velocity, 10 ticks a step": _parallel(env, "velocity", 10, a.steps),
            "parallel, velocity, gymnasium sample()": _parallel(env, "velocity", 1, a.steps, sample=True),
            f"{a.teams} ParallelEnvs in a loop": _teams_in_a_loop(env, a.teams, a.vector_steps),
            "Simulation alone, 1 tick at a time": _bare(a.steps)}
    if has_vector:
        rows[f"vector_env, {a.teams} teams"] = _vector(env, a.teams, a.vector_steps)
        if a.floor:
            rows["vector_env, compiled calls timed"] = _compiled_share(env, a.teams, a.vector_steps)
    print(json.dumps({"cosim": str(Path(cosim.__file__).parent), "rows": rows}))


def _run(tree: Path, a: argparse.Namespace, floor: bool) -> dict[str, Any]:
    cmd = [sys.executable, __file__, "--worker", "--steps", str(a.steps), "--teams", str(a.teams),
           "--vector-steps", str(a.vector_steps), *(["--floor"] if floor else [])]
    envv = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
    out = subprocess.run(cmd, env=envv, capture_output=True, text=True, check=True).stdout
    got: dict[str, Any] = json.loads(out.strip().splitlines()[-1])
    if Path(got["cosim"]).resolve() != (tree / "cosim").resolve():
        raise SystemExit(f"bench_env: {tree} imported cosim from {got['cosim']}")
    return got["rows"]


def _rate(r: dict[str, float]) -> tuple[float, float]:
    return r["steps"] / r["wall_s"], r["steps"] * r["agents"] / r["wall_s"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0] if __doc__ else None)
    ap.add_argument("--before", type=Path, default=None, help="a source tree of the code before")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--teams", type=int, default=64)
    ap.add_argument("--steps", type=int, default=1000, help="steps of each ParallelEnv measure")
    ap.add_argument("--vector-steps", type=int, default=200, help="steps of each measure of many teams")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--floor", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        worker(a)
        return
    from rich.console import Console
    from rich.table import Table

    trees = {"after": ROOT} if a.before is None else {"before": a.before.resolve(), "after": ROOT}
    best: dict[str, dict[str, dict[str, Any]]] = {k: {} for k in trees}
    floor: dict[str, Any] = {}
    for rnd in range(a.rounds):
        for name, tree in trees.items():  # the trees take turns
            rows = _run(tree, a, floor=name == "after")
            for row, r in rows.items():
                if row == "vector_env, compiled calls timed":
                    if not floor or r["wall_s"] < floor["wall_s"]:
                        floor = r
                elif row not in best[name] or r["wall_s"] < best[name][row]["wall_s"]:
                    best[name][row] = r
        print(f"round {rnd + 1}/{a.rounds} done, load {_load():.2f}", file=sys.stderr)
    names = list(dict.fromkeys(row for t in best.values() for row in t))
    t = Table(title=f"cosim.env, paper scenario (10 agents), one core, fastest of {a.rounds} runs "
                    f"(load average beside each)")
    t.add_column("measure")
    for name in trees:
        t.add_column(f"{name}: steps/s")
        t.add_column(f"{name}: agent-steps/s")
        t.add_column("load")
    for row in names:
        cells = [row]
        for name in trees:
            r = best[name].get(row)
            if r is None:
                cells += ["-", "-", "-"]
            else:
                s, ag = _rate(r)
                cells += [f"{s:,.0f}", f"{ag:,.0f}", f"{r['load']:.2f}"]
        t.add_row(*cells)
    con = Console(width=170)
    con.print(t)
    if floor:
        steps, teams = floor["steps"], a.teams
        inside = sum(v[1] for v in floor["inside"].values())
        ft = Table(title=f"the vector step's floor: {teams} teams, compiled calls timed (fastest of {a.rounds}, "
                         f"load {floor['load']:.2f}); per team-step")
        for c in ("part", "us per team-step", "agent-steps/s if it were all"):
            ft.add_column(c)
        per = 1e6 / (steps * teams)
        ag = floor["agents"] / teams
        bare = best["after"].get("Simulation alone, 1 tick at a time")
        rows = [("the step (timers on)", floor["wall_s"]), ("compiled calls", inside),
                *((f"  {k} ({n / (steps * teams):.2g} a team-step)", v) for k, (n, v) in
                  sorted(floor["inside"].items(), key=lambda kv: -kv[1][1]) if v * per > 0.05),
                ("the rest: Python (engine and environment) and SimPy", floor["wall_s"] - inside)]
        for part, w in rows:
            us = w * per
            ft.add_row(part, f"{us:.1f}", f"{ag * 1e6 / us:,.0f}" if us > 0 else "-")
        if bare is not None:
            us = bare["wall_s"] / bare["steps"] * 1e6
            ft.add_row("Simulation alone, 1 tick at a time (no environment, no timers)", f"{us:.1f}",
                       f"{ag * 1e6 / us:,.0f}")
        con.print(ft)


if __name__ == "__main__":
    main()
