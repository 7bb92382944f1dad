"""Extremum seeking on J measured at the true spacing (issue 7): the comparison.

    python experiments/measured_esc/run.py               # every sweep below, 2 runs at a time
    python experiments/measured_esc/run.py --jobs 1
    python experiments/measured_esc/run.py --only packets_chain --only range
    python experiments/measured_esc/run.py --report-only  # results.md and figures from out/
    python experiments/measured_esc/run.py --report-only --rerun-bias  # and redo the bias study

Every ``*.toml`` named in :data:`CONFIGS` is an ordinary ``cosim sweep`` configuration
(a ``[sweep]`` table with its seeds and one grid axis); this script runs them all through
one pool of worker processes (``cosim.sweep.run_plan`` with a shared executor), into
``out/<name>/`` exactly as ``cosim sweep experiments/measured_esc/<name>.toml --out
experiments/measured_esc/out/<name>`` would (same run folders, so either resumes the
other), writes each sweep's ``results.csv`` and ``aggregate.csv``, then ``results.md``
(mean and 95 % Student-t half-width over seeds of every point) and ``figures/*.png``.

Besides the summary's measures, the report computes from each run's time series the
*dither-free* errors: per link alive at the end, the mean of r_hat and of the true
spacing over the last :data:`TAIL_S` seconds (several dither periods), then the median and
max over links of |mean - r*| / r*. The summary's ``spacing_error_median`` is taken at
the last sample, so it contains the dither itself (a_eff ~ 1.5-1.8 m, up to ~2.6 % of r*).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import multiprocessing
import sys
import threading
import time
import tomllib
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from cosim import sweep as SW
from cosim.outputs.io import write_json, write_text
from cosim.sim import metrics

HERE = Path(__file__).resolve().parent
OUT = HERE / "out"
FIGS = HERE / "figures"
RESULTS = HERE / "results.md"
TAIL_S = 2.0  #: window of the dither-free means, s (>= 3 periods of the slowest dither, 7 rad/s)
PNG_LIMIT = 150 * 1024

#: (config stem, group label); submitted in this order
CONFIGS: list[tuple[str, str]] = [
    ("packets_chain", "packets, chain"),
    ("packets_gabriel", "packets, gabriel"),
    ("oracle_chain", "oracle, chain"),
    ("oracle_gabriel", "oracle, gabriel"),
    ("range", "range rule (infeasible)"),
    ("oracle_chain_variant", "oracle, chain"),
    ("oracle_chain_phase", "oracle, chain"),
    ("oracle_chain_spread", "oracle, chain"),
    ("oracle_chain_track", "oracle, chain"),
    ("oracle_gabriel_variant", "oracle, gabriel"),
    ("oracle_gabriel_phase", "oracle, gabriel"),
    ("oracle_gabriel_spread", "oracle, gabriel"),
    ("oracle_gabriel_track", "oracle, gabriel"),
    ("packets_chain_phase", "packets, chain"),
    ("packets_chain_spread", "packets, chain"),
    ("packets_chain_track", "packets, chain"),
    ("packets_chain_variant", "packets, chain"),
    ("packets_chain_estimator", "packets, chain"),
    ("packets_gabriel_fast", "packets, gabriel"),
    ("packets_chain_fast", "packets, chain"),
    ("packets_gabriel_a3", "packets, gabriel"),
    ("packets_chain_a3", "packets, chain"),
    ("packets_gabriel_a3s", "packets, gabriel"),
    ("oracle_decay", "candidates for oracle"),
    ("oracle_chain_decay", "candidates for oracle"),
    ("oracle_chain_small", "candidates for oracle"),
    ("oracle_gabriel_small", "candidates for oracle"),
]

#: columns of the table: (measure, header, scale, format)
COLUMNS = [
    ("estimate_error_median", "est. err. median %", 100.0, "{:.2f}"),
    ("estimate_error_max", "est. err. max %", 100.0, "{:.1f}"),
    ("spacing_error_median", "spacing err. median % (last sample)", 100.0, "{:.2f}"),
    ("tail_spacing_error_median", "spacing err. median % (2 s mean)", 100.0, "{:.2f}"),
    ("tail_estimate_error_max", "est. err. max % (2 s mean)", 100.0, "{:.1f}"),
    ("convergence_time_s", "convergence s", 1.0, "{:.1f}"),
]


def load_plan(name: str) -> SW.SweepPlan:
    path = HERE / f"{name}.toml"
    with path.open("rb") as f:
        table = tomllib.load(f)
    sw = SW.check_sweep_table(table.get("sweep"))
    return SW.make_plan(table, SW.axes_from_table(sw), int(sw.get("seeds", 5)), OUT / name)


# ---------------------------------------------------------------- running


def run_all(names: list[str], jobs: int) -> None:
    plans = [(n, load_plan(n)) for n in names]
    total = sum(len(p.runs) for _, p in plans)
    todo = sum(not SW.is_complete(p.run_dir(s)) for _, p in plans for s in p.runs)
    print(f"{len(plans)} sweeps, {total} runs, {todo} to do, {jobs} at a time", flush=True)
    lock = threading.Lock()
    done = [0]
    t0 = time.perf_counter()

    def report(name: str):
        def on(o: SW.Outcome) -> None:
            with lock:
                done[0] += 1
                print(f"[{done[0]}/{todo} {time.perf_counter() - t0:7.0f} s] {name}/{o.name}: "
                      f"{o.status} ({o.wall_s:.0f} s)", flush=True)
        return on

    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as ex:
        threads = []
        for name, plan in plans:  # each thread submits its whole plan at once: FIFO order kept
            plan.out.mkdir(parents=True, exist_ok=True)
            write_json(plan.out / "sweep.json", SW.plan_json(plan, [], str(HERE / f"{name}.toml"), []))
            th = threading.Thread(target=SW.run_plan, args=(plan,),
                                  kwargs=dict(executor=ex, on_outcome=report(name)), daemon=True)
            th.start()
            threads.append(th)
            time.sleep(0.2)
        for th in threads:
            th.join()
    for _name, plan in plans:
        write_csvs(plan)


def write_csvs(plan: SW.SweepPlan) -> None:
    rows = SW.collect(plan)
    SW.write_results(plan.out / "results.csv", rows, [a.key for a in plan.axes])
    SW.write_aggregate(plan.out / "aggregate.csv", SW.read_results(plan.out / "results.csv"))


# ---------------------------------------------------------------- measures


def tail_measures(ts: dict[str, np.ndarray], r_star: float, tail_s: float = TAIL_S) -> dict[str, float]:
    """Dither-free errors: per link alive at the end, the means of r_hat and of the
    true spacing over the last ``tail_s`` s; median and max over links of |mean - r*| / r*."""
    rh, sp = metrics.tail_means(ts, tail_s)
    eh, es = np.abs(rh - r_star) / r_star, np.abs(sp - r_star) / r_star
    if not eh.size:
        return {}
    return {"tail_estimate_error_median": float(np.median(eh)), "tail_estimate_error_max": float(np.max(eh)),
            "tail_spacing_error_median": float(np.median(es)), "tail_spacing_error_max": float(np.max(es))}


def drift_measures(ts: dict[str, np.ndarray], window_s: float = 10.0) -> dict[str, float]:
    """How much the estimates still move at the end: per link alive over the whole of
    the last ``window_s`` s, |r_hat(end) - r_hat(end - window)|; median and max (m), and
    the range of all estimates at the end (m)."""
    t = ts["t"]
    s = ts["link_sample"]
    last = len(t) - 1
    k0 = int(np.searchsorted(t, t[-1] - window_s))
    n = ts["positions"].shape[1]
    key = ts["link_i"] * n + ts["link_j"]
    a = dict(zip(key[s == k0].tolist(), ts["r_hat"][s == k0].tolist(), strict=True))
    b = dict(zip(key[s == last].tolist(), ts["r_hat"][s == last].tolist(), strict=True))
    d = [abs(b[k] - a[k]) for k in b if k in a]
    rh = ts["r_hat"][s == last]
    out = {"rhat_min_final": float(rh.min()), "rhat_max_final": float(rh.max())}
    if d:
        out.update(rhat_drift_10s_median=float(np.median(d)), rhat_drift_10s_max=float(np.max(d)))
    return out


def run_rows(name: str) -> list[dict[str, Any]]:
    """results.csv of one sweep, each row with the tail measures added (cached in the run folder)."""
    from cosim.outputs.run_folder import load_timeseries

    path = OUT / name / "results.csv"
    if not path.exists():
        return []
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        d = OUT / name / "runs" / r["run"]
        cache = d / "tail.json"
        if r.get("status") != "ok":
            continue
        if cache.exists():
            extra = json.loads(cache.read_text())
        else:
            ts = load_timeseries(d / "timeseries.npz")
            extra = {**tail_measures(ts, float(r["r_star"])), **drift_measures(ts)}
            write_json(cache, extra)
        r.update({k: repr(v) for k, v in extra.items()})
    return rows


def _num(x: str | None) -> float | None:
    if x is None or x == "":
        return None
    try:
        v = float(x)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def point_stats(rows: list[dict[str, Any]], axes: list[str]) -> list[dict[str, Any]]:
    groups: dict[tuple[str, ...], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(r[a] for a in axes), []).append(r)
    out = []
    for pt, rs in groups.items():
        ok = [r for r in rs if r.get("status") == "ok"]
        st: dict[str, Any] = {"point": ", ".join(f"{a}={v}" for a, v in zip(axes, pt, strict=True)),
                              "runs": len(rs), "ok": len(ok), "seeds": [int(r["seed"]) for r in ok]}
        for m, *_ in [*COLUMNS, ("tail_estimate_error_median", "", 1, ""), ("tail_spacing_error_max", "", 1, ""), ("rhat_drift_10s_max", "", 1, ""), ("spacing_median", "", 1, "")]:
            vals = [v for v in (_num(r.get(m)) for r in ok) if v is not None]
            st[m] = (SW.t_ci95(vals) if vals else (None, None), len(vals), vals)
        out.append(st)
    return out


def fmt(stat: tuple[tuple[float | None, float | None], int, list[float]], scale: float, f: str, n_ok: int) -> str:
    (mean, half), n, _ = stat
    if mean is None:
        return f"never (0/{n_ok})" if n_ok else "-"
    s = f.format(mean * scale)
    if half is not None:
        s += " ± " + f.format(half * scale)
    if n < n_ok:
        s += f" ({n}/{n_ok})"
    return s


# ---------------------------------------------------------------- report


def label_of(name: str, point: str) -> str:
    base = {"packets_chain": "default", "packets_gabriel": "default", "oracle_chain": "default",
            "oracle_gabriel": "default", "packets_chain_fast": "fast: k 55, k_decay 1 s",
            "packets_gabriel_fast": "fast: k 55, k_decay 1 s", "oracle_decay": "k_decay 10 s",
            "packets_gabriel_a3": "a 3 m", "packets_chain_a3": "a 3 m",
            "packets_gabriel_a3s": "a 3 m, settled decay clock",
            "oracle_chain_decay": "chain, k_decay 10 s", "oracle_chain_small": "chain, a 1 m, k 220",
            "oracle_gabriel_small": "gabriel, a 1 m, k 220"}.get(name, "")
    p = point.replace("esc.tuning=measured", "").replace("radio.preset=none", "")
    p = p.replace("radio.preset=wifi-adhoc", "wifi-adhoc")
    return ", ".join(x for x in (base, p.strip(", ")) if x) or point


def write_report() -> dict[str, list[dict[str, Any]]]:
    groups: dict[str, list[tuple[str, dict[str, Any]]]] = {}
    allstats: dict[str, list[dict[str, Any]]] = {}
    for name, group in CONFIGS:
        rows = run_rows(name)
        if not rows:
            continue
        axes = list(rows[0].keys())[1:list(rows[0].keys()).index("seed")]
        stats = point_stats(rows, axes)
        allstats[name] = stats
        for st in stats:
            groups.setdefault(group, []).append((name, st))
    lines = ["# Measured ESC: results", "",
             "Generated by `python experiments/measured_esc/run.py` from `out/*/results.csv` and the runs'",
             "time series. Mean ± half-width of the 95 % Student-t interval over the seeds (the seeds",
             "column); `(k/n)` when only k of the n runs have a value (convergence: the others never",
             "converged). Errors in % of r* = 68.11 m, links alive at t = 60 s. '2 s mean': the",
             "per-link mean over the last 2 s (the dither averaged out).", ""]
    for group, items in groups.items():
        lines += [f"## {group}", "", "| point | sweep | seeds | " + " | ".join(h for _, h, _, _ in COLUMNS) + " |",
                  "|---|---|---|" + "---|" * len(COLUMNS)]
        for name, st in items:
            cells = [fmt(st[m], sc, f, st["ok"]) for m, _, sc, f in COLUMNS]
            seeds = f"{st['ok']}" + ("" if st["ok"] == st["runs"] else f"/{st['runs']}")
            lines.append(f"| {label_of(name, st['point'])} | `{name}` | {seeds} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["## Per-seed values", "", "| sweep | point | measure | values |", "|---|---|---|---|"]
    for name, stats in allstats.items():
        for st in stats:
            for m in ("estimate_error_median", "estimate_error_max", "spacing_error_median"):
                vals = st[m][2]
                if len(vals) > 1:
                    lines.append(f"| `{name}` | {label_of(name, st['point'])} | {m} | "
                                 + ", ".join(f"{100 * v:.2f}" for v in vals) + " |")
    lines.append("")
    write_text(RESULTS, "\n".join(lines))
    return allstats


def save(fig: Any, path: Path) -> None:
    fig.savefig(path, dpi=80)
    if path.stat().st_size > PNG_LIMIT:
        fig.savefig(path, dpi=60)
    import matplotlib.pyplot as plt

    plt.close(fig)


def draw_figures(allstats: dict[str, list[dict[str, Any]]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cosim.outputs.run_folder import load_timeseries

    FIGS.mkdir(exist_ok=True)
    # 1. the comparison: estimate error median and max per point, per panel
    panels = [("oracle, chain", ["oracle_chain", "oracle_chain_phase", "oracle_chain_spread", "oracle_chain_track",
                                 "oracle_chain_variant", "oracle_chain_decay", "oracle_chain_small"]),
              ("oracle, gabriel", ["oracle_gabriel", "oracle_gabriel_phase", "oracle_gabriel_spread",
                                   "oracle_gabriel_track", "oracle_gabriel_variant", "oracle_decay",
                                   "oracle_gabriel_small"]),
              ("packets, chain", ["packets_chain", "packets_chain_a3", "packets_chain_fast", "packets_chain_phase",
                                  "packets_chain_spread", "packets_chain_track", "packets_chain_variant",
                                  "packets_chain_estimator"]),
              ("packets, gabriel", ["packets_gabriel", "packets_gabriel_a3", "packets_gabriel_fast"])]
    fig, axs = plt.subplots(1, 4, figsize=(17, 5.2))
    for ax, (title, names) in zip(axs, panels, strict=True):
        labels, med, medh, mx, mxh = [], [], [], [], []
        for n in names:
            for st in allstats.get(n, []):
                if "rule=range" in st["point"]:
                    continue  # the infeasible layout: its own figure
                labels.append(label_of(n, st["point"]).replace("default, ", "").replace("esc.", "")
                              .replace("estimator.kind=", "est. ").replace("fast: k 55, k_decay 1 s", "fast").replace("neighbours.rule=gabriel", "")
                              .replace("chain, ", "").replace("gabriel, ", "").strip(", "))
                for m, a, ah in (("estimate_error_median", med, medh), ("estimate_error_max", mx, mxh)):
                    (mean, half), _, _ = st[m]
                    a.append(100 * mean if mean is not None else np.nan)
                    ah.append(100 * half if half is not None else 0.0)
        y = np.arange(len(labels))
        ax.errorbar(med, y - 0.12, xerr=medh, fmt="o", ms=4, label="median over links")
        ax.errorbar(mx, y + 0.12, xerr=mxh, fmt="s", ms=4, label="worst link")
        ax.set_xscale("log")
        ax.set_yticks(y, labels, fontsize=7)
        ax.invert_yaxis()
        tgt = (1.0, None) if title.startswith("oracle") else (3.0, 10.0)
        ax.axvline(tgt[0], color="C0", lw=0.8, ls="--")
        if tgt[1]:
            ax.axvline(tgt[1], color="C1", lw=0.8, ls="--")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("|r_hat - r*| / r* at t = 60 s, %")
        ax.grid(True, which="both", axis="x", alpha=0.3)
    h, lab = axs[0].get_legend_handles_labels()
    fig.legend(h, lab, fontsize=8, loc="lower center", ncol=2)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    save(fig, FIGS / "comparison.png")

    # 2. estimates over time in representative runs (seed 1)
    reps = [("oracle_chain", "esc.tuning=measured", "oracle, chain"),
            ("oracle_gabriel", "esc.tuning=measured", "oracle, gabriel"),
            ("packets_chain", "radio.preset=none", "packets, chain"),
            ("packets_gabriel", "radio.preset=none", "packets, gabriel (default)"),
            ("packets_gabriel_a3", "radio.preset=none", "packets, gabriel (a = 3 m)"),
            ("packets_chain_spread", "esc.freq_spread=0.0", "packets, chain, no freq_spread")]
    fig, axs = plt.subplots(2, 3, figsize=(13, 6.5), sharex=True, sharey=True)
    for ax, (name, point, title) in zip(axs.ravel(), reps, strict=True):
        d = first_run(name, point, seed=1)
        if d is None:
            ax.set_title(title + " (missing)", fontsize=9)
            continue
        ts = load_timeseries(d / "timeseries.npz")
        plot_estimates(ax, ts)
        ax.set_title(title + " (seed 1)", fontsize=9)
    for ax in axs[1]:
        ax.set_xlabel("t, s")
    for ax in axs[:, 0]:
        ax.set_ylabel("r_hat, m")
    fig.tight_layout()
    save(fig, FIGS / "estimates.png")

    # 3. the range rule: estimates and spacings
    fig, axs = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
    for ax, src in zip(axs, ("oracle", "packets"), strict=True):
        d = first_run("range", f"esc.j_source={src}", seed=1)
        if d is None:
            continue
        ts = load_timeseries(d / "timeseries.npz")
        plot_estimates(ax, ts, spacing=True)
        ax.set_ylim(0, 160)
        ax.set_title(f"range rule (r <= 150 m), {src}: r_hat (colour), spacing (grey)", fontsize=9)
        ax.set_xlabel("t, s")
    axs[0].set_ylabel("m")
    fig.tight_layout()
    save(fig, FIGS / "range.png")


BIAS_A = (4.0, 7.0, 10.0, 13.0)  #: dither amplitudes of the single-link bias study, m


def bias_config(a: float) -> dict[str, dict[str, Any]]:
    """The setting of tests/cosim/test_esc_bias.py at dither amplitude ``a`` (m); the gain
    k = 0.6 (10 / a)^2 keeps the seeker's rate (~ k a a_eff) that of the test's a = 10 m."""
    from cosim import config

    return config.resolve({}, [
        'scenario.name="custom"', "scenario.positions=[[0.0, 0.0], [68.0, 0.0]]",
        'esc.j_source="oracle"', f"esc.a={a}", "esc.omega0=10.0", "esc.freq_spread=0.0",
        "esc.track=0.0", f"esc.k={0.6 * (10.0 / a) ** 2:g}", "sim.duration=12.0", "sim.sample_interval=0.01"])


def exact_average_zero(p: Any, a_eff: float) -> float:
    """r_bar - r* where <J(r_bar + a_eff sin x) sin x> = 0 (no truncation)."""
    from scipy.optimize import brentq

    from radios import channel as C

    x = np.linspace(0.0, 2.0 * math.pi, 4001)[:-1]
    s = np.sin(x)
    return brentq(lambda rb: float(np.mean(C.index(rb + a_eff * s, p) * s)),
                  p.r_star - 10.0, p.r_star + 10.0) - p.r_star


def bias_study(rerun: bool = False) -> list[dict[str, float]]:
    """The single-link offset (the setting of tests/cosim/test_esc_bias.py) at several
    dither amplitudes: two agents, oracle, no tracking, w = 10 rad/s, k = 0.6 (10/a)^2, 12 s.
    Cached in out/bias.json."""
    cache = OUT / "bias.json"
    if cache.exists() and not rerun:
        return json.loads(cache.read_text())
    from cosim.config import build
    from cosim.sim.kernel import Simulation
    from radios import channel as C

    rows = []
    for a in BIAS_A:
        cfg = bias_config(a)
        sim = Simulation(cfg)
        try:
            res = sim.run()
        finally:
            sim.close()
        ts, r_star = res.timeseries, res.summary["r_star"]
        t, sidx = ts["t"], ts["link_sample"]
        t0 = float(t[-1]) - 10 * 2 * math.pi / 10.0
        offs = []
        for i, j in ((0, 1), (1, 0)):
            m = (ts["link_i"] == i) & (ts["link_j"] == j)
            tt = t[sidx[m]]
            sel = tt > t0
            offs.append(float(ts["r_hat"][m][sel].mean()) - r_star)
            if i == 0:
                X = np.c_[np.ones(sel.sum()), np.sin(10.0 * tt[sel]), np.cos(10.0 * tt[sel])]
                c = np.linalg.lstsq(X, ts["spacing"][m][sel], rcond=None)[0]
        p = build.agent(cfg).channel
        a_eff = math.hypot(c[1], c[2])
        rows.append({"a": a, "a_eff": a_eff, "a_eff_pred": a * 50.0 / math.hypot(50.0, 10.0),
                     "rhat_offset": float(np.mean(offs)), "spacing_offset": float(c[0]) - r_star,
                     "formula": C.es_bias(p, a_eff), "exact": exact_average_zero(p, a_eff)})
        print(f"bias study a = {a}: {rows[-1]}", flush=True)
    OUT.mkdir(exist_ok=True)
    write_json(cache, rows)
    return rows


def bias_figure(rows: list[dict[str, float]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cosim.config import build
    from radios import channel as C

    p = build.agent(bias_config(10.0)).channel
    ae = np.linspace(0.5, 14.0, 60)
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    ax.plot(ae, [C.es_bias(p, x) for x in ae], "-", label="formula -J'''(r*) a_eff^2 / (8 J''(r*)) (SPEC 2.6)")
    ax.plot(ae, [exact_average_zero(p, x) for x in ae], "--",
            label="exact zero of <J(r + a_eff sin x) sin x>")
    ax.plot([r["a_eff"] for r in rows], [r["rhat_offset"] for r in rows], "o",
            label="simulated: mean r_hat - r* (both ends)")
    ax.set_xlabel("a_eff = amplitude of the true spacing's oscillation, m")
    ax.set_ylabel("offset from r*, m")
    ax.set_title("two agents, oracle, no tracking, w = 10 rad/s: steady-state offset", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save(fig, FIGS / "bias.png")


def first_run(name: str, point: str, seed: int) -> Path | None:
    runs = OUT / name / "runs"
    if not runs.exists():
        return None
    key = point.replace(".", ".")
    for d in sorted(runs.iterdir()):
        if d.name.startswith(SW._UNSAFE.sub("_", key) + f"__seed={seed}__") and SW.is_complete(d):
            return d
    return None


def plot_estimates(ax: Any, ts: dict[str, np.ndarray], spacing: bool = False) -> None:
    t, s = ts["t"], ts["link_sample"]
    n = ts["positions"].shape[1]
    key = ts["link_i"] * n + ts["link_j"]
    for q, kk in enumerate(np.unique(key)):
        m = key == kk
        if spacing:
            ax.plot(t[s[m]], ts["spacing"][m], ",", color="0.6", alpha=0.5)
        ax.plot(t[s[m]], ts["r_hat"][m], ",", color=f"C{q % 10}")
    ax.axhline(68.11, color="k", lw=0.6)
    ax.set_ylim(20, 160)
    ax.grid(alpha=0.3)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", action="append", default=[], help="a config stem (repeatable)")
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--rerun-bias", action="store_true", help="redo the single-link bias study (4 short runs)")
    a = ap.parse_args(argv)
    names = a.only or [n for n, _ in CONFIGS]
    for n in names:
        if not (HERE / f"{n}.toml").exists():
            print(f"no such config: {n}.toml", file=sys.stderr)
            return 2
    if not a.report_only:
        run_all(names, a.jobs)
    else:
        for n in names:
            if (OUT / n).exists():
                write_csvs(load_plan(n))
    stats = write_report()
    draw_figures(stats)
    rows = bias_study(rerun=a.rerun_bias)
    bias_figure(rows)
    with RESULTS.open("a") as f:
        f.write("## Single link, large dither (the setting of tests/cosim/test_esc_bias.py)\n\n"
                "Two agents, oracle, no tracking, w = 10 rad/s, k = 0.6 (10/a)^2, 12 s; means over the last 10 dither "
                "periods. Formula: -J'''(r*) a_eff^2 / (8 J''(r*)) at the measured a_eff.\n\n"
                "| a, m | a_eff measured, m | a mu/sqrt(mu^2+w^2), m | mean r_hat - r*, m | mean spacing - r*, m "
                "| formula, m | exact average, m | simulated / formula |\n|---|---|---|---|---|---|---|---|\n")
        for r in rows:
            f.write(f"| {r['a']:g} | {r['a_eff']:.3f} | {r['a_eff_pred']:.3f} | {r['rhat_offset']:.4f} | "
                    f"{r['spacing_offset']:.4f} | {r['formula']:.4f} | {r['exact']:.4f} | "
                    f"{r['rhat_offset'] / r['formula']:.3f} |\n")
        f.write("\n")
    print(f"wrote {RESULTS.relative_to(HERE.parent.parent)} and {FIGS.relative_to(HERE.parent.parent)}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
