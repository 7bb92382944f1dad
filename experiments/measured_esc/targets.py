"""Issues 14's and 29's target rows: run the sweeps of ``targets/`` and report them.

    python experiments/measured_esc/targets.py                # every sweep (resumable), then the report
    python experiments/measured_esc/targets.py --report-only  # targets.md and figures/ from out/targets/
    python experiments/measured_esc/targets.py independent    # some conditions only

Each ``targets/<condition>_<layout>.toml`` is an ordinary ``cosim sweep`` configuration;
this runs ``cosim sweep targets/NAME.toml --seed 11 --out out/targets/NAME --jobs 2`` for each
(seeds 11 to 15: none of them tuned on; issue 14 tuned on seeds 1 to 5, issue 29 on 1 and 2), then
writes ``targets.md`` (every row: mean and 95 % Student-t half-width over the seeds, and
the per-seed values; the verdict against the issue's targets) and
``figures/targets_<condition>.png`` (estimate error against time: the median and the worst
link over the links alive, every seed thin, their mean thick, chain and Gabriel).
"""

from __future__ import annotations

import argparse
import csv
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
OUT = HERE / "out" / "targets"
LAYOUTS = ("chain", "gabriel")
#: condition -> (label, median target, worst-link target)
CONDITIONS: dict[str, tuple[str, float, float]] = {
    "independent": ("independent fading, 1 kHz", 0.015, 0.06),
    "correlated": ("correlated fading, 8 Hz Doppler, 1 kHz (Clarke fading, a function of time)", 0.03, 0.10),
    "correlated_gm": ("correlated fading, 8 Hz Doppler, 1 kHz (per-beacon Gauss-Markov chain, "
                      "radio.fading_model = \"gauss-markov\")", 0.03, 0.10),
    "csma": ("wifi-adhoc CSMA, 200 Hz per agent (37 % of the air busy), random beacon phases", 0.03, 0.10),
    "tdma": ("wirelesshart TDMA, 10 Hz per agent, 120 s (issue 29: 3 % / 10 %; issue 14 asked 5 % / 15 %)", 0.03, 0.10),
    "rmin100": ("r_min = 100 m (r* = 105.38 m), independent", 0.03, 0.10),
    "snr0_1e6": ("snr0 = 1e6 (r* = 55.94 m), independent", 0.03, 0.10),
    "shadowing": ("shadowing sigma = 6 dB, d_corr = 20 m: each link against its own optimum", 0.03, math.inf),
    # issue 29
    "doppler3": ("correlated fading, 3 Hz Doppler, 1 kHz (Clarke; coherence 141 ms)", 0.03, 0.10),
    "doppler1": ("correlated fading, 1 Hz Doppler, 1 kHz (Clarke; coherence 423 ms)", 0.03, 0.10),
    "doppler1_120": ("correlated fading, 1 Hz Doppler, 1 kHz, 120 s (errors at t = 120 s: fade_bound.py)", 0.03, 0.10),
    "doppler1_240": ("correlated fading, 1 Hz Doppler, 1 kHz, 240 s (errors at t = 240 s: fade_bound.py)", 0.03, 0.10),
    "doppler1_a6": ("correlated fading, 1 Hz Doppler, 1 kHz, a dither of 6 m (esc.a = 6; auto: 3 m)", 0.03, 0.10),
    "shadowing4": ("shadowing sigma = 4 dB, d_corr = 20 m: each link against the optimum its seeker can see", 0.03, 0.10),
    "shadowing8": ("shadowing sigma = 8 dB, d_corr = 20 m: each link against the optimum its seeker can see", 0.03, 0.10),
    # issue 29's first table: the rows that held before it, on the chain (targets/<name>_chain.toml only)
    "snr0_3e6": ("channel.snr0 = 3e6 (r* = 63.05 m), independent", 0.03, 0.10),
    "rx180": ("channel.r_x = 180 (r* = 69.18 m), independent", 0.03, 0.10),
    "doppler20": ("correlated fading, 20 Hz Doppler, 1 kHz (Clarke)", 0.03, 0.10),
    "csma50": ("wifi-adhoc CSMA, 50 Hz per agent, random beacon phases", 0.03, 0.10),
    "double": ("agent.dynamics = \"double\", independent", 0.03, 0.10),
    # issue 29: the rows above with each link's estimator memory from the coherence time it measures
    # (estimator.memory = "measured"), each against its row's own targets
    "memory_independent": ("independent fading, 1 kHz, estimator.memory = \"measured\"", 0.015, 0.06),
    "memory_doppler20": ("correlated fading, 20 Hz Doppler (Clarke), estimator.memory = \"measured\"", 0.03, 0.10),
    "memory_correlated": ("correlated fading, 8 Hz Doppler (Clarke), estimator.memory = \"measured\"", 0.03, 0.10),
    "memory_doppler3": ("correlated fading, 3 Hz Doppler (Clarke), estimator.memory = \"measured\"", 0.03, 0.10),
    "memory_doppler1": ("correlated fading, 1 Hz Doppler (Clarke), estimator.memory = \"measured\"", 0.03, 0.10),
    # issue 29: the rows above with auto's one dither amplitude on every link (esc.dither = "fixed", its
    # default before the amplitude per link from the coherence time each measures), each against its row's targets
    "fixed_independent": ("independent fading, 1 kHz, esc.dither = \"fixed\"", 0.015, 0.06),
    "fixed_doppler20": ("correlated fading, 20 Hz Doppler (Clarke), esc.dither = \"fixed\"", 0.03, 0.10),
    "fixed_correlated": ("correlated fading, 8 Hz Doppler (Clarke), esc.dither = \"fixed\"", 0.03, 0.10),
    "fixed_doppler3": ("correlated fading, 3 Hz Doppler (Clarke), esc.dither = \"fixed\"", 0.03, 0.10),
    "fixed_doppler1": ("correlated fading, 1 Hz Doppler (Clarke), esc.dither = \"fixed\"", 0.03, 0.10),
    "fixed_shadowing4": ("shadowing sigma = 4 dB, d_corr = 20 m (the seen optimum), esc.dither = \"fixed\"",
                         0.03, 0.10),
}
#: the conditions judged against each link's own optimum (estimate_error_own_*)
OWN = ("shadowing",)
#: the conditions judged against the optimum each link's seeker can see, over the last third
#: of the run (radio.shadowing.seen: estimate_error_seen_*, cosim.sim.shadow_target)
SEEN = ("shadowing4", "shadowing8", "fixed_shadowing4")
FIRST_SEED = 11  #: the sweeps' first seed: seeds 11 to 15, on which nothing was tuned
COLUMNS = ("estimate_error_median", "estimate_error_max", "estimate_error_own_median", "estimate_error_own_max",
           "estimate_error_seen_median", "estimate_error_seen_max",
           "estimate_error_median_tail",
           "spacing_error_median_tail", "convergence_time_s", "links_died", "links_born",
           "connected_throughout", "lambda2_min", "outage_estimate_bias", "outage_estimate_rms", "wall_time_s")


