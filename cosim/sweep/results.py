"""``results.csv``: one row per run (the axes, seed, status, error, every scalar of ``summary.json`` flattened, the derived measures), read back as :class:`Results`."""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cosim.config import ConfigError
from cosim.outputs.io import write_text
from cosim.sweep.grid import format_value
from cosim.sweep.plan import SweepPlan, SweepRun, read_summary, run_state

STATUSES = ("ok", "failed", "crashed", "interrupted", "pending")


FIXED_COLUMNS = ("run",)  #: then the axes, then AFTER_AXES, then the measures


AFTER_AXES = ("seed", "status", "error")


NOT_MEASURES = {"seed", "complete"}
#: columns of summary.json's description of what ran (its ``tuning`` section): in results.csv, not measures
NOT_MEASURE_PREFIXES = ("tuning.",)


def flatten_summary(s: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Every scalar of a summary, nested keys joined with dots (``packets.sent``)."""
    out: dict[str, Any] = {}
    for k, v in s.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten_summary(v, name + "."))
        elif v is None or isinstance(v, bool | int | float | str):
            out[name] = v
    return out


def _first_line(text: str) -> str:
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else ""


def collect(plan: SweepPlan, failures: Mapping[str, tuple[str, str]] | None = None) -> list[dict[str, Any]]:
    """One row per planned run, read from its folder (grid order, then seed).
    ``failures``: run -> (status, error) of the runs that failed or crashed in this
    invocation, for a run whose folder does not say so (its ``error.txt`` could not be
    written: a full disk)."""
    by_point: dict[tuple[str, ...], list[SweepRun]] = {}
    for spec in plan.runs:
        by_point.setdefault(tuple(format_value(v) for _, v in spec.point), []).append(spec)
    rows: list[dict[str, Any]] = []
    for point in plan.points():
        specs = sorted(by_point.get(tuple(format_value(v) for _, v in point), []), key=lambda s: s.seed)
        for spec in specs:
            row = read_row(plan.run_dir(spec), spec)
            if failures and spec.name in failures and row["status"] in ("pending", "interrupted"):
                status, error = failures[spec.name]
                row = {k: row[k] for k in (*FIXED_COLUMNS, *(k for k, _ in spec.point), "seed")}
                row["status"], row["error"] = status, _first_line(error)
            rows.append(row)
    return rows


def read_row(d: Path, spec: SweepRun) -> dict[str, Any]:
    """A results.csv row of one run folder."""
    row: dict[str, Any] = {"run": spec.name}
    for k, v in spec.point:
        row[k] = format_value(v)
    row["seed"] = spec.seed
    s = read_summary(d)
    err_path = d / "error.txt"
    error = err_path.read_text() if err_path.exists() else None
    state, why = run_state(d)
    if state == "complete":
        row["status"], row["error"] = "ok", ""
    elif error is not None:
        row["status"] = "crashed" if error.startswith("crashed:") else "failed"
        row["error"] = _first_line(error.removeprefix("crashed:"))
    elif state == "mismatch":  # not trusted: its measures are left out until it is run again
        row["status"], row["error"] = "pending", f"its files do not match digest.json ({why}): run again"
    elif s is not None:
        row["status"], row["error"] = "interrupted", "incomplete run (interrupted)"
    else:
        row["status"], row["error"] = "pending", ""
    if s is not None and row["status"] in ("ok", "interrupted"):
        flat = flatten_summary(s)
        flat.pop("seed", None)
        sent, lost = flat.get("packets.sent"), flat.get("packets.lost")
        if isinstance(sent, int | float) and isinstance(lost, int | float) and sent > 0:
            flat["packets.loss_ratio"] = lost / sent
        try:
            extra = json.loads((d / "extra.json").read_text())
        except (OSError, ValueError):
            extra = {}
        if isinstance(extra, dict):
            flat.update({k: v for k, v in extra.items() if v is None or isinstance(v, int | float)})
        row.update(flat)
    return row


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def results_columns(rows: Sequence[Mapping[str, Any]], axes: Sequence[str]) -> list[str]:
    cols = [*FIXED_COLUMNS, *axes, *AFTER_AXES]
    seen = set(cols)
    extra: list[str] = []
    for r in rows:
        for k in r:
            if k not in seen:
                seen.add(k)
                extra.append(k)
    return cols + sorted(extra)


def to_csv(rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in columns])
    return buf.getvalue()


def write_results(path: Path, rows: Sequence[Mapping[str, Any]], axes: Sequence[str]) -> Path:
    """results.csv, atomically: ``run``, the axes, ``seed``, ``status``, ``error``, the measures."""
    return write_text(path, to_csv(rows, results_columns(rows, axes)))


@dataclass
class Results:
    """results.csv read back: the axis names (the columns between ``run`` and
    ``seed``) and the rows as strings."""

    axes: list[str]
    columns: list[str]
    rows: list[dict[str, str]]


def read_results(path: str | Path) -> Results:
    """Read a results.csv written by :func:`write_results`."""
    p = Path(path)
    try:
        with p.open(newline="") as f:
            reader = csv.DictReader(f)
            columns = list(reader.fieldnames or [])
            rows = list(reader)
    except FileNotFoundError:
        raise ConfigError(f"no results.csv at {str(p)!r}") from None
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise ConfigError(f"{str(p)!r} cannot be read as a sweep's results.csv: "
                          f"{getattr(e, 'strerror', None) or e}") from None
    if not columns or columns[0] != "run" or "seed" not in columns:
        raise ConfigError(f"{str(p)!r} is not a sweep's results.csv (columns run, axes..., seed, ...)")
    axes = columns[1:columns.index("seed")]
    return Results(axes, columns, rows)


def number(s: str | None) -> float | None:
    if s is None or s == "":
        return None
    if s in ("true", "True"):
        return 1.0
    if s in ("false", "False"):
        return 0.0
    try:
        v = float(s)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def measure_columns(res: Results) -> list[str]:
    """The numeric measures of results.csv (columns after ``error`` whose every
    non-empty cell is a number or a boolean; a column with no value at all counts)."""
    start = res.columns.index("error") + 1 if "error" in res.columns else len(res.columns)
    out = []
    for c in res.columns[start:]:
        if c in NOT_MEASURES or c.startswith(NOT_MEASURE_PREFIXES):
            continue
        cells = [r.get(c, "") for r in res.rows if r.get(c, "") != ""]
        # a column empty in every row is kept: e.g. convergence_time_s when no run converged (n = 0)
        if all(number(x) is not None or x.lower() in ("nan", "inf", "-inf") for x in cells):
            out.append(c)
    return out
