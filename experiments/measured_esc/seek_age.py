"""Issue 29, the Gabriel layout's worst links: ``neighbours.seek_age`` (a link sought only once it
has been a neighbour that long since it was born new) against auto without it.

    python experiments/measured_esc/seek_age.py            # seeds 11 to 15: out/targets/NAME against out/seek_age/NAME
    python experiments/measured_esc/seek_age.py --check    # seeds 21 to 25: out/seek_age_check/NAME, both in one sweep
    python experiments/measured_esc/seek_age.py --out=seek_life [--check]  # neighbours.seek_clock = "life"

``out/seek_age/NAME`` is ``cosim sweep targets/NAME.toml --seed 11 --grid neighbours.seek_age=5
--out out/seek_age/NAME --jobs 2``; ``out/seek_age_check/NAME`` the same with ``--seed 21 --grid
neighbours.seek_age=0,5``; ``out/seek_life/NAME`` and ``out/seek_life_check/NAME`` the same with
``--set neighbours.seek_clock=life`` (and ``--grid neighbours.seek_age=5`` only). Per row, without and with the rule: the median and the worst link over
the links sought (the rows' figures: against r*, or r*_seen under shadowing; mean ± 95 % Student-t
half-width over the seeds, then the worst link per seed), the team connected throughout; with the
rule, the links alive at the end but not sought (summed over the seeds) and the worst link over
every link alive, sought or not (the mean over the seeds: a diagnostic, the figure a user who
counts every link would see).
"""

from __future__ import annotations

import json
import sys

import numpy as np
import worst_links as W
from targets import OUT, mean_ci, rows, value

ROWS = ("independent_gabriel", "doppler20_gabriel", "correlated_gabriel", "doppler3_gabriel", "doppler1_gabriel",
        "shadowing4_gabriel", "shadowing8_gabriel", "csma_gabriel", "tdma_gabriel", "independent_chain",
        "doppler3_chain", "doppler1_chain", "shadowing4_chain", "shadowing8_chain", "tdma_chain")
CHECK = ("independent_gabriel", "doppler3_gabriel", "doppler1_gabriel", "shadowing4_gabriel", "shadowing8_gabriel")


def figures(rs: list[dict[str, str]]) -> str:
    """Median / worst (mean ± CI, %), the worst per seed and connected, of the runs ``rs``."""
    if not rs:
        return "not run | |"
    seen = value(rs[0], "estimate_error_seen_max") is not None
    key = "estimate_error_seen_" if seen else "estimate_error_"
    med = mean_ci([value(r, key + "median") or 0.0 for r in rs])
    mx = [value(r, key + "max") or 0.0 for r in rs]
    conn = sum(value(r, "connected_throughout") == 1.0 for r in rs)
    worst = mean_ci(mx)
    return (f"{100 * med[0]:.2f} ± {100 * med[1]:.2f} / {100 * worst[0]:.1f} ± {100 * worst[1]:.1f} | "
            + ", ".join(f"{100 * v:.1f}" for v in mx) + f"; {conn}/{len(rs)}")


def every_link(folder: str, rs: list[dict[str, str]]) -> str:
    """The links alive at the end and not sought (summed) and the mean worst over every link alive."""
    out, worst = 0, []
    for r in rs:
        run = str(OUT / folder / "runs" / r["run"])
        s = json.loads((OUT / folder / "runs" / r["run"] / "summary.json").read_text())
        out += s["links_final"] - s.get("links_sought_final", s["links_final"])
        d = dict(np.load(run + "/timeseries.npz"))
        worst.append(max(e for _, _, e in W.row_errors(d, s["r_star"], every=True)))
    return f"{out} | {100 * np.mean(worst):.1f}"


def main(check: bool, out: str) -> None:
    """The table of the sweeps ``out/<out>/NAME`` (with ``check``: ``out/<out>_check/NAME``, against the
    ``seek_age = 0`` runs of ``out/seek_age_check/NAME``)."""
    print("| row | auto: median / worst % | per seed; connected | seek_age = 5 s: median / worst % | per seed; "
          "connected | alive, not sought | worst alive % |\n|---|---|---|---|---|---|---|")
    for name in CHECK if check else ROWS:
        folder = f"../{out}_check/{name}" if check else f"../{out}/{name}"
        new = [r for r in rows(folder) if float(r["neighbours.seek_age"]) > 0.0]
        base = ([r for r in rows(f"../seek_age_check/{name}") if float(r["neighbours.seek_age"]) == 0.0]
                if check else rows(name))
        print(f"| {name} | {figures(base)} | {figures(new)} | {every_link(folder, new) if new else ' | '} |")


if __name__ == "__main__":
    args = sys.argv[1:]
    main("--check" in args, next((a.split("=", 1)[1] for a in args if a.startswith("--out=")), "seek_age"))
