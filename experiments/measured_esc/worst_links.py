"""Which links are the worst under shadowing, and why (issue 29, the Gabriel rows).

For each run of the sweeps named (``radio.shadowing.seen = true``), per link alive at the end,
over the samples of the last third (those ``r_star_seen`` is computed at): the link's seen
error (the median of ``|r_hat - r*_seen| / r*_seen``, as ``estimate_error_seen_max``), its
last birth, how often it was born again in the last third, how fast its target moves, and,
from the run's own field (:mod:`cosim.sim.shadow_target`, the same curves), the J it loses at
``r_hat`` and the nearest maximum uphill from ``r_hat`` (where a local seeker stops)::

    python experiments/measured_esc/worst_links.py experiments/measured_esc/out/targets/shadowing4_gabriel \\
        experiments/measured_esc/out/targets/shadowing8_gabriel experiments/measured_esc/out/targets/shadowing8_chain

With ``--diagnose``, for any row (J from packets or at the true spacing, shadowed or not), each
run's three worst links (:func:`diagnose`): young (born within 5 s of the end), pinned (r_hat at
its spacing while J's slope there says move) or held (r_hat away from a spacing the law does not
reach), with their age, births, J's slope at the spacing and the nearest witness's margin to the
Gabriel circle. With ``--sought``, the figures of a ``neighbours.seek_age`` sweep over the links
sought, the links alive but not sought, and the worst link over every link alive
(:func:`sought_table`)::

    python experiments/measured_esc/worst_links.py --diagnose experiments/measured_esc/out/targets/doppler1_gabriel
    python experiments/measured_esc/worst_links.py --sought experiments/measured_esc/out/seek_age/doppler1_gabriel
"""

from __future__ import annotations

import glob
import importlib
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from cosim.config import build
from cosim.sim import metrics
from cosim.sim import shadow_target as st
from radios import ShadowField, channel

resolve = importlib.import_module("cosim.config.resolve")  # the module, not the package's function
LATE_S = 40.0  #: a link last born after this (s, the last third of 60 s) has part of it to converge


def links(d: dict[str, Any], every: bool = False) -> list[dict[str, Any]]:
    """Per ordered link alive and sought (with ``every``, sought or not) with a target at the last
    sample, as ``estimate_error_seen_max`` counts them: its seen error and its life."""
    t, s = d["t"], d["link_sample"]
    n, last = d["positions"].shape[1], len(t) - 1
    k0 = int(np.searchsorted(t, t[last] * 2 / 3))
    key = d["link_i"].astype(np.int64) * n + d["link_j"]
    seen = d["r_star_seen"] if every else np.where(metrics.links_sought(d), d["r_star_seen"], np.nan)
    out = []
    for kk in np.unique(key[(s == last) & np.isfinite(seen)]).tolist():
        m = key == kk
        pres = np.zeros(len(t), bool)
        pres[s[m]] = True
        dead = np.flatnonzero(~pres)
        mt = m & np.isfinite(seen)
        rs = seen[mt]
        lag = max(1, round(1.0 / np.median(np.diff(t[s[mt]])))) if mt.sum() > 1 else 1
        out.append({"i": kk // n, "j": kk % n, "err": float(np.median(np.abs(d["r_hat"][mt] - rs) / rs)),
                    "bias": float(np.median((d["r_hat"][mt] - rs) / rs)),
                    "born": float(t[dead.max() + 1]) if dead.size else 0.0,
                    "reborn": int(np.sum(np.diff(pres[k0:].astype(int)) == 1)),
                    "move_1s": float(np.median(np.abs(rs[lag:] - rs[:-lag]) / rs[lag:])) if rs.size > lag else np.nan})
    return out


def uphill(curve: np.ndarray, xs: np.ndarray, r: float) -> int:
    """The grid index of the maximum of ``curve`` a hill climb from ``r`` (m) reaches."""
    q = int(np.clip(np.searchsorted(xs, r), 1, xs.size - 2))
    while 0 < q < xs.size - 1 and max(curve[q - 1], curve[q + 1]) > curve[q]:
        q = q - 1 if curve[q - 1] > curve[q + 1] else q + 1
    return q


