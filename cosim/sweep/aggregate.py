"""``aggregate.csv``: per grid point and numeric measure the mean, the half-width of the 95 % Student-t interval over seeds, and how many runs had a value."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cosim.outputs.io import write_text
from cosim.sweep.results import Results, measure_columns, number, to_csv


def t_ci95(values: Sequence[float]) -> tuple[float, float | None]:
    """Mean and half-width of the 95 % Student-t confidence interval (None for n < 2;
    exactly 0 when every value is the same, not the rounding of their mean's sum)."""
    from scipy import stats

    a = np.asarray(values, dtype=np.float64)
    mean = float(a.mean())
    if a.size < 2:
        return mean, None
    if np.all(a == a[0]):
        return mean, 0.0
    half = float(stats.t.ppf(0.975, a.size - 1) * a.std(ddof=1) / math.sqrt(a.size))
    return mean, half


def interval_text(mean: float, half: float | None) -> str:
    """``mean ± half`` for a table (4 and 2 significant digits); the mean alone when the
    interval has no width (``half`` None or 0: one seed, or every seed gave the same
    value), never ``± 0``."""
    return f"{mean:.4g}" + (f" ± {half:.2g}" if half else "")


#: what a cell without ± means, said under a table that has one
NO_INTERVAL = "a value without ± is the same for every seed (or there is one seed)"


def aggregate_cell(r: Mapping[str, Any], m: str) -> str:
    """Measure ``m``'s cell of aggregate row ``r`` (:func:`aggregate`) in a table:
    :func:`interval_text` of its mean and ci95, then ``(n=…)`` when fewer runs than
    ``ok`` had a value; a dash when none had."""
    mean, half, n = r.get(f"{m}.mean"), r.get(f"{m}.ci95"), r.get(f"{m}.n", 0)
    if mean is None:
        return "–" if n == r["ok"] else f"– (n={n})"
    return interval_text(mean, half) + (f" (n={n})" if n != r["ok"] else "")


def without_interval(cell: str) -> bool:
    """Whether an :func:`aggregate_cell` is a value shown without its interval (zero width:
    what :data:`NO_INTERVAL` says), not a dash."""
    return not cell.startswith("–") and "±" not in cell


def point_order(res: Results) -> list[tuple[str, ...]]:
    """The grid points in the order of their first row."""
    seen: dict[tuple[str, ...], None] = {}
    for r in res.rows:
        seen.setdefault(tuple(r[a] for a in res.axes), None)
    return list(seen)


def aggregate(res: Results) -> tuple[list[str], list[dict[str, Any]]]:
    """aggregate.csv: per grid point, ``runs``, ``ok``, ``failed``, and per measure
    ``M.mean``, ``M.ci95`` (half-width, Student t over the seeds) and ``M.n``
    (runs with a value: e.g. ``convergence_time_s`` is empty when a run never converged)."""
    measures = measure_columns(res)
    cols = [*res.axes, "runs", "ok", "failed"]
    for m in measures:
        cols += [f"{m}.mean", f"{m}.ci95", f"{m}.n"]
    groups: dict[tuple[str, ...], list[dict[str, str]]] = {}
    for r in res.rows:
        groups.setdefault(tuple(r[a] for a in res.axes), []).append(r)
    out: list[dict[str, Any]] = []
    for pt in point_order(res):
        rs = groups[pt]
        ok = [r for r in rs if r.get("status") == "ok"]
        row: dict[str, Any] = dict(zip(res.axes, pt, strict=True))
        row.update(runs=len(rs), ok=len(ok), failed=sum(r.get("status") in ("failed", "crashed") for r in rs))
        for m in measures:
            vals = [v for v in (number(r.get(m)) for r in ok) if v is not None]
            if vals:
                mean, half = t_ci95(vals)
                row[f"{m}.mean"], row[f"{m}.ci95"] = mean, half
            row[f"{m}.n"] = len(vals)
        out.append(row)
    return cols, out


def write_aggregate(path: Path, res: Results) -> tuple[list[str], list[dict[str, Any]]]:
    cols, rows = aggregate(res)
    write_text(path, to_csv(rows, cols))
    return cols, rows
