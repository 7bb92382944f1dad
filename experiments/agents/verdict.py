"""The paper's scheme on other bodies (issue 15): single integrators, double
integrators and unicycles (and the potential controller on single integrators), in
the paper's scenario (range rule: not every link can be at r*) and a 6-agent chain
(fixed line links: every one can), J from the model and from packets. Does
connectivity hold, does the spacing reach r* (or what the single integrators reach),
and how much longer it takes.

    python experiments/agents/verdict.py [--duration 30] [--out experiments/agents/results.json]

Spacing error: the median over live links of |spacing - r*| / r* (over the last 2 s:
``summary.spacing_error_median_tail``); it settles once it stays within 1 % of r* of
its final value.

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
SCENARIOS = {"paper": [], "chain": ['scenario.name="chain"', "scenario.n=6"]}
BAND = 0.01  #: the spacing has settled once its median error stays within this (of r*) of its final value
TAIL_S = 2.0
REACH = 0.05  #: "reaches r*": the median spacing error first within this


def spacing_error(ts: dict[str, np.ndarray], r_star: float) -> np.ndarray:
    """Per sample, the median over live links of |spacing - r*| / r*."""
    k = ts["link_sample"]
    err = np.abs(ts["spacing"] - r_star) / r_star
    out = np.full(len(ts["t"]), np.nan)
    for q in np.unique(k):
        out[q] = np.median(err[k == q])
    return out


def settle_time(t: np.ndarray, m: np.ndarray) -> float:
    """The first time (s) after which ``m`` stays within :data:`BAND` of its mean over the tail."""
    final = float(np.nanmean(m[t >= t[-1] - TAIL_S]))
    bad = np.flatnonzero(~(np.abs(m - final) <= BAND))
    return float(t[0]) if bad.size == 0 else float(t[min(bad[-1] + 1, len(t) - 1)])


def one(args: tuple[str, str, str, float]) -> dict[str, Any]:
    scen, body, src, duration = args
    cfg = config.resolve({}, [f"sim.duration={duration}", f'esc.j_source="{src}"', *SCENARIOS[scen], *BODIES[body]])
    res = Simulation(cfg).run()
    s, ts = res.summary, res.timeseries
    p = ts["positions"]
    v = np.linalg.norm(np.diff(p, axis=0), axis=2) / np.diff(ts["t"])[:, None]
    m = spacing_error(ts, s["r_star"])
    return {"scenario": scen, "body": body, "j_source": src, "connected_throughout": s["connected_throughout"],
            "lambda2_min": s["lambda2_min"], "spacing_min": s["spacing_min"], "links_final": s["links_final"],
            "spacing_error_median_tail": s["spacing_error_median_tail"],
            "estimate_error_median_tail": s["estimate_error_median_tail"],
            "convergence_time_s": s["convergence_time_s"], "spacing_settled_s": settle_time(ts["t"], m),
            "speed_max_sampled": float(v.max()), "final_positions": p[-1].tolist(), "wall_s": s["wall_time_s"],
            "t": ts["t"][::10].tolist(), "spacing_error": m[::10].tolist()}


def first_within(r: dict[str, Any], band: float = REACH) -> float | None:
    """The first time (s, to 0.1 s) the median spacing error is within ``band`` of r*."""
    m = np.asarray(r["spacing_error"], dtype=float)
    hit = np.flatnonzero(m <= band)
    return float(r["t"][hit[0]]) if hit.size else None


def shape_change(a: list[list[float]], b: list[list[float]]) -> float:
    """The largest change of a pairwise distance between two formations, m (blind to a
    rigid motion of the whole team, which nothing in the scheme holds)."""
    pa, pb = np.array(a), np.array(b)
    da = np.linalg.norm(pa[:, None] - pa[None], axis=2)
    db = np.linalg.norm(pb[:, None] - pb[None], axis=2)
    return float(np.abs(da - db).max())


def table(rows: list[dict[str, Any]]) -> str:
    ref = {(r["scenario"], r["j_source"]): r for r in rows if r["body"] == "single"}
    out = ["| scenario | body | J from | connected | lambda2 min | spacing error (tail) | r_hat error (tail) | "
           "r_hat converged (s) | spacing within 5 % (s) | spacing settled (s) | shape vs single (m) | fastest (m/s) |",
           "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        base = ref[(r["scenario"], r["j_source"])]
        conv, reach = r["convergence_time_s"], first_within(r)
        out.append(f"| {r['scenario']} | {r['body']} | {r['j_source']} | "
                   f"{'yes' if r['connected_throughout'] else 'NO'} | {r['lambda2_min']:.3f} | "
                   f"{100 * r['spacing_error_median_tail']:.2f} % | {100 * r['estimate_error_median_tail']:.2f} % | "
                   f"{'-' if conv is None else f'{conv:.2f}'} | {'-' if reach is None else f'{reach:.1f}'} | "
                   f"{r['spacing_settled_s']:.2f} | "
                   f"{shape_change(r['final_positions'], base['final_positions']):.2f} | "
                   f"{r['speed_max_sampled']:.1f} |")
    return "\n".join(out)


def figure(rows: list[dict[str, Any]], path: Path) -> None:
    """The median spacing error against time, one panel per scenario and J source."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for ax, (scen, src) in zip(axes.ravel(), [(c, s) for c in SCENARIOS for s in SOURCES], strict=True):
        for r in rows:
            if r["scenario"] == scen and r["j_source"] == src:
                ax.plot(r["t"], 100 * np.asarray(r["spacing_error"], dtype=float), label=r["body"], lw=1)
        ax.set_title(f"{scen}, J from {src}")
        ax.set_ylabel("median |r_ij - r*| / r*, %")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t, s")
    axes[0, 0].legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=30.0, help="simulated seconds of each run")
    ap.add_argument("--out", type=Path, default=Path(__file__).with_name("results.json"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--table", action="store_true", help="print the table and redraw the figure from --out")
    a = ap.parse_args()
    if a.table:
        rows = json.loads(a.out.read_text())["rows"]
        figure(rows, a.out.with_name("figures") / "spacing_error.png")
        print(table(rows))
        return
    jobs = [(c, b, s, a.duration) for c in SCENARIOS for s in SOURCES for b in BODIES]
    with ProcessPoolExecutor(a.jobs) as ex:
        rows = list(ex.map(one, jobs))
    a.out.write_text(json.dumps({"duration_s": a.duration, "rows": rows}, indent=1,
                                default=lambda x: None if isinstance(x, float) and math.isnan(x) else x) + "\n")
    figure(rows, a.out.with_name("figures") / "spacing_error.png")
    print(table(rows))


if __name__ == "__main__":
    main()