def landscape(run: str, d: dict[str, Any], i: int, j: int) -> dict[str, float]:
    """Link i-j's J over the last third (the run's field, averaged over the swing and 2 s as
    r*_seen is): medians over its samples of the J lost at r_hat, of r_hat's distance to the
    maximum uphill from it, and of the J that maximum lacks of the top (fractions)."""
    cfg = resolve.load_file(run + "/config.toml")
    ch, sh, a = build.channel(cfg), build.shadowing(cfg), float(cfg["esc"]["a"])
    t = d["t"]
    field = ShadowField(sh, int(cfg["run"]["seed"]), d["positions"].shape[1])
    x = np.arange(st.GRID_M[0], st.GRID_M[1] + st.STEP_M / 2, st.STEP_M)
    k0 = int(np.searchsorted(t, t[-1] * 2 / 3))
    m = (d["link_i"] == i) & (d["link_j"] == j)
    past: list[tuple[float, np.ndarray]] = []
    lost, near, short = [], [], []
    for k in st.tail_samples(t, st.WINDOW_S).tolist():
        rows = np.flatnonzero(m & (d["link_sample"] == k))
        if not rows.size:
            continue
        pos = d["positions"][k]
        c, xs = st.swing_curves(ch, st.line_shadow(field.db, np.array([i]), np.array([j]), pos[[i]], pos[[j]], x), x, a)
        past = [(tq, cq) for tq, cq in past if tq > t[k] - st.WINDOW_S] + [(float(t[k]), c[0])]
        if k < k0:
            continue
        mean = np.mean([cq for _, cq in past], axis=0)
        r_hat, top = float(d["r_hat"][rows[0]]), float(mean.max())
        q = uphill(mean, xs, r_hat)
        lost.append(1.0 - np.interp(r_hat, xs, mean) / top)
        near.append(abs(r_hat - xs[q]) / xs[q])
        short.append(1.0 - mean[q] / top)
    return {"j_lost": float(np.median(lost)), "to_uphill": float(np.median(near)), "uphill_short": float(np.median(short))}


def cls(r: dict[str, Any]) -> str:
    """The link's life: flickering (born again twice or more in the last third), late, or steady."""
    return "flickering" if r["reborn"] >= 2 else ("late" if r["born"] > LATE_S else "steady")


def report(row: str) -> None:
    """Print a row's links by class and each seed's worst link with its landscape."""
    by: dict[str, list[float]] = {"flickering": [], "late": [], "steady": []}
    worst, steady, moves = [], [], []
    runs = sorted(glob.glob(f"{row}/runs/*"))
    for run in runs:
        d = dict(np.load(run + "/timeseries.npz"))
        rows = links(d)
        for r in rows:
            by[cls(r)].append(100 * r["err"])
            moves.append((100 * r["move_1s"], 100 * r["err"]))
        steady.append(max((100 * r["err"] for r in rows if cls(r) == "steady"), default=np.nan))
        w = max(rows, key=lambda r: r["err"])
        worst.append((run.split("seed=")[1].split("__")[0], w, landscape(run, d, w["i"], w["j"])))
    print(f"## {row.rstrip('/').split('/')[-1]} (ordered links alive and sought at the end, {len(runs)} runs)")
    for name, e in by.items():
        if e:
            print(f"  {name}: {len(e)} links, seen error median {np.median(e):.1f} %, largest {max(e):.1f} %, "
                  f"above 10 %: {sum(v > 10 for v in e)}")
    mv = np.array(moves)
    for lo, hi in ((0.0, 2.0), (2.0, 4.0), (4.0, np.inf)):
        e = mv[(mv[:, 0] >= lo) & (mv[:, 0] < hi), 1]
        if e.size:
            print(f"  target's 1 s move in [{lo:g}, {hi:g}) %: {e.size} links, seen error median {np.median(e):.1f} %, "
                  f"largest {e.max():.1f} %")
    print("  per run, the worst steady link: " + ", ".join(f"{v:.1f}" for v in steady) + " %")
    for seed, w, ls in worst:
        print(f"  seed {seed} worst {w['i']}-{w['j']}: {100 * w['err']:.1f} % (r_hat - r*_seen {100 * w['bias']:+.0f} %), "
              f"{cls(w)} (born {w['born']:.1f} s, again {w['reborn']} times in the last third), target's 1 s move "
              f"{100 * w['move_1s']:.1f} %; J lost at r_hat {100 * ls['j_lost']:.1f} %, {100 * ls['to_uphill']:.1f} % "
              f"from the maximum uphill, which is {100 * ls['uphill_short']:.1f} % below the top")


YOUNG_S = 5.0  #: a link last born this close to the end (s) is young: its seeker has had a few dither periods at most
PINNED_M = 3.0  #: |r_hat - spacing| (m, means over the last 2 s) at most this: r_hat held at the spacing (track, band 0)


