"""The paper's scheme on other bodies (issue 15): the paper scenario with single
integrators, double integrators and unicycles (and the potential controller), J from
the model and from packets; does connectivity hold, does the formation reach the
spacing the single integrators reach, and how much longer it takes.

    python experiments/agents/verdict.py [--duration 30] [--out experiments/agents/results.json]

Writes the figures as JSON and prints the README's table. One process per run (two at
a time): the machine is shared.
"""

from __future__ import annotations

import argparse
import json
import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from cosim import config
from cosim.sim.kernel import Simulation

BODIES = {
    "single": [],
    "double": ['agent.dynamics="double"'],
    "unicycle": ['agent.dynamics="unicycle"'],
    "single, potential": ['agent.controller="potential"'],
}
SOURCES = ("model", "packets")
SETTLE_M = 2.0  #: a formation has settled once every agent stays within this of its final position, m


def settle_time(t: np.ndarray, pos: np.ndarray, band: float = SETTLE_M) -> float:
    """The first time (s) after which every agent stays within ``band`` (m) of where it ends."""
    off = np.linalg.norm(pos - pos[-1], axis=2).max(axis=1)
    bad = np.flatnonzero(off > band)
    return float(t[0]) if bad.size == 0 else float(t[min(bad[-1] + 1, len(t) - 1)])


def one(args: tuple[str, str, float]) -> dict[str, Any]:
    body, src, duration = args
    cfg = config.resolve({}, [f"sim.duration={duration}", f'esc.j_source="{src}"', *BODIES[body]])
    res = Simulation(cfg).run()
    s, ts = res.summary, res.timeseries
    p = ts["positions"]
    v = np.linalg.norm(np.diff(p, axis=0), axis=2) / np.diff(ts["t"])[:, None]
    return {"body": body, "j_source": src, "connected_throughout": s["connected_throughout"],
            "lambda2_min": s["lambda2_min"], "spacing_min": s["spacing_min"], "links_final": s["links_final"],
            "spacing_error_median_tail": s["spacing_error_median_tail"],
            "estimate_error_median_tail": s["estimate_error_median_tail"],
            "convergence_time_s": s["convergence_time_s"], "settle_s": settle_time(ts["t"], p),
            "speed_max_sampled": float(v.max()), "final_positions": p[-1].tolist(), "wall_s": s["wall_time_s"]}


def table(rows: list[dict[str, Any]]) -> str:
    ref = {r["j_source"]: np.array(r["final_positions"]) for r in rows if r["body"] == "single"}
    out = ["| body | J from | connected | lambda2 min | spacing error (tail) | r_hat error (tail) | "
           "r_hat converged (s) | formation settled (s) | final positions vs single, max (m) |",
           "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        dev = float(np.linalg.norm(np.array(r["final_positions"]) - ref[r["j_source"]], axis=1).max())
        conv = r["convergence_time_s"]
        out.append(f"| {r['body']} | {r['j_source']} | {'yes' if r['connected_throughout'] else 'NO'} | "
                   f"{r['lambda2_min']:.3f} | {100 * r['spacing_error_median_tail']:.2f} % | "
                   f"{100 * r['estimate_error_median_tail']:.2f} % | "
                   f"{'-' if conv is None else f'{conv:.2f}'} | {r['settle_s']:.2f} | {dev:.2f} |")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=30.0, help="simulated seconds of each run")
    ap.add_argument("--out", type=Path, default=Path(__file__).with_name("results.json"))
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    jobs = [(b, s, a.duration) for s in SOURCES for b in BODIES]
    with ProcessPoolExecutor(a.jobs) as ex:
        rows = list(ex.map(one, jobs))
    a.out.write_text(json.dumps({"duration_s": a.duration, "rows": rows}, indent=1,
                                default=lambda x: None if isinstance(x, float) and math.isnan(x) else x) + "\n")
    print(table(rows))


if __name__ == "__main__":
    main()
