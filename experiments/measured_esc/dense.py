"""Issue 29's rows of the targets: the paper's dense scenario with J from packets, and slow TDMA.

    python experiments/measured_esc/dense.py                # the sweeps (resumable), then the section
    python experiments/measured_esc/dense.py --report-only  # the section and the figures from out/targets/

Each ``targets/<name>.toml`` of :data:`SWEEPS` is an ordinary ``cosim sweep`` configuration with one
grid axis; this runs ``cosim sweep targets/NAME.toml --out out/targets/NAME --jobs 2`` for each
(through :func:`targets.run_sweeps`), then writes the issue 29 section of ``targets.md`` (between
its markers, which ``targets.py --report-only`` keeps): per sweep and grid point the mean and the
95 % Student-t half-width over the seeds of each measure, the per-seed values, the verdict against
the issue's targets; and ``figures/dense_<name>.png``, the estimate error against time per grid
point (over the links sought: ``link_sought``).
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import targets as T  # the helpers of the issue 14 rows, next to this file

HERE = T.HERE
#: sweep -> its title; the targets of every row: median <= 3 %, worst link <= 10 %, connected
SWEEPS: dict[str, str] = {
    "dense_paper": "the paper's scenario (10 agents, range rule), J from packets, 30 s: the graph the seeker runs on",
    "dense_paper_oracle": "the same, J at the true spacing (oracle): what the geometry allows without packet noise",
    "tdma_rate_chain": "wirelesshart TDMA, 10 Hz, 120 s, chain: the estimator's memory (hence the dither and the gain)",
    "tdma_rate_gabriel": "wirelesshart TDMA, 10 Hz, 120 s, Gabriel: the estimator's memory",
    "tdma_fast_chain": "wirelesshart TDMA, 10 Hz, 120 s, chain, the chosen memory, new seeds",
    "tdma_fast_gabriel": "wirelesshart TDMA, 10 Hz, 120 s, Gabriel, the chosen memory, new seeds",
}
MEDIAN, WORST = 0.03, 0.10
COLUMNS = ("estimate_error_median", "estimate_error_max", "estimate_error_median_tail", "spacing_error_median_tail",
           "convergence_time_s", "links_final", "links_sought_final", "links_died", "connected_throughout",
           "lambda2_min", "hull_area_final", "outage_estimate_rms", "wall_time_s")
START, END = T.KEPT[0]


def axis(name: str) -> str:
    """The one grid axis of sweep ``name``."""
    with (HERE / "targets" / f"{name}.toml").open("rb") as f:
        grid = tomllib.load(f)["sweep"]["grid"]
    (key,) = [k if not isinstance(v, dict) else f"{k}.{next(iter(v))}" for k, v in grid.items()]
    return key


def points(name: str) -> dict[str, list[dict[str, Any]]]:
    """The ok runs of sweep ``name`` by the value of its axis, in the order of the toml."""
    key = axis(name)
    out: dict[str, list[dict[str, Any]]] = {}
    for r in T.rows(name):
        out.setdefault(r[key], []).append(r)
    return out


def verdict(rs: list[dict[str, Any]]) -> str:
    med = T.mean_ci([T.value(r, "estimate_error_median") or 0.0 for r in rs])[0]
    mx = T.mean_ci([T.value(r, "estimate_error_max") or 0.0 for r in rs])[0]
    conn = all(T.value(r, "connected_throughout") == 1.0 for r in rs)
    ok = med <= MEDIAN and mx <= WORST and conn
    return f"{'**met**' if ok else '**not met**'} ({100 * med:.2f} % / {100 * mx:.1f} %{'' if conn else ', not connected'})"


def figure(name: str, by: dict[str, list[dict[str, Any]]]) -> Path | None:
    import warnings

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    key = axis(name)
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    drawn = False
    for c, val in enumerate(by):
        t, med, worst = T.error_curves(name, f"{key}={val}__*")
        if not med:
            continue
        drawn = True
        with warnings.catch_warnings():  # samples before any link: no mean
            warnings.simplefilter("ignore", RuntimeWarning)
            ax.semilogy(t, 100 * np.nanmean(med, axis=0), color=f"C{c}", lw=2, label=f"{key} = {val}: median")
            ax.semilogy(t, 100 * np.nanmean(worst, axis=0), color=f"C{c}", lw=1, ls=":", label="worst link")
    if not drawn:
        plt.close(fig)
        return None
    ax.axhline(100 * MEDIAN, color="k", ls="--", lw=0.8)
    ax.axhline(100 * WORST, color="k", ls="--", lw=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|r_hat - r*| / r* (%), links sought")
    ax.set_title(f"{name}: mean over the seeds (dashed: the targets)", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    path = HERE / "figures" / f"dense_{name}.png"
    fig.savefig(path, dpi=80)  # under 150 KB
    plt.close(fig)
    return path


class Need(NamedTuple):
    """What the targets ask of a link's estimate of r* (:func:`seeker_bound`)."""

    r_star: float  #: m
    p: float  #: P_out(r*)
    kappa: float  #: the curvature of ln J on ln r at r*
    crlb_ln_j: float  #: the Cramér-Rao bound of ln J from one packet
    sigma: float  #: the largest standard deviation of the relative error of r_hat that meets the targets
    big: float  #: the expected largest of the links' |errors|, in sigmas


