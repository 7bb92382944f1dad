"""Issue 29: the estimator's memory from the coherence time each link measures on line
(``estimator.memory = "measured"``) against the memory from the configured Doppler (the default).

    python experiments/measured_esc/memory.py

Reads ``out/targets/<cond>_<layout>`` (the default, ``targets/<cond>_<layout>.toml``) and
``out/targets/memory_<cond>_<layout>`` (``targets/memory_<cond>_<layout>.toml``), both made by
``python experiments/measured_esc/targets.py <cond> memory_<cond>`` (seeds 11 to 15), and prints
the markdown table of README.md's section: per row the median / worst link error at 60 s (mean
± 95 % Student-t half-width over the seeds), the team connected throughout, the link deaths, and
the coherence time the links measured at the end (the median over the seeds of each run's median
over its links, and the range of the runs' 10th to 90th percentiles) beside the configured one.
"""

from __future__ import annotations

import json

import numpy as np
from targets import OUT, errors

CONDS = (("independent", "independent"), ("doppler20", "20 Hz"), ("correlated", "8 Hz"), ("doppler3", "3 Hz"),
         ("doppler1", "1 Hz"))


def coherence(name: str) -> str:
    """The measured coherence time (ms) of the runs of ``name``, beside the configured one."""
    cs = [json.loads(p.read_text())["tuning"]["estimator"].get("coherence_s")
          for p in sorted((OUT / name / "runs").glob("*/summary.json"))]
    cs = [c for c in cs if c is not None and c["measured"]["links"]]
    if not cs:
        return "–"
    med = np.median([c["measured"]["median"] for c in cs])
    lo, hi = min(c["measured"]["q10"] for c in cs), max(c["measured"]["q90"] for c in cs)
    conf = cs[0]["configured"]
    return (f"{'static' if conf is None else f'{1e3 * conf:.3g}'} / {1e3 * med:.3g} "
            f"({1e3 * lo:.3g} to {1e3 * hi:.3g})")


def main() -> None:
    print("| fading | layout | configured memory: median / worst, connected, deaths | measured memory: the same "
          "| T_c (ms): configured / measured median (10-90 %) |")
    print("|---|---|---|---|---|")
    for cond, label in CONDS:
        for layout in ("chain", "gabriel"):
            print(f"| {label} | {layout} | {errors(f'{cond}_{layout}')} | {errors(f'memory_{cond}_{layout}')} "
                  f"| {coherence(f'memory_{cond}_{layout}')} |")


if __name__ == "__main__":
    main()