def layouts(cond: str) -> tuple[str, ...]:
    """The layouts a condition has sweeps of (``targets/<cond>_<layout>.toml``)."""
    return tuple(lay for lay in LAYOUTS if (HERE / "targets" / f"{cond}_{lay}.toml").exists())


def run_sweeps(names: list[str], seeds: int | None = None) -> None:
    for name in names:
        cmd = [sys.executable, "-m", "cosim", "sweep", str(HERE / "targets" / f"{name}.toml"),
               "--seed", str(FIRST_SEED), "--out", str(OUT / name), "--jobs", "2", "--quiet"]
        if seeds is not None:
            cmd += ["--seeds", str(seeds)]
        print(" ".join(cmd[1:]), flush=True)
        subprocess.run(cmd, check=True)


def rows(name: str) -> list[dict[str, Any]]:
    path = OUT / name / "results.csv"
    if not path.exists():
        return []
    with path.open() as f:
        return [r for r in csv.DictReader(f) if r["status"] == "ok"]


def value(r: dict[str, Any], key: str) -> float | None:
    v = r.get(key, "")
    if v in ("", None):
        return None
    if v in ("true", "false", "True", "False"):
        return 1.0 if v.lower() == "true" else 0.0
    return float(v)


def mean_ci(x: list[float]) -> tuple[float, float]:
    from scipy.stats import t as student_t

    a = np.asarray(x, dtype=float)
    if a.size < 2:
        return float(a.mean()), math.nan
    return float(a.mean()), float(student_t.ppf(0.975, a.size - 1) * a.std(ddof=1) / math.sqrt(a.size))


