"""The sweep's figures: each measure against each axis, mean and 95 % interval over seeds."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cosim.sweep.measures import DEFAULT_METRICS
from cosim.sweep.plan import safe_name
from cosim.sweep.results import Results, measure_columns, number


def _axis_positions(values: Sequence[str]) -> tuple[list[float], list[str] | None]:
    """x positions of axis values: the numbers, or 0, 1, ... with labels."""
    nums = [number(v) for v in values]
    if all(v is not None for v in nums) and not all(v in ("true", "false") for v in values):
        return [float(v) for v in nums if v is not None], None
    return list(range(len(values))), list(values)


def _safe(name: str) -> str:
    return safe_name(name)


def against_name(m: str, a: str) -> str:
    """The file stem of measure ``m`` against axis ``a``: ``m__vs__a`` (safe names)."""
    return f"{_safe(m)}__vs__{_safe(a)}"


def heatmap_name(m: str) -> str:
    """The file stem of measure ``m``'s heatmap over a two-axis grid: ``m__heatmap``."""
    return f"{_safe(m)}__heatmap"


def caption(stem: str, axes: Sequence[str] = ()) -> str | None:
    """The report's caption of the sweep figure named ``stem`` (:func:`against_name`,
    :func:`heatmap_name`), the measure with its unit: ``spacing_max (m) against
    radio.latency_ms: mean and 95 % CI over seeds``; None for another name."""
    if "__vs__" in stem:
        m, a = stem.split("__vs__", 1)
        return f"{_label(m)} against {a}: mean and 95 % CI over seeds"
    if stem.endswith("__heatmap"):
        grid = f" over the {' × '.join(axes)} grid" if len(axes) == 2 else ""
        return f"{_label(stem.removesuffix('__heatmap'))}{grid}: mean over seeds"
    return None


def _label(metric: str) -> str:
    units = {"_s": "s", "_m": "m"}
    for suf, u in units.items():
        if metric.endswith(suf):
            return f"{metric} ({u})"
    if metric.startswith("spacing_") or metric.startswith("tail_spacing"):
        return f"{metric} (m)"
    if metric.startswith("hull_area"):
        return f"{metric} (m²)"
    if metric == "tail_speed_rms":
        return f"{metric} (m/s)"
    return metric


def draw_figures(res: Results, agg: Sequence[Mapping[str, Any]], out_dir: Path,
                 metrics: Sequence[str] = DEFAULT_METRICS, dpi: int = 100) -> list[Path]:
    """Each measure of ``metrics`` present against each axis (mean and 95 % band,
    one line per combination of the other axes) and, for a two-axis grid, a
    heatmap of its mean. Returns the files written (PNG, atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cosim.outputs.io import save_figure

    present = set(measure_columns(res))
    wanted = [m for m in metrics if m in present]
    written: list[Path] = []
    axes = res.axes
    levels = {a: list(dict.fromkeys(r[a] for r in res.rows)) for a in axes}
    for a in axes:
        for m in wanted:
            fig = _against(plt, agg, levels, a, m)
            written.append(save_figure(fig, out_dir / f"{against_name(m, a)}.png", dpi=dpi))
            plt.close(fig)
    if len(axes) == 2:
        for m in wanted:
            fig = _heatmap(plt, agg, levels, m)
            written.append(save_figure(fig, out_dir / f"{heatmap_name(m)}.png", dpi=dpi))
            plt.close(fig)
    return written


def _order(xs: list[float], labels: list[str] | None) -> list[int]:
    """The order of an axis's levels on the plot: by value for numbers, as given for categories."""
    return sorted(range(len(xs)), key=lambda i: xs[i]) if labels is None else list(range(len(xs)))