def row_errors(d: dict[str, Any], r_star: float, every: bool = False) -> list[tuple[int, int, float]]:
    """Per ordered link alive and sought (with ``every``: sought or not) at the last sample, the
    error the row's worst link takes: with ``r_star_seen`` (``radio.shadowing.seen``) the seen error
    of :func:`links`, else ``|r_hat - r*| / r*`` at the last sample (``estimate_error_max``)."""
    if "r_star_seen" in d:
        return [(r["i"], r["j"], r["err"]) for r in links(d, every)]
    fin = d["link_sample"] == len(d["t"]) - 1
    if not every:
        fin &= metrics.links_sought(d)
    err = np.abs(d["r_hat"][fin] - r_star) / r_star
    return list(zip(d["link_i"][fin].tolist(), d["link_j"][fin].tolist(), err.tolist(), strict=True))


def features(d: dict[str, Any], ch: Any, i: int, j: int) -> dict[str, float]:
    """Link i-j at the end: its age (s since its last birth) and births; ``gap``, r_hat - spacing
    (m, means over the last 2 s, the dither out); ``slope``, d ln J / d ln r of the mean channel at
    that spacing (J's pull on r_hat: < 0, shorter); ``margin``, its nearest witness's distance to the
    circle on (i, j), in radii (< 0: inside, not a Gabriel edge of the true positions)."""
    t, n, last = d["t"], d["positions"].shape[1], len(d["t"]) - 1
    m = (d["link_i"] == i) & (d["link_j"] == j)
    pres = np.zeros(len(t), bool)
    pres[d["link_sample"][m]] = True
    dead = np.flatnonzero(~pres)
    tail = m & (d["link_sample"] >= np.searchsorted(t, t[last] - metrics.TAIL_S))
    sp = float(np.mean(d["spacing"][tail]))
    pos = d["positions"][last]
    c, rad = 0.5 * (pos[i] + pos[j]), 0.5 * float(np.linalg.norm(pos[i] - pos[j]))
    witness = min(float(np.linalg.norm(pos[w] - c)) for w in range(n) if w not in (i, j))
    jj = float(ch_index(sp, ch))
    return {"age": float(t[last] - (t[dead.max() + 1] if dead.size else t[0])),
            "births": int(pres[0]) + int(np.sum(np.diff(pres.astype(int)) == 1)),
            "gap": float(np.mean(d["r_hat"][tail])) - sp, "spacing": sp,
            "slope": sp * channel.index_derivatives(sp, ch)[0] / jj, "margin": witness / rad - 1.0}


def ch_index(r: float, ch: Any) -> float:
    """J of the mean channel ``ch`` at ``r`` (m)."""
    return float(channel.index(r, ch))


def kind(f: dict[str, float], err: float) -> str:
    """young (born within :data:`YOUNG_S` of the end), at target (``err`` within 3 %), pinned (r_hat
    within :data:`PINNED_M` of its spacing: the seeker does not lead the geometry) or held (r_hat away
    from a spacing the law does not reach)."""
    if f["age"] < YOUNG_S:
        return "young"
    return "at target" if err <= 0.03 else ("pinned" if abs(f["gap"]) <= PINNED_M else "held")


def diagnose(row: str, worst: int = 3) -> list[str]:
    """Per run of the sweep folder ``row``, its ``worst`` worst links (:func:`row_errors`) with
    their :func:`features` and :func:`kind`: one line per run (a markdown table's row)."""
    out = []
    for run in sorted(glob.glob(f"{row}/runs/*")):
        d = dict(np.load(run + "/timeseries.npz"))
        ch = build.channel(resolve.load_file(run + "/config.toml"))
        r_star = channel.r_star(ch)
        errs = sorted(row_errors(d, r_star), key=lambda e: -e[2])
        cells, seen = [], set()
        for i, j, e in errs:
            if (j, i) in seen or len(seen) >= worst:
                continue
            seen.add((i, j))
            f = features(d, ch, i, j)
            cells.append(f"{i}-{j} {100 * e:.1f} % {kind(f, e)} (age {f['age']:.1f} s, born {f['births']}x, "
                         f"spacing {f['spacing']:.0f} m, r_hat - spacing {f['gap']:+.1f} m, "
                         f"slope {f['slope']:+.2f}, margin {f['margin']:+.2f})")
        seed = run.split("seed=")[1].split("__")[0]
        out.append(f"| {'/'.join(row.rstrip('/').split('/')[-2:])} | {seed} | " + "; ".join(cells) + " |")
    return out