def errors(name: str, cond: str = "") -> str:
    """The runs of ``name``: median / worst link error (mean ± 95 % half-width; under a condition of
    :data:`SEEN`, against the optimum each link's seeker can see), connected runs, mean link deaths."""
    rs = rows(name)
    if not rs:
        return "not run"
    kind = "seen_" if cond in SEEN else ""
    med = mean_ci([value(r, f"estimate_error_{kind}median") or 0.0 for r in rs])
    mx = mean_ci([value(r, f"estimate_error_{kind}max") or 0.0 for r in rs])
    conn = sum(value(r, "connected_throughout") == 1.0 for r in rs)
    died = np.mean([value(r, "links_died") or 0.0 for r in rs])
    return (f"{100 * med[0]:.2f} ± {100 * med[1]:.2f} % / {100 * mx[0]:.1f} ± {100 * mx[1]:.1f} %, "
            f"{conn}/{len(rs)}, {died:.0f}")


def fmt(key: str, vals: list[float | None]) -> str:
    num = [v for v in vals if v is not None]
    if key == "connected_throughout":
        return f"{int(sum(num))}/{len(vals)}"
    if key == "convergence_time_s":
        never = len(vals) - len(num)
        txt = "never" if not num else "{:.1f} ± {:.1f} s".format(*mean_ci(num)) if len(num) > 1 else f"{num[0]:.1f} s"
        return txt + (f" (never in {never}/{len(vals)})" if never and num else "")
    if not num:
        return "–"
    scale, unit = (100.0, " %") if "error" in key else (1.0, "")
    m, h = mean_ci(num)
    digits = "{:.3g}" if abs(m * scale) < 100 else "{:.0f}"
    return digits.format(m * scale) + ("" if math.isnan(h) else " ± " + digits.format(h * scale)) + unit


def per_seed(key: str, vals: list[float | None]) -> str:
    scale, form = (100.0, "{:.3g}") if "error" in key else (1.0, "{:.0f}")
    return ", ".join("–" if v is None else form.format(v * scale) for v in vals)


