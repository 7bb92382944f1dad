"""Issue 29: each link's dither amplitude from the coherence time it measures (``esc.dither =
"measured"``, auto's default since issue 29) against auto's one amplitude before (``esc.dither = "fixed"``).

    python experiments/measured_esc/dither.py

Reads ``out/targets/<cond>_<layout>`` (the default, ``targets/<cond>_<layout>.toml``) and
``out/targets/fixed_<cond>_<layout>`` (``targets/fixed_<cond>_<layout>.toml``), both made by
``python experiments/measured_esc/targets.py <cond> fixed_<cond>`` (seeds 11 to 15), and the
same two with ``_s21`` (``cosim sweep targets/NAME.toml --seed 21 --out out/targets/NAME_s21
--jobs 2``: seeds 21 to 25, the 1 and 3 Hz rows), and prints the markdown tables of README.md's
section: per row the median / worst link error at 60 s (mean ± 95 % Student-t half-width over the
seeds; under shadowing against the optimum each link's seeker can see, ``estimate_error_seen_*``),
the team connected throughout, the link deaths, and the dither amplitude the links ran at the end
(the median over the seeds of each run's median over its links, and the range of the runs' 10th
to 90th percentiles).
"""

from __future__ import annotations

import json

import numpy as np
from targets import OUT, SEEN, errors, rows, value

CONDS = (("independent", "independent"), ("doppler20", "20 Hz"), ("correlated", "8 Hz"), ("doppler3", "3 Hz"),
         ("doppler1", "1 Hz"), ("shadowing4", "shadowing 4 dB"))


def worst(name: str, cond: str) -> str:
    """Each seed's worst link error (%), in seed order."""
    kind = "seen_" if cond in SEEN else ""
    rs = sorted(rows(name), key=lambda r: int(r["seed"]))
    return ", ".join(f"{100 * (value(r, f'estimate_error_{kind}max') or 0.0):.1f}" for r in rs)


def amplitude(name: str) -> str:
    """The dither amplitude (m) the links of the runs of ``name`` ran at the end."""
    ds = [json.loads(p.read_text())["tuning"]["dither"].get("a_links_m")
          for p in sorted((OUT / name / "runs").glob("*/summary.json"))]
    ds = [d for d in ds if d is not None and d["links"]]
    if not ds:
        return "–"
    med = np.median([d["median"] for d in ds])
    return f"{med:.2f} ({min(d['q10'] for d in ds):.2f} to {max(d['q90'] for d in ds):.2f})"


def main() -> None:
    print("| fading | layout | a fixed: median / worst, connected, deaths | a measured: the same "
          "| a (m) that ran, measured: median (10-90 %) |")
    print("|---|---|---|---|---|")
    for cond, label in CONDS:
        for layout in ("chain", "gabriel"):
            print(f"| {label} | {layout} | {errors(f'fixed_{cond}_{layout}', cond)} | "
                  f"{errors(f'{cond}_{layout}', cond)} | {amplitude(f'{cond}_{layout}')} |")
    print()
    print("| seeds 21 to 25 | layout | a fixed | a measured | worst link per seed (%): fixed; measured |")
    print("|---|---|---|---|---|")
    for cond, label in (("doppler3", "3 Hz"), ("doppler1", "1 Hz")):
        for layout in ("chain", "gabriel"):
            off, on = f"fixed_{cond}_{layout}_s21", f"{cond}_{layout}_s21"
            print(f"| {label} | {layout} | {errors(off, cond)} | {errors(on, cond)} | "
                  f"{worst(off, cond)}; {worst(on, cond)} |")


if __name__ == "__main__":
    main()
