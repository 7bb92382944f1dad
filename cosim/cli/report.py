"""``cosim report DIR``: aggregate.csv, the figures and the table of a sweep, from its
results.csv alone (nothing is rerun).

The measures drawn are ``--metric`` if given, else those the sweep recorded in
``DIR/sweep.json``, else a standard set (:data:`cosim.sweep.DEFAULT_METRICS`).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from cosim import config
from cosim.cli import errors, viz
from cosim.outputs import html as html_report


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dir", help="a sweep folder (holding results.csv), or with --html a run folder")
    p.add_argument("--metric", action="append", default=[], metavar="NAME",
                   help="a measure to draw and tabulate (repeatable)")
    p.add_argument("--no-figures", action="store_true", help="only aggregate.csv and the table")
    p.add_argument("--quiet", action="store_true", help="no table")
    p.add_argument("--html", action="store_true",
                   help="also write DIR/report.html, one self-contained page (needs the viz extra)")


def _metrics(d: Path, given: Sequence[str]) -> list[str]:
    from cosim import sweep

    if given:
        return list(given)
    try:
        info = json.loads((d / "sweep.json").read_text())
    except (OSError, ValueError):
        info = {}
    m = info.get("metrics") if isinstance(info, dict) else None
    if isinstance(m, list) and all(isinstance(x, str) for x in m):
        return m
    return list(sweep.DEFAULT_METRICS)


def table_console() -> Any:
    """A console for tables: the terminal's width, or 160 columns when not a terminal."""
    from rich.console import Console

    c = Console()
    return c if c.is_terminal else Console(width=160)


def _chunks(fixed: int, widths: Mapping[str, int], width: int) -> list[list[str]]:
    """The measures in tables of at most ``width`` columns: each table has the ``fixed``
    columns (the axes and ok/runs, borders included) and as many measures, in order, as
    fit (at least one); a measure's column takes its widest text plus 3 (padding, border)."""
    chunks: list[list[str]] = [[]]
    used = fixed
    for m, w in widths.items():
        if chunks[-1] and used + w + 3 > width:
            chunks.append([])
            used = fixed
        chunks[-1].append(m)
        used += w + 3
    return chunks


def print_aggregate(res: Any, agg: Sequence[Mapping[str, Any]], metrics: Sequence[str], console: Any,
                    title: str = "aggregate") -> None:
    """The aggregate as rich tables: the axes, ok/runs, and ``mean ± ci95`` per measure
    (:func:`cosim.sweep.aggregate_cell`), the measures split over as many tables as the console's width
    needs so that no header or cell is ever wrapped or cut."""
    from rich.table import Table

    from cosim import sweep

    present = set(sweep.measure_columns(res))
    shown = [m for m in metrics if m in present]
    cells = {m: [sweep.aggregate_cell(r, m) for r in agg] for m in shown}
    fixed = 1 + sum(max(len(a), *(len(str(r[a])) for r in agg), 0) + 3 for a in res.axes) + len("ok/runs") + 3
    widths = {m: max(len(m), *(len(c) for c in cells[m]), 0) for m in shown}
    chunks = _chunks(fixed, widths, int(getattr(console, "width", 120)))
    for k, part in enumerate(chunks):
        plain = any(sweep.without_interval(c) for m in part for c in cells[m])
        t = Table(title=f"{title} (mean ± 95 % CI over seeds)" + (f" [{k + 1}/{len(chunks)}]" if len(chunks) > 1 else ""),
                  caption=sweep.NO_INTERVAL if plain else None)
        for a in res.axes:
            t.add_column(a, style="bold", no_wrap=True)
        t.add_column("ok/runs", justify="right", no_wrap=True)
        for m in part:
            t.add_column(m, justify="right", no_wrap=True, overflow="ellipsis")
        for i, r in enumerate(agg):
            t.add_row(*[str(r[a]) for a in res.axes], f"{r['ok']}/{r['runs']}", *[cells[m][i] for m in part])
        console.print(t)


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from cosim import sweep
    from cosim.sweep import page as sweep_page

    err = Console(stderr=True)
    d = Path(args.dir)

    def warn(message: str) -> None:  # a figure not embedded in report.html
        errors.warning("cosim report", message)

    if viz.refused(args, err, "cosim report"):
        return errors.BAD_INPUT
    if html_report.is_run_folder(d):
        if not args.html:
            raise config.ConfigError(f"{str(d)!r} is a run folder: cosim report RUN --html")
        err.print(f"wrote {html_report.write_run(d, warn)}", highlight=False)
        return errors.OK
    if not d.is_dir():
        raise config.ConfigError(f"{str(d)!r} is not a sweep folder (" + ("a file" if d.exists() else "no such folder")
                                 + "): give the folder that holds results.csv")
    refused = sweep.linked_folder(d)  # its figures are written there, its runs' fault events read
    if refused is not None:
        raise config.ConfigError(f"{refused}: remove it, then report")
    metrics = _metrics(d, args.metric)
    if args.metric:  # ConfigError: exit 2
        sweep.check_metrics(args.metric, present=sweep.measure_columns(sweep.read_results(d / "results.csv")))
    res, _, agg, files = sweep.report(d, metrics, figures=not args.no_figures)
    if not args.quiet:
        print_aggregate(res, agg, metrics, table_console(), title=f"sweep {d}")
        err.print(f"{len(res.rows)} runs, {len(agg)} grid points: {d / 'aggregate.csv'}, "
                  f"{len(files)} figures in {d / 'figures'}")
    if args.html:
        err.print(f"wrote {sweep_page.write(d, res, agg, metrics, warn)}", highlight=False)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(1)