def sought_table(row: str) -> list[str]:
    """Per run of the sweep folder ``row`` (a grid of ``neighbours.seek_age`` or not): the row's
    median and worst link over the links sought (the summary's figures), how many of the links alive
    at the end were not sought, and the worst link over every link alive (a diagnostic)."""
    out = []
    for run in sorted(glob.glob(f"{row}/runs/*")):
        d = dict(np.load(run + "/timeseries.npz"))
        s = json.loads(Path(run + "/summary.json").read_text())
        cfg = resolve.load_file(run + "/config.toml")
        seen = "estimate_error_seen_max" in s and s["estimate_error_seen_max"] is not None
        med, worst = (s["estimate_error_seen_median"], s["estimate_error_seen_max"]) if seen else (
            s["estimate_error_median"], s["estimate_error_max"])
        every = max(e for _, _, e in row_errors(d, s["r_star"], every=True))
        excluded = s["links_final"] - s.get("links_sought_final", s["links_final"])
        nb = cfg["neighbours"]
        out.append(f"| {row.rstrip('/').split('/')[-1]} | {nb['seek_age']:g}, {nb.get('seek_clock', 'lived')}, "
                   f"{nb.get('seek_young', 'rest')} | {s['seed']} | "
                   f"{100 * med:.2f} | {100 * worst:.1f} | {excluded} | {100 * every:.1f} | "
                   f"{s['connected_throughout']} |")
    return out


def plot(rows: list[str], seeds: list[str], path: str) -> None:
    """One panel per (row, seed): the spacing and r_hat (m) against time (s) of the run's worst link
    (:func:`row_errors`) and r*, one row of panels per sweep folder of ``rows``, saved to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(rows), len(seeds), figsize=(4.2 * len(seeds), 2.8 * len(rows)), squeeze=False)
    for ax_row, row in zip(axes, rows, strict=True):
        for ax, seed in zip(ax_row, seeds, strict=True):
            run = glob.glob(f"{row}/runs/*seed={seed}__*")[0]
            d = dict(np.load(run + "/timeseries.npz"))
            r_star = channel.r_star(build.channel(resolve.load_file(run + "/config.toml")))
            i, j, e = max(row_errors(d, r_star), key=lambda x: x[2])
            m = (d["link_i"] == i) & (d["link_j"] == j)
            t = d["t"][d["link_sample"][m]]
            ax.plot(t, d["spacing"][m], ".", ms=1, color="0.6", label="spacing")
            ax.plot(t, d["r_hat"][m], ".", ms=1, color="C0", label="r_hat")
            ax.axhline(r_star, color="C3", lw=0.8, label="r*")
            ax.set_title(f"{row.rstrip('/').split('/')[-1]}, seed {seed}: {i}-{j}, {100 * e:.1f} %", fontsize=8)
            ax.set_xlim(0, d["t"][-1])
            ax.set_xlabel("t (s)", fontsize=8)
            ax.set_ylabel("m", fontsize=8)
    axes[0][0].legend(fontsize=7, markerscale=8)
    fig.tight_layout()
    fig.savefig(path, dpi=70)


if __name__ == "__main__":
    if sys.argv[1:2] == ["--plot"]:  # --plot OUT.png SEEDS(comma) ROW...: the worst link of each run against time
        plot(sys.argv[4:], sys.argv[3].split(","), sys.argv[2])
        sys.exit(0)
    if sys.argv[1:2] == ["--sought"]:  # neighbours.seek_age: the figures over the links sought and over all
        print("| row | seek_age (s), clock, young | seed | median % | worst sought % | alive, not sought | worst alive % | connected |"
              "\n|---|---|---|---|---|---|---|---|")
        for arg in sys.argv[2:]:
            print("\n".join(sought_table(arg)))
        sys.exit(0)
    if sys.argv[1].startswith("--diagnose"):  # every row's worst links by kind (young, pinned, held); --diagnose=N: N of them
        print("| row | seed | worst links (error, kind, age, births, spacing, r_hat - spacing, d ln J / d ln r, "
              "witness margin in radii) |\n|---|---|---|")
        for arg in sys.argv[2:]:
            print("\n".join(diagnose(arg, int(sys.argv[1].partition("=")[2] or 3))))
    else:
        for arg in sys.argv[1:]:
            report(arg)
