"""Exploration helper: one run with overrides; prints the summary and per-link detail.

    python experiments/measured_esc/probe.py NAME --set esc.k=20 --set ... [--seed 1]

Writes out/probe/NAME/{config.toml,summary.json,timeseries.npz} (no figures).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from cosim import config
from cosim.outputs import run_folder as output
from cosim.sim.kernel import Simulation

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("name")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("config", nargs="?")
    a = ap.parse_args(argv)
    cfg = config.load(a.config, a.set, a.seed)
    sim = Simulation(cfg)
    try:
        res = sim.run()
    finally:
        sim.close()
    out = HERE / "out" / "probe" / a.name
    output.write_run(out, res, figures=False)
    s = res.summary
    keys = ["estimate_error_median", "estimate_error_max", "spacing_error_median", "spacing_median",
            "spacing_min", "spacing_max", "convergence_time_s", "links_final", "links_born",
            "links_died", "wall_time_s"]
    print(a.name, json.dumps({k: s.get(k) for k in keys}))
    ts = res.timeseries
    last = len(ts["t"]) - 1
    fin = ts["link_sample"] == last
    rs = s["r_star"]
    for i, j, rh, sp in zip(ts["link_i"][fin], ts["link_j"][fin], ts["r_hat"][fin], ts["spacing"][fin], strict=False):
        print(f"  {i}->{j}: r_hat {rh:7.2f} ({(rh - rs) / rs:+.3f})  spacing {sp:7.2f} ({(sp - rs) / rs:+.3f})")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
