"""The paper's scheme in space (issue 27 item 6): 8 drones at altitude spreading from a
cluster (``config.toml``), with the paper's agents (``single`` integrators, now in 3-D)
and with thrust-bounded bodies (``3d``: 2 g, and 4 g), J from the model and from packets.
Does the team stay connected (lambda2 over time), do the links' estimates reach r*
(median and worst |r_hat - r*| / r*), and what does it cost the drones in altitude.

    python experiments/aerial/run.py [--duration 30] [--out experiments/aerial]

Writes ``results.json``, ``figures/verdict.png`` (lambda2, estimate errors and mean
altitude against time) and ``figures/space_<case>.png`` (the trajectories in space and
from the side, :func:`cosim.outputs.figures.space`), and prints the README's table. One
run at a time: the machine is shared.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from cosim import config
from cosim.outputs import figures
from cosim.sim.kernel import Simulation
from cosim.sim.metrics import lambda2

HERE = Path(__file__).resolve().parent
#: case -> its --set values on top of config.toml
CASES: dict[str, list[str]] = {
    "single": ['agent.dynamics="single"'],
    "3d": [],
    "3d-packets": ['esc.j_source="packets"'],
    "3d-4g": ["agent.3d.thrust_max=39.24"],
}
EVERY = 10  #: samples between two points of the series (0.1 s)


def series(ts: dict[str, np.ndarray], r_star: float) -> dict[str, list[float]]:
    """Every :data:`EVERY` samples: lambda2 of the links' graph, the median and worst
    |r_hat - r*| / r* over the links, and the team's mean and lowest altitude (m)."""
    n = ts["positions"].shape[1]
    out: dict[str, list[float]] = {"t": [], "lambda2": [], "err_median": [], "err_max": [], "z_mean": [],
                                   "z_min": []}
    for k in range(0, len(ts["t"]), EVERY):
        m = ts["link_sample"] == k
        err = np.abs(ts["r_hat"][m] - r_star) / r_star
        out["t"].append(float(ts["t"][k]))
        out["lambda2"].append(lambda2(n, ts["link_i"][m], ts["link_j"][m]))
        out["err_median"].append(float(np.median(err)) if m.any() else float("nan"))
        out["err_max"].append(float(np.max(err)) if m.any() else float("nan"))
        out["z_mean"].append(float(ts["positions"][k, :, 2].mean()))
        out["z_min"].append(float(ts["positions"][k, :, 2].min()))
    return out


def one(case: str, duration: float, folder: Path) -> dict[str, Any]:
    cfg = config.load(HERE / "config.toml", [f"sim.duration={duration}", *CASES[case]])
    res = Simulation(cfg).run()
    s, ts = res.summary, res.timeseries
    figures.space(ts, folder / "figures" / f"space_{case}.png")
    z = ts["positions"][..., 2]
    return {"case": case, "sets": CASES[case], "r_star": s["r_star"],
            "connected_throughout": s["connected_throughout"], "lambda2_min": s["lambda2_min"],
            "lambda2_final": s["lambda2_final"], "links_final": s["links_final"],
            "estimate_error_median": s["estimate_error_median"], "estimate_error_max": s["estimate_error_max"],
            "estimate_error_median_tail": s["estimate_error_median_tail"],
            "convergence_time_s": s["convergence_time_s"], "spacing_min": s["spacing_min"],
            "spacing_error_median_tail": s["spacing_error_median_tail"],
            "z_mean_start": float(z[0].mean()), "z_mean_end": float(z[-1].mean()),
            "z_min_end": float(z[-1].min()), "z_max_end": float(z[-1].max()),
            "wall_s": s["wall_time_s"], "series": series(ts, s["r_star"])}


def table(rows: list[dict[str, Any]]) -> str:
    out = ["| case | connected | lambda2 min / final | r_hat error median / worst (end) | r_hat converged (s) | "
           "spacing error (tail) | mean altitude start -> end (m) | altitudes at the end (m) |",
           "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        conv = r["convergence_time_s"]
        out.append(f"| {r['case']} | {'yes' if r['connected_throughout'] else 'NO'} | "
                   f"{r['lambda2_min']:.3f} / {r['lambda2_final']:.3f} | "
                   f"{100 * r['estimate_error_median']:.3g} % / {100 * r['estimate_error_max']:.3g} % | "
                   f"{'never' if conv is None else f'{conv:.2f}'} | {100 * r['spacing_error_median_tail']:.2f} % | "
                   f"{r['z_mean_start']:.1f} -> {r['z_mean_end']:.1f} | "
                   f"{r['z_min_end']:.1f} .. {r['z_max_end']:.1f} |")
    return "\n".join(out)


def figure(rows: list[dict[str, Any]], path: Path) -> None:
    """lambda2, the estimate errors and the mean altitude against time, every case."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), layout="constrained")
    for r in rows:
        s = r["series"]
        line, = axes[0].plot(s["t"], s["lambda2"], lw=1, label=r["case"])
        axes[1].plot(s["t"], 100 * np.asarray(s["err_median"]), lw=1, color=line.get_color(), label=r["case"])
        axes[1].plot(s["t"], 100 * np.asarray(s["err_max"]), lw=0.8, ls=":", color=line.get_color())
        axes[2].plot(s["t"], s["z_mean"], lw=1, color=line.get_color(), label=r["case"])
    axes[0].set_ylabel("lambda2 of the links' graph")
    axes[0].set_title("Connectivity (0: disconnected)")
    axes[1].set_yscale("log")
    axes[1].set_ylabel("|r_hat - r*| / r*, % (median; dotted: worst)")
    axes[1].set_title("Estimates of r*")
    axes[2].axhline(0.0, color="tab:brown", lw=1)
    axes[2].set_ylabel("mean altitude, m (brown: the ground)")
    axes[2].set_title("Altitude")
    for ax in axes:
        ax.set_xlabel("t, s")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=30.0, help="simulated seconds of each run")
    ap.add_argument("--out", type=Path, default=HERE, help="folder of results.json and figures/")
    args = ap.parse_args()
    rows = [one(case, args.duration, args.out) for case in CASES]
    figure(rows, args.out / "figures" / "verdict.png")
    tmp = args.out / "results.json.tmp"
    tmp.write_text(json.dumps(rows, indent=1) + "\n")
    tmp.replace(args.out / "results.json")
    print(table(rows))


if __name__ == "__main__":
    main()