def error_curves(name: str, pattern: str = "*", seen: bool = False) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """Per seed (the runs of ``name`` whose folder matches ``pattern``): the median and the
    largest |r_hat - r*| / r* over the links alive (and sought: ``link_sought``), per sample;
    ``seen``: against ``r_star_seen`` of the time series (the samples it was computed at)."""
    t_out: np.ndarray = np.zeros(0)
    med, worst = [], []
    for run in sorted((OUT / name / "runs").glob(pattern)):
        ts_path = run / "timeseries.npz"
        summ = run / "summary.json"
        if not ts_path.exists() or not summ.exists():
            continue
        import json

        r_star = json.loads(summ.read_text())["r_star"]
        with np.load(ts_path) as z:
            t, k, rh = z["t"], z["link_sample"], z["r_hat"]
            ref = z["r_star_seen"] if seen and "r_star_seen" in z else np.full(rh.shape, r_star)
            if "link_sought" in z:  # the seeker ran on some links alone (neighbours.seek)
                k, rh, ref = k[z["link_sought"]], rh[z["link_sought"]], ref[z["link_sought"]]
            keep = np.isfinite(ref)
            k, rh, ref = k[keep], rh[keep], ref[keep]
        e = np.abs(rh - ref) / ref
        order = np.argsort(k, kind="stable")
        b = np.searchsorted(k[order], np.arange(len(t) + 1))
        m = np.array([np.median(e[order[b[i]:b[i + 1]]]) if b[i + 1] > b[i] else np.nan for i in range(len(t))])
        w = np.array([np.max(e[order[b[i]:b[i + 1]]]) if b[i + 1] > b[i] else np.nan for i in range(len(t))])
        t_out = t
        med.append(m)
        worst.append(w)
    if seen and med:  # r*_seen at some samples only (strided, the last third): those
        sel = np.any([np.isfinite(m) for m in med], axis=0)
        t_out, med, worst = t_out[sel], [m[sel] for m in med], [w[sel] for w in worst]
    return t_out, med, worst


