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


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None or v == "":
        return "–"
    return f"{float(v):.{digits}g}"


def table_console() -> Any:
    """A console for tables: the terminal's width, or 160 columns when not a terminal."""
    from rich.console import Console

    c = Console()
    return c if c.is_terminal else Console(width=160)


def print_aggregate(res: Any, agg: Sequence[Mapping[str, Any]], metrics: Sequence[str], console: Any,
                    title: str = "aggregate") -> None:
    """The aggregate as a rich table: the axes, ok/runs, and ``mean ± ci95`` per measure."""
    from rich.table import Table

    from cosim import sweep

    present = set(sweep.measure_columns(res))
    shown = [m for m in metrics if m in present]
    axis_w = sum(max(len(a), *(len(str(r[a])) for r in agg)) + 3 for a in res.axes) + 10 if agg else 0
    per = max(2, (int(getattr(console, "width", 120)) - axis_w) // 18)
    chunks = [shown[i:i + per] for i in range(0, len(shown), per)] or [[]]
    for k, part in enumerate(chunks):
        t = Table(title=f"{title} (mean ± 95 % CI over seeds)" + (f" [{k + 1}/{len(chunks)}]" if len(chunks) > 1 else ""))
        for a in res.axes:
            t.add_column(a, style="bold", no_wrap=True)
        t.add_column("ok/runs", justify="right", no_wrap=True)
        for m in part:
            t.add_column(m, justify="right", overflow="fold")
        for r in agg:
            cells = [str(r[a]) for a in res.axes] + [f"{r['ok']}/{r['runs']}"]
            for m in part:
                mean, half, n = r.get(f"{m}.mean"), r.get(f"{m}.ci95"), r.get(f"{m}.n", 0)
                if mean is None:
                    cells.append("–" if n == r["ok"] else f"– (n={n})")
                    continue
                txt = _fmt(mean) + (f" ± {_fmt(half, 2)}" if half is not None else "")
                if n != r["ok"]:
                    txt += f" (n={n})"
                cells.append(txt)
            t.add_row(*cells)
        console.print(t)


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from cosim import sweep

    err = Console(stderr=True)
    d = Path(args.dir)
    if viz.refused(args, err, "cosim report"):
        return errors.BAD_INPUT
    if html_report.is_run_folder(d):
        if not args.html:
            raise config.ConfigError(f"{str(d)!r} is a run folder: cosim report RUN --html")
        err.print(f"wrote {html_report.write_run(d)}", highlight=False)
        return errors.OK
    if not d.is_dir():
        raise config.ConfigError(f"{str(d)!r} is not a sweep folder (" + ("a file" if d.exists() else "no such folder")
                                 + "): give the folder that holds results.csv")
    metrics = _metrics(d, args.metric)
    if args.metric:  # ConfigError: exit 2
        sweep.check_metrics(args.metric, present=sweep.measure_columns(sweep.read_results(d / "results.csv")))
    res, _, agg, files = sweep.report(d, metrics, figures=not args.no_figures)
    if not args.quiet:
        print_aggregate(res, agg, metrics, table_console(), title=f"sweep {d}")
        err.print(f"{len(res.rows)} runs, {len(agg)} grid points: {d / 'aggregate.csv'}, "
                  f"{len(files)} figures in {d / 'figures'}")
    if args.html:
        err.print(f"wrote {html_report.write_sweep(d, res, agg, metrics)}", highlight=False)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(1)