def seeker_bound(a: float = 3.0, links: int = 18) -> Need:
    """What the targets ask of a link's estimate of r*, from its packets, whatever the seeker
    (:class:`Need`). ``crlb_lnJ`` is the Cramér-Rao bound of ln J
    from one packet that carries its SNR (the snr estimator's information,
    radios.estimators.crlb_variance); near r* the slope of ln J on ln r is
    ``-kappa (ln r - ln r*)``; ``sigma`` is the largest standard deviation of the estimate's
    relative error that meets the targets (median of |e| <= 3 %, the largest of ``links``
    <= 10 %): the smaller of 3 % / 0.674 and 10 % / (the expected largest of ``links``
    half-normals)."""
    from scipy import integrate, stats

    from radios.channel import ChannelParams, index, index_derivatives, outage
    from radios.estimators import crlb_variance

    ch = ChannelParams()
    r = ch.r_star
    kappa = r * r * abs(index_derivatives(r, ch)[1]) / float(index(np.array([r]), ch)[0])
    p = float(outage(np.array([r]), ch)[0])
    crlb_ln_j = crlb_variance(p) / (1.0 - p) ** 2  # per packet
    big = integrate.quad(lambda x: 1.0 - (2.0 * stats.norm.cdf(x) - 1.0) ** links, 0.0, 10.0)[0]
    return Need(r, p, kappa, crlb_ln_j, min(MEDIAN / stats.norm.ppf(0.75), WORST / big), big)


def time_needed(packets_hz: float, a: float = 3.0, links: int = 18) -> float:
    """Seconds of packets at r* a link needs to meet the targets (:func:`seeker_bound`) when
    its packets carry ``packets_hz`` independent samples a second, dithered by ``a`` m: an
    estimate of r* from T seconds has ``sigma_e >= sqrt(2 crlb_lnJ / (packets_hz T A^2)) / kappa``,
    ``A = a / r*``."""
    n = seeker_bound(a, links)
    return 2.0 * n.crlb_ln_j / (packets_hz * (a / n.r_star) ** 2 * n.kappa * n.kappa * n.sigma * n.sigma)


def tdma_bound(beacon_hz: float = 10.0, a: float = 3.0, links: int = 18, omega0: float = 2.1) -> list[str]:
    """How long a link must be heard near r* for its estimate to meet the targets, whatever the
    seeker (:func:`time_needed` with every packet independent), at ``beacon_hz`` packets a second."""
    import math

    n = seeker_bound(a, links)
    t_min = time_needed(beacon_hz, a, links)
    return [f"* the bound at {beacon_hz:g} Hz: r* = {n.r_star:.2f} m, P_out(r*) = {n.p:.3f}, kappa = {n.kappa:.2f}, "
            f"CRB of ln J per packet {n.crlb_ln_j:.2e}, dither a = {a:g} m (A = {a / n.r_star:.4f}); the targets need "
            f"sigma_e <= {100 * n.sigma:.2f} % (the largest of {links} links ~ {n.big:.2f} sigma): "
            f"**T >= {t_min:.1f} s** of packets at r* per link ({t_min * beacon_hz:.0f} packets; "
            f"{math.ceil(t_min * omega0 / (2 * math.pi))} periods of a {omega0:g} rad/s dither)"]


def section() -> str:
    lines = [START, "", "# Issue 29: dense teams and slow TDMA (`dense.py`)", "",
             "Generated by `python experiments/measured_esc/dense.py --report-only` from `out/targets/`;",
             "errors in % of r* at the end of the run over the links the seeker runs on, mean ± 95 % Student-t",
             f"half-width over the seeds. Targets: median ≤ {100 * MEDIAN:g} %, worst link ≤ {100 * WORST:g} %, "
             "connected throughout. Do not edit by hand; the reading is in README.md.", ""]
    for name, title in SWEEPS.items():
        by = points(name) if T.rows(name) else {}
        if not by:
            continue
        key = axis(name)
        lines += [f"## {name}: {title}", "",
                  f"`cosim sweep experiments/measured_esc/targets/{name}.toml --out "
                  f"experiments/measured_esc/out/targets/{name} --jobs 2`", "",
                  "Verdict: " + "; ".join(f"{key} = {v}: {verdict(rs)}" for v, rs in by.items()), "",
                  "| measure | " + " | ".join(f"{v} ({len(rs)} seeds)" for v, rs in by.items()) + " |",
                  "|---|" + "---|" * len(by)]
        for col in COLUMNS:
            lines.append(f"| {col} | " + " | ".join(T.fmt(col, [T.value(r, col) for r in rs]) for rs in by.values())
                         + " |")
        lines.append("")
        for v, rs in by.items():
            for col in ("estimate_error_median", "estimate_error_max"):
                lines.append(f"* {key} = {v}, {col} per seed ({', '.join(r['seed'] for r in rs)}): "
                             f"{T.per_seed(col, [T.value(r, col) for r in rs])}")
        fig = figure(name, by)
        if fig is not None:
            lines += ["", f"![{name}](figures/{fig.name})"]
        lines.append("")
    lines += ["## TDMA at 10 Hz: what the packets allow (computed, `tdma_bound`)", "",
              *tdma_bound(links=18), *tdma_bound(links=32), *tdma_bound(beacon_hz=1000.0, omega0=20.0), ""]
    return "\n".join([*lines, END])


def report() -> None:
    path = HERE / "targets.md"
    text = path.read_text() if path.exists() else ""
    a, b = text.find(START), text.find(END)
    new = section()
    text = text[:a] + new + text[b + len(END):] if a >= 0 and b > a else text.rstrip("\n") + "\n\n" + new + "\n"
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text(text)
    tmp.replace(path)  # atomically
    print(f"wrote the issue 29 section of {path}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweeps", nargs="*", help=f"some of {', '.join(SWEEPS)} (default: all)")
    ap.add_argument("--report-only", action="store_true")
    a = ap.parse_args(argv)
    names = a.sweeps or list(SWEEPS)
    bad = [n for n in names if n not in SWEEPS]
    if bad:
        ap.error(f"unknown sweep(s) {bad}; known: {list(SWEEPS)}")
    if not a.report_only:
        T.run_sweeps(names)
    report()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
