"""Reproduce the simulation of Section IV of the paper, in four readings (SPEC 2.1, 2.2).

    python experiments/paper/run.py            # everything: ~10 runs of 30 s simulated
    python experiments/paper/run.py --jobs 1   # one run at a time

Runs every configuration below with ``cosim run CONFIG --out experiments/paper/out/<name>
--quiet`` (reading (d) with seeds 1..5), checks that each run resolved to the reading it
claims to be, collects the ``summary.json`` files into ``experiments/paper/results.md``
(reading (d): mean and 95 % confidence interval over the seeds) and copies small figures
to ``experiments/paper/figures/<name>_estimates.png`` and ``<name>_formation.png``.

The readings:

* (a) ``a_printed_gains``: printed gains, J in [0, 1] (channel.j_scale = 1), J source ``model``;
* (b) ``b_percent``: J in percent (j_scale = 100), ``model``: the tool's default, ``cosim run``;
* (c) ``c_oracle``: J from the formula at the true spacing, j_scale = 100;
* (d) ``d_packets``: J estimated from received packets (Remark 2), j_scale = 100, 1 kHz beacons.

Supplementary (Remark 1, latencies "can be tolerated"): reading (b) with the WirelessHART
two-hop delay preset (10 ms + uniform jitter up to 50 ms) and the 802.11 ad hoc preset
(10 ms + uniform jitter up to 13 ms).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import shutil
import subprocess
import sys
import tomllib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
OUT = HERE / "out"
FIGS = HERE / "figures"
RESULTS = HERE / "results.md"
SEEDS_D = (1, 2, 3, 4, 5)
PNG_LIMIT = 150 * 1024  #: bytes; larger figures are re-saved at PNG_DPI
PNG_DPI = 80


@dataclass(frozen=True)
class Reading:
    name: str  #: also the config file stem and the output folder
    label: str
    expect: dict[str, Any]  #: "section.key" -> value the resolved config must hold
    seeds: tuple[int, ...] = (1,)
    sets: tuple[str, ...] = ()
    config: str = ""  #: config file stem, default name
    supplementary: bool = False

    @property
    def config_path(self) -> Path:
        return HERE / f"{self.config or self.name}.toml"

    def out_dir(self, seed: int) -> Path:
        return OUT / (self.name if len(self.seeds) == 1 else f"{self.name}_s{seed}")


_COMMON = {"sim.duration": 30.0, "scenario.name": "paper", "neighbours.rule": "range",
           "esc.k": 55.0, "esc.a": 0.5, "esc.omega0": 400.0, "control.mu": 50.0}

#: the paper's extremum seeker (eq. 11): checked only where the tool has these keys
_IF_PRESENT = {"esc.variant": "classic", "esc.phase": 0.0, "esc.phase_auto": False,
               "esc.freq_spread": 0.0, "esc.track": 0.0}

READINGS: list[Reading] = [
    Reading("a_printed_gains", "(a) printed gains, model",
            {**_COMMON, "channel.j_scale": 1.0, "esc.j_source": "model"}),
    Reading("b_percent", "(b) J x 100, model (default)",
            {**_COMMON, "channel.j_scale": 100.0, "esc.j_source": "model"}),
    Reading("c_oracle", "(c) J x 100, oracle",
            {**_COMMON, "channel.j_scale": 100.0, "esc.j_source": "oracle"}),
    Reading("d_packets", "(d) J x 100, packets, 1 kHz",
            {**_COMMON, "channel.j_scale": 100.0, "esc.j_source": "packets", "radio.beacon_hz": 1000.0},
            seeds=SEEDS_D),
    Reading("b_wirelesshart", "(b) + WirelessHART delays", config="b_percent",
            sets=('radio.preset="wirelesshart"',), supplementary=True,
            expect={**_COMMON, "channel.j_scale": 100.0, "esc.j_source": "model",
                    "radio.latency_ms": 10.0, "radio.jitter_ms": 50.0}),
    Reading("b_wifi_adhoc", "(b) + 802.11 ad hoc delays", config="b_percent",
            sets=('radio.preset="wifi-adhoc"',), supplementary=True,
            expect={**_COMMON, "channel.j_scale": 100.0, "esc.j_source": "model",
                    "radio.latency_ms": 10.0, "radio.jitter_ms": 13.0}),
]


# ---------------------------------------------------------------- running


def command(r: Reading, seed: int) -> list[str]:
    cmd = [sys.executable, "-m", "cosim", "run", str(r.config_path), "--out", str(r.out_dir(seed)), "--quiet"]
    if len(r.seeds) > 1 or seed != 1:
        cmd += ["--seed", str(seed)]
    for s in r.sets:
        cmd += ["--set", s]
    return cmd


def display(cmd: list[str]) -> str:
    """The command as one would type it from the repository root."""
    root = HERE.parent.parent
    words = ["cosim", *cmd[3:]]
    return " ".join(shlex.quote(os.path.relpath(w, root) if w.startswith(str(root)) else w) for w in words)


def run_one(r: Reading, seed: int) -> dict[str, Any]:
    out = r.out_dir(seed)
    if out.exists():
        shutil.rmtree(out)
    cmd = command(r, seed)
    print("$", display(cmd), flush=True)
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"{r.name} seed {seed}: cosim run exited {p.returncode}\n{p.stdout}\n{p.stderr}")
    check_config(r, seed, out / "config.toml")
    s = json.loads((out / "summary.json").read_text())
    s.update(extras(out / "timeseries.npz", s["r_star"]))
    return s


def check_config(r: Reading, seed: int, path: Path) -> None:
    """Fail loudly if the run did not resolve to the reading it stands for (defaults may move)."""
    cfg = tomllib.loads(path.read_text())
    want = {**r.expect, "run.seed": seed}
    for key, value in [*want.items(), *_IF_PRESENT.items()]:
        sec, k = key.split(".")
        if key in _IF_PRESENT and k not in cfg.get(sec, {}):
            continue  # a key this version of the tool does not have
        got = cfg[sec][k]
        ok = math.isclose(got, value) if isinstance(value, float) else got == value
        if not ok:
            raise SystemExit(f"{r.name} seed {seed}: {key} resolved to {got!r}, expected {value!r} ({path})")


def extras(ts_path: Path, r_star: float) -> dict[str, Any]:
    """Measures read from the time series that summary.json does not hold."""
    with np.load(ts_path) as z:
        t, ks, li, lj, rh, sp, pos = (z[k] for k in ("t", "link_sample", "link_i", "link_j", "r_hat", "spacing",
                                                      "positions"))
    last = len(t) - 1
    k10 = int(np.argmin(np.abs(t - 10.0)))
    out: dict[str, Any] = {}
    m10 = ks == k10
    out["estimate_error_median_t10"] = float(np.median(np.abs(rh[m10] - r_star) / r_star)) if m10.any() else None
    # links (ordered pairs alive at t = 10 s) whose estimate is within 2 % of r*: the median alone
    # says half of them are
    out["within_2pct_t10"] = int(np.sum(np.abs(rh[m10] - r_star) / r_star <= 0.02))
    out["links_t10"] = int(m10.sum())
    fin = ks == last
    out["r_hat_final_min"] = float(rh[fin].min()) if fin.any() else None
    out["r_hat_final_median"] = float(np.median(rh[fin])) if fin.any() else None
    out["r_hat_final_max"] = float(rh[fin].max()) if fin.any() else None
    # fraction of final links whose true spacing is within 5 % of r*
    out["spacing_within_5pct"] = float(np.mean(np.abs(sp[fin] - r_star) / r_star <= 0.05)) if fin.any() else None
    # fastest mean rate of an estimate: |r_hat(end) - r_hat(birth)| / age, over links alive at the end
    key = li * 1000 + lj
    rates = []
    for kk in np.unique(key[fin]):
        m = key == kk
        s_idx = ks[m]
        age = t[s_idx[-1]] - t[s_idx[0]]
        if age >= 1.0:
            rates.append(abs(rh[m][-1] - rh[m][0]) / age)
    out["r_hat_rate_max"] = float(max(rates)) if rates else None
    # does the group hold station, or travel? (non-reciprocal r_hat_ij != r_hat_ji push it along)
    out["centroid_displacement"] = float(np.linalg.norm(pos[last].mean(axis=0) - pos[0].mean(axis=0)))
    out["path_length_max"] = float(np.linalg.norm(np.diff(pos, axis=0), axis=2).sum(axis=0).max())
    return out


# ---------------------------------------------------------------- statistics


T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262}


def mean_ci(values: list[float]) -> tuple[float, float]:
    """Mean and half-width of the two-sided 95 % Student-t interval (nan for one value)."""
    x = np.asarray(values, dtype=float)
    n = x.size
    m = float(x.mean())
    if n < 2:
        return m, math.nan
    try:
        from scipy.stats import t as student_t

        q = float(student_t.ppf(0.975, n - 1))
    except ImportError:  # pragma: no cover
        q = T975.get(n - 1, 1.96)
    return m, q * float(x.std(ddof=1)) / math.sqrt(n)


# ---------------------------------------------------------------- report


@dataclass
class Row:
    key: str
    label: str
    fmt: str = "{:.3g}"
    get: Any = field(default=None)

    def value(self, s: dict[str, Any]) -> Any:
        return self.get(s) if self.get else s.get(self.key)


ROWS = [
    Row("convergence_time_s", "convergence time (s) [median error stays < 2 %]", "{:.2f}"),
    Row("estimate_error_median_t10", "estimate error median at t = 10 s", "{:.3g}"),
    Row("within_2pct_t10", "estimates within 2 % of r* at t = 10 s", "{:.0f}"),
    Row("links_t10", "links (ordered pairs) at t = 10 s", "{:.0f}"),
    Row("estimate_error_median", "estimate error median at t = 30 s", "{:.3g}"),
    Row("estimate_error_max", "estimate error max at t = 30 s", "{:.3g}"),
    Row("r_hat_final_min", "r_hat at t = 30 s: min (m)", "{:.2f}"),
    Row("r_hat_final_median", "r_hat at t = 30 s: median (m)", "{:.2f}"),
    Row("r_hat_final_max", "r_hat at t = 30 s: max (m)", "{:.2f}"),
    Row("r_hat_rate_max", "fastest mean drift of an r_hat (m/s)", "{:.3g}"),
    Row("spacing_min", "spacing min at t = 30 s (m)", "{:.1f}"),
    Row("spacing_median", "spacing median at t = 30 s (m)", "{:.1f}"),
    Row("spacing_max", "spacing max at t = 30 s (m)", "{:.1f}"),
    Row("spacing_error_median", "spacing error median \\|r - r*\\|/r*", "{:.3g}"),
    Row("spacing_within_5pct", "links with spacing within 5 % of r*", "{:.2f}"),
    Row("links_final", "links (ordered pairs) at t = 30 s", "{:.0f}"),
    Row("hull_area_initial", "hull area at t = 0 (m²)", "{:.0f}"),
    Row("hull_area_final", "hull area at t = 30 s (m²)", "{:.0f}"),
    Row("connected_throughout", "connected throughout", "{}"),
    Row("lambda2_min", "λ2 min (after the first beacons)", "{:.3g}", lambda s: _zero(s["lambda2_min"])),
    Row("connected_final", "connected at t = 30 s", "{}",
        lambda s: None if s["lambda2_final"] is None else bool(s["lambda2_final"] > 1e-9)),
    Row("centroid_displacement", "centroid displacement over 30 s (m)", "{:.1f}"),
    Row("path_length_max", "longest path travelled by an agent (m)", "{:.0f}"),
    Row("outage_estimate_error", "outage estimate error (mean \\|P̂ - P\\|)", "{:.3g}"),
    Row("loss", "packets lost / sent", "{:.3f}", lambda s: s["packets"]["lost"] / s["packets"]["sent"]),
    Row("wall_time_s", "wall time (s)", "{:.1f}"),
]


def _zero(v: float | None) -> float | None:
    """Round-off of an eigenvalue of a disconnected graph (|v| < 1e-9) shown as 0."""
    return 0.0 if v is not None and abs(v) < 1e-9 else v


def fmt_one(row: Row, v: Any) -> str:
    if v is None:
        return "never" if row.key == "convergence_time_s" else "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return row.fmt.format(v)


def fmt_many(row: Row, vals: list[Any]) -> str:
    if all(isinstance(v, bool) for v in vals):
        return f"{sum(vals)}/{len(vals)} yes"
    num = [v for v in vals if v is not None]
    never = len(vals) - len(num)
    if not num:
        return fmt_one(row, None) + f" ({never}/{len(vals)})"
    m, h = mean_ci(num)
    txt = row.fmt.format(m) if math.isnan(h) else f"{row.fmt.format(m)} ± {row.fmt.format(h)}"
    if never:
        txt += f" ({fmt_one(row, None)} in {never}/{len(vals)})"
    return txt


def write_results(results: dict[str, dict[int, dict[str, Any]]]) -> None:
    r_star = next(iter(next(iter(results.values())).values()))["r_star"]
    lines = [
        "# Results: the paper's simulation (Section IV) in four readings",
        "",
        "Generated by `python experiments/paper/run.py` from the `summary.json` (and `timeseries.npz`)",
        "of each run in `experiments/paper/out/`. Do not edit by hand.",
        f"r* = {r_star:.4f} m (argmax of J, r_min = 50, r_x = 150). Horizon 30 s, dt = 1 ms, paper's ten agents,",
        "range rule r ≤ 150 m. Reading (d): mean ± half-width of the 95 % Student-t interval over seeds "
        f"{', '.join(map(str, SEEDS_D))}; the other readings: seed 1.",
        "Wall times are with the runs sharing the machine's cores, not a benchmark.",
        "",
    ]
    main = [r for r in READINGS if not r.supplementary]
    supp = [r for r in READINGS if r.supplementary]
    for title, group in (("Main readings", main), ("Supplementary: Remark 1 delays on reading (b)", supp)):
        lines += [f"## {title}", "", "| measure | " + " | ".join(r.label for r in group) + " |",
                  "|---|" + "---|" * len(group)]
        for row in ROWS:
            cells = []
            for r in group:
                runs = results[r.name]
                vals = [row.value(runs[s]) for s in r.seeds]
                cells.append(fmt_one(row, vals[0]) if len(vals) == 1 else fmt_many(row, vals))
            lines.append(f"| {row.label} | " + " | ".join(cells) + " |")
        lines.append("")
    # per-seed detail of (d)
    d = next(r for r in READINGS if len(r.seeds) > 1)
    lines += [f"## Reading {d.label}: every seed", "",
              "| measure | " + " | ".join(f"seed {s}" for s in d.seeds) + " | mean ± 95 % CI |",
              "|---|" + "---|" * (len(d.seeds) + 1)]
    for row in ROWS:
        vals = [row.value(results[d.name][s]) for s in d.seeds]
        lines.append(f"| {row.label} | " + " | ".join(fmt_one(row, v) for v in vals)
                     + f" | {fmt_many(row, vals)} |")
    lines += ["", "## Commands", "", "```"]
    for r in READINGS:
        for s in r.seeds:
            lines.append(display(command(r, s)))
    lines += ["```", ""]
    RESULTS.write_text("\n".join(lines))
    print(f"wrote {RESULTS.relative_to(HERE.parent.parent)}")


def copy_figures() -> None:
    FIGS.mkdir(exist_ok=True)
    for r in READINGS:
        if r.supplementary:  # they look like (b)'s; the runs keep them in out/<name>/figures
            continue
        src_dir = r.out_dir(r.seeds[0]) / "figures"
        for what in ("estimates", "formation"):
            src, dst = src_dir / f"{what}.png", FIGS / f"{r.name}_{what}.png"
            if src.stat().st_size <= PNG_LIMIT:
                shutil.copyfile(src, dst)
            else:
                shrink(src, dst)
            print(f"  {dst.relative_to(HERE.parent.parent)}: {dst.stat().st_size // 1024} KB")


def shrink(src: Path, dst: Path, src_dpi: float = 110.0) -> None:
    """Re-save a PNG at PNG_DPI (the run draws at 110 dpi)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    img = plt.imread(src)
    h, w = img.shape[:2]
    fig = plt.figure(figsize=(w / src_dpi, h / src_dpi))
    ax = fig.add_axes((0, 0, 1, 1))
    ax.imshow(img, interpolation="antialiased")
    ax.axis("off")
    fig.savefig(dst, dpi=PNG_DPI)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="runs at a time")
    p.add_argument("--report-only", action="store_true", help="do not run; rebuild results.md and figures from out/")
    args = p.parse_args(argv)
    jobs = [(r, s) for r in READINGS for s in r.seeds]
    results: dict[str, dict[int, dict[str, Any]]] = {r.name: {} for r in READINGS}
    if args.report_only:
        for r, s in jobs:
            check_config(r, s, r.out_dir(s) / "config.toml")
            summ = json.loads((r.out_dir(s) / "summary.json").read_text())
            summ.update(extras(r.out_dir(s) / "timeseries.npz", summ["r_star"]))
            results[r.name][s] = summ
    else:
        OUT.mkdir(exist_ok=True)
        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as ex:
            futs = {(r.name, s): ex.submit(run_one, r, s) for r, s in jobs}
            for (name, s), f in futs.items():
                results[name][s] = f.result()
    write_results(results)
    copy_figures()
    b = results["b_percent"][1]["convergence_time_s"]
    a = results["a_printed_gains"][1]["convergence_time_s"]
    print(f"check: (b) convergence time {b} s ({'within' if b is not None and b <= 10 else 'NOT within'} 10 s); "
          f"(a) convergence time {a} ({'does not converge in 10 s' if a is None or a > 10 else 'CONVERGES within 10 s'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