def figure(cond: str) -> Path | None:
    import warnings

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    label, t_med, t_max = CONDITIONS[cond]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    drawn = False
    for ax, layout in zip(axes, LAYOUTS, strict=True):
        t, med, worst = error_curves(f"{cond}_{layout}", seen=cond in SEEN)
        if not med:
            continue
        drawn = True
        for m, w in zip(med, worst, strict=True):
            ax.semilogy(t, 100 * m, color="C0", lw=0.5, alpha=0.5)
            ax.semilogy(t, 100 * w, color="C3", lw=0.5, alpha=0.5)
        with warnings.catch_warnings():  # samples before any link: no mean
            warnings.simplefilter("ignore", RuntimeWarning)
            ax.semilogy(t, 100 * np.nanmean(med, axis=0), color="C0", lw=2, label="median link")
            ax.semilogy(t, 100 * np.nanmean(worst, axis=0), color="C3", lw=2, label="worst link")
        ax.axhline(100 * t_med, color="C0", ls="--", lw=1)
        ax.axhline(100 * t_max, color="C3", ls="--", lw=1)
        ax.set_title(f"{layout} ({len(med)} seeds)")
        ax.set_xlabel("t (s)")
        ax.grid(True, which="both", alpha=0.3)
    if not drawn:
        plt.close(fig)
        return None
    axes[0].set_ylabel("|r_hat - r*_seen| / r*_seen (%)" if cond in SEEN else "|r_hat - r*| / r* (%)")
    axes[0].legend()
    fig.suptitle(f"{label}\nestimate error against time (thin: seeds; thick: their mean; dashed: the targets)")
    fig.tight_layout()
    path = HERE / "figures" / f"targets_{cond}.png"
    path.parent.mkdir(exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def verdict(cond: str, by_layout: dict[str, list[dict[str, Any]]]) -> str:
    _, t_med, t_max = CONDITIONS[cond]
    parts = []
    for layout, rs in by_layout.items():
        if not rs:
            continue
        own = "_seen" if cond in SEEN else "_own" if cond in OWN else ""
        med = mean_ci([value(r, f"estimate_error{own}_median") or 0.0 for r in rs])[0]
        mx = mean_ci([value(r, f"estimate_error{own}_max") or 0.0 for r in rs])[0]
        conn = all(value(r, "connected_throughout") == 1.0 for r in rs)
        ok = med <= t_med and mx <= t_max and conn
        deaths = ""
        if cond.startswith("correlated"):  # link deaths at most twice the independent case's
            ind = rows(f"independent_{layout}")
            died = float(np.mean([value(r, "links_died") or 0.0 for r in rs]))
            base = float(np.mean([value(r, "links_died") or 0.0 for r in ind])) if ind else math.nan
            ok = ok and died <= 2.0 * base
            deaths = f", link deaths {died:.0f} against {base:.0f} independent"
        parts.append(f"{layout}: {'**met**' if ok else '**not met**'} ({100 * med:.2f} % / {100 * mx:.1f} %"
                     f"{'' if conn else ', not always connected'}{deaths})")
    return "; ".join(parts)


def report() -> None:
    lines = ["# Issue 14 and 29 targets: J from packets with the default tuning (`esc.tuning = \"auto\"`)", "",
             "Generated by `python experiments/measured_esc/targets.py` (every sweep, then this page;",
             "`--report-only` remakes the page from `out/targets/*/results.csv`); errors in % of r* at",
             "t = 60 s, mean ± 95 % Student-t half-width over the seeds (per-seed values below each table).",
             f"Seeds {FIRST_SEED} to {FIRST_SEED + 4}: none tuned on (issue 14 tuned on seeds 1 to 5, issue 29",
             "on seeds 1 and 2). Do not edit by hand: the verdicts, what was tried and the bounds are in",
             "[`README.md`](README.md).", ""]
    for cond, (label, t_med, t_max) in CONDITIONS.items():
        by_layout = {layout: rows(f"{cond}_{layout}") for layout in layouts(cond)}
        if not any(by_layout.values()):
            continue
        worst = "" if math.isinf(t_max) else f", worst link ≤ {100 * t_max:g} %"
        lines += [f"## {label}", "", f"Targets: median ≤ {100 * t_med:g} %{worst}"
                  + (", of each link's own optimum, " if cond in OWN else
                     ", of the optimum each link's seeker can see (r*_seen, over the last third of the run), "
                     if cond in SEEN else ", ")
                  + "connected. Verdict: " + verdict(cond, by_layout), "",
                  "| measure | " + " | ".join(f"{lay} ({len(rs)} seeds)" for lay, rs in by_layout.items()) + " |",
                  "|---|" + "---|" * len(by_layout)]
        for key in COLUMNS:
            cells = [fmt(key, [value(r, key) for r in rs]) for rs in by_layout.values()]
            lines.append(f"| {key} | " + " | ".join(cells) + " |")
        lines.append("")
        for layout, rs in by_layout.items():
            for key in ("estimate_error_median", "estimate_error_max", "links_died"):
                lines.append(f"* {layout}, {key} per seed ({', '.join(r['seed'] for r in rs)}): "
                             f"{per_seed(key, [value(r, key) for r in rs])}")
        fig = figure(cond)
        if fig is not None:
            lines += ["", f"![{cond}](figures/{fig.name})"]
        lines.append("")
    (HERE / "targets.md").write_text("\n".join(lines) + kept_sections())
    print(f"wrote {HERE / 'targets.md'}")


#: sections of targets.md that other scripts write (between their markers): kept by report()
KEPT = (("<!-- issue 29 dense:start -->", "<!-- issue 29 dense:end -->"),)


def kept_sections() -> str:
    """The sections of the current targets.md between the markers of :data:`KEPT`."""
    path = HERE / "targets.md"
    text = path.read_text() if path.exists() else ""
    out = ""
    for start, end in KEPT:
        a, b = text.find(start), text.find(end)
        if a >= 0 and b > a:
            out += "\n" + text[a:b + len(end)] + "\n"
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("conditions", nargs="*", help=f"some of {', '.join(CONDITIONS)} (default: all)")
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--seeds", type=int, default=None, help="seeds per sweep (default: the toml's, 5)")
    a = ap.parse_args(argv)
    conds = a.conditions or list(CONDITIONS)
    bad = [c for c in conds if c not in CONDITIONS]
    if bad:
        ap.error(f"unknown condition(s) {bad}; known: {list(CONDITIONS)}")
    if not a.report_only:
        run_sweeps([f"{c}_{layout}" for c in conds for layout in layouts(c)], a.seeds)
    report()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