def _series(line: Mapping[Any, Mapping[str, Any]], level: list[Any], xs: list[float], order: list[int],
            m: str) -> tuple[list[float], list[float], list[float], list[float]]:
    """x, mean, and the 95 % band's low and high of measure ``m`` along one line."""
    px: list[float] = []
    py: list[float] = []
    lo: list[float] = []
    hi: list[float] = []
    for i in order:
        r = line.get(level[i])
        if r is None or r.get(f"{m}.mean") is None:
            continue
        mean = float(r[f"{m}.mean"])
        half = r.get(f"{m}.ci95")
        h = float(half) if half is not None else 0.0
        px.append(xs[i])
        py.append(mean)
        lo.append(mean - h)
        hi.append(mean + h)
    return px, py, lo, hi


def _against(plt: Any, agg: Sequence[Mapping[str, Any]], levels: dict[str, list[Any]], a: str, m: str) -> Any:
    """The figure of measure ``m`` against axis ``a``: one line (numbers) or one set of
    points with error bars (categories) per combination of the other axes."""
    xs, labels = _axis_positions(levels[a])
    order = _order(xs, labels)
    others = [b for b in levels if b != a]
    combos = list(dict.fromkeys(tuple(r[b] for b in others) for r in agg))
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    for k, combo in enumerate(combos):
        line = {r[a]: r for r in agg if tuple(r[b] for b in others) == combo}
        px, py, lo, hi = _series(line, levels[a], xs, order, m)
        if not px:
            continue
        lab = ", ".join(f"{b}={v}" for b, v in zip(others, combo, strict=True)) or None
        if labels is None:  # numbers: a line and a band
            (ln,) = ax.plot(px, py, marker="o", label=lab)
            ax.fill_between(px, lo, hi, color=ln.get_color(), alpha=0.2, linewidth=0)
        else:  # categories: points with error bars, side by side
            off = 0.3 * (k - (len(combos) - 1) / 2) / max(1, len(combos))
            ax.errorbar([x + off for x in px], py, yerr=[[m_ - lo_ for m_, lo_ in zip(py, lo, strict=True)],
                        [hi_ - m_ for m_, hi_ in zip(py, hi, strict=True)]],
                        fmt="o", capsize=4, label=lab)
    ax.set_xlabel(a)
    ax.set_ylabel(_label(m))
    if labels is not None:
        ax.set_xticks(xs, labels)
    elif min(xs) > 0 and max(xs) >= 30 * min(xs):  # e.g. 10 Hz to 1 kHz: a log axis
        ax.set_xscale("log")
    ax.set_title(f"{m} vs {a} (mean, 95 % CI)", fontsize=10)
    ax.grid(True, alpha=0.3)
    if others and len(combos) > 1:
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _heatmap(plt: Any, agg: Sequence[Mapping[str, Any]], levels: dict[str, list[Any]], m: str) -> Any:
    """The heatmap of measure ``m``'s mean over a two-axis grid, each cell labelled."""
    a, b = levels
    xa, la = _axis_positions(levels[a])
    xb, lb = _axis_positions(levels[b])
    ia, ib = _order(xa, la), _order(xb, lb)
    cell = {(r[a], r[b]): r for r in agg}
    z = np.full((len(ib), len(ia)), np.nan)
    for yi, j in enumerate(ib):
        for xi, i in enumerate(ia):
            r = cell.get((levels[a][i], levels[b][j]))
            if r is not None and r.get(f"{m}.mean") is not None:
                z[yi, xi] = float(r[f"{m}.mean"])
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(ia)), [levels[a][i] for i in ia])
    ax.set_yticks(range(len(ib)), [levels[b][j] for j in ib])
    ax.set_xlabel(a)
    ax.set_ylabel(b)
    finite = z[np.isfinite(z)]
    mid = float(np.mean(finite)) if finite.size else 0.0
    for yi in range(z.shape[0]):
        for xi in range(z.shape[1]):
            if np.isfinite(z[yi, xi]):
                ax.text(xi, yi, f"{z[yi, xi]:.3g}", ha="center", va="center", fontsize=7,
                        color="white" if z[yi, xi] < mid else "black")
    fig.colorbar(im, ax=ax, label=_label(m))
    ax.set_title(f"{m} (mean over seeds)", fontsize=10)
    fig.tight_layout()
    return fig
