"""``cosim sweep [CONFIG] --grid section.key=v1,v2 ... --seeds N --jobs N --out DIR``.

Runs the configuration (without CONFIG, the paper's scenario) at every grid point and
seed (see :mod:`cosim.sweep`),
skipping runs already complete in DIR, then writes ``results.csv``,
``aggregate.csv`` and ``figures/`` and prints the aggregate. The grid may also
come from the file's ``[sweep]`` table (``grid``, ``seeds``, ``metrics``,
``jobs``, ``figures``, ``out``); flags win, a ``--grid`` axis replacing the
file's axis of the same key (an axis given twice by the flags, or by the file, is
an error, as is an unknown ``--metric``).

DIR is locked for the whole sweep (:func:`cosim.outputs.outdir.claim`), and it must be
empty or hold this same sweep (a resume); ``--extend`` lets a sweep add seeds or
grid values to the one in DIR, keeping its runs (:func:`cosim.sweep.check_folder`).
A run whose files do not match its ``digest.json`` is run again.

Exit codes (:mod:`cosim.cli.errors`): 0 every run complete, 1 some runs failed or crashed
(recorded in results.csv and their error.txt) or results.csv, aggregate.csv and the figures
went to a fallback folder (a full disk: :func:`cosim.outputs.outdir.write_with_fallback`), 2 bad configuration, grid or folder
(nothing run), 3 the scheduler cannot be reached, 130 interrupted, 143 terminated
(SIGTERM) (what was done is kept; run the same command to resume).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any

from cosim import config
from cosim.cli import errors


def add_arguments(p: argparse.ArgumentParser) -> None:
    from cosim.cli.run import add_config_arguments

    add_config_arguments(p)
    p.add_argument("--grid", action="append", default=[], metavar="SECTION.KEY=V1,V2,...",
                   help="a grid axis (repeatable); values read like --set values, e.g. "
                        "radio.latency_ms=0,10,20 or radio.preset=none,wifi-adhoc")
    p.add_argument("--seeds", type=int, default=None,
                   help="seeds per grid point, from --seed (or run.seed) on (default: sweep.seeds, else 5)")
    p.add_argument("--jobs", type=int, default=None,
                   help="local worker processes (default: sweep.jobs, else the number of cores)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run on this Dask distributed scheduler instead of local processes")
    p.add_argument("--out", default=None,
                   help="sweep folder (default: sweep.out, else sweeps/<config name>, sweeps/paper without "
                        "CONFIG); rerun to resume")
    p.add_argument("--extend", action="store_true",
                   help="add this grid's new runs (more seeds or axis values) to the sweep in --out, "
                        "keeping its runs")
    p.add_argument("--metric", action="append", default=[], metavar="NAME",
                   help="a measure to draw and tabulate (repeatable; default: sweep.metrics or a standard set)")
    p.add_argument("--run-figures", action="store_true",
                   help="draw every run's own figures too (slower; default: sweep.figures, else off)")
    p.add_argument("--no-report", action="store_true", help="do not draw the sweep's figures")
    p.add_argument("--dry-run", action="store_true", help="validate and list the plan, run nothing")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no table")


def _settings(args: argparse.Namespace) -> tuple[dict[str, Any], dict[str, Any]]:
    from cosim import sweep

    table = config.load_file(args.config) if args.config else {}
    st = sweep.check_sweep_table(table.get("sweep"))
    return table, st


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from cosim import sweep
    from cosim.cli.signals import RunSignals
    from cosim.outputs import outdir
    from cosim.outputs.io import write_json

    err = Console(stderr=True)
    from cosim.cli.report import table_console

    out_console = table_console()
    # bad input raises ConfigError here: one line, exit 2, nothing run (cosim.cli)
    table, st = _settings(args)
    axes = sweep.merge_axes(sweep.axes_from_table(st), [sweep.parse_grid(g) for g in args.grid])
    n_seeds = args.seeds if args.seeds is not None else int(st.get("seeds", 5))
    jobs = args.jobs if args.jobs is not None else st.get("jobs")
    if jobs is not None and jobs < 1:
        raise config.ConfigError(f"--jobs must be >= 1, got {jobs}")
    if args.out:
        out = Path(args.out)
    elif "out" in st:
        out = Path(st["out"])
    else:
        out = Path("sweeps") / (Path(args.config).stem if args.config else "paper")
    metrics = sweep.check_metrics(args.metric) or sweep.check_metrics(
        st.get("metrics", sweep.DEFAULT_METRICS), "sweep.metrics")
    plan = sweep.make_plan(table, axes, n_seeds, out, args.sets, args.seed)
    for w in dict.fromkeys(w for s in plan.runs for w in config.warnings_for(s.cfg)):
        errors.warning("cosim sweep", w)
    refused = sweep.check_folder(plan, args.extend)
    if refused is not None:
        return errors.fail("cosim sweep", refused)
    figures = bool(args.run_figures or st.get("figures", False))
    done_before = sum(sweep.is_complete(plan.run_dir(s)) for s in plan.runs)
    if not args.quiet or args.dry_run:
        grid = " x ".join(f"{a.key}[{len(a.values)}]" for a in plan.axes) or "no axes"
        err.print(f"sweep {out}: {grid} x {len(plan.seeds)} seeds = {len(plan.runs)} runs, "
                  f"{done_before} complete already")
    if args.dry_run:
        for s in plan.runs:
            mark = "done" if sweep.is_complete(plan.run_dir(s)) else "todo"
            out_console.print(f"{mark}  {s.name}")
        return errors.OK
    try:
        lock = outdir.claim(out, lambda d: sweep.check_folder(plan, args.extend))
    except outdir.OutDirRefused as e:
        return errors.fail("cosim sweep", e)
    with lock, RunSignals(signals=(signal.SIGTERM,)) as term:  # Ctrl-C: Python's own (cosim.sweep)
        try:
            write_json(out / "sweep.json", sweep.plan_json(plan, metrics, args.config, args.sets))
        except OSError as e:  # nothing run yet: as a folder the claim found unwritable
            return errors.fail("cosim sweep", f"cannot write in sweep folder {out}: {e.strerror or e}")
        code = _sweep(plan, args, jobs, figures, metrics, done_before, term, err, out_console)
    return code


def _sweep(plan: Any, args: argparse.Namespace, jobs: int | None, figures: bool, metrics: list[str],
           done_before: int, term: Any, err: Any, out_console: Any) -> int:
    """Run the claimed sweep, write results.csv, aggregate.csv and the figures, print the table."""
    from cosim import sweep
    from cosim.outputs.outdir import write_with_fallback

    out = plan.out
    interrupted = False
    t0 = time.perf_counter()
    try:
        with term.armed():
            stats = _run(plan, jobs, args.scheduler, figures, err, args.quiet)
    except KeyboardInterrupt:
        interrupted = True
        stats = None
    except OSError as e:  # e.g. a scheduler that cannot be reached
        return errors.fail("cosim sweep", str(e), errors.MIDDLEWARE)
    if stats is not None and stats.mismatched:
        errors.error("cosim sweep", f"{len(stats.mismatched)} run(s) run again because their files did not "
                     "match their digest.json: " + "; ".join(f"{k} ({v})" for k, v in stats.mismatched.items()))
    failures = {o.name: (o.status, o.error or "") for o in (stats.outcomes if stats else [])
                if o.status in ("failed", "crashed")}
    rows = sweep.collect(plan, failures)
    report: list[Any] = []

    def write(d: Path) -> None:
        sweep.write_results(d / "results.csv", rows, [a.key for a in plan.axes])
        report[:] = sweep.report(d, metrics, figures=not args.no_report)

    written = write_with_fallback(out, write, prefix="cosim-sweep-")
    if written.error is not None:
        errors.error("cosim sweep", written.message(
            out, "results.csv, aggregate.csv and the figures",
            lost=f"the complete runs are kept in {out / 'runs'}: run the same command again to write them"))
    if written.path is not None and not args.quiet:
        from cosim.cli.report import print_aggregate

        res, _, agg, files = report
        out = written.path

        print_aggregate(res, agg, metrics, out_console, title=f"sweep {out}")
        counts = {k: sum(r["status"] == k for r in rows) for k in sweep.STATUSES}
        skipped = stats.skipped if stats else done_before
        err.print(
            f"{len(rows)} runs: {counts['ok']} complete ({skipped} skipped as already complete), "
            f"{counts['failed']} failed, {counts['crashed']} crashed, "
            f"{counts['interrupted'] + counts['pending']} not done; {time.perf_counter() - t0:.1f} s wall; "
            f"{out / 'results.csv'}, {out / 'aggregate.csv'}, {len(files)} figures in {out / 'figures'}"
        )
        for r in rows:
            if r["status"] in ("failed", "crashed"):
                err.print(f"[red]{r['status']}[/] {r['run']}: {r['error']}")
    if interrupted:
        err.print(f"[yellow]{'terminated' if term.received else 'interrupted'}:[/] run the same command "
                  "again to resume", soft_wrap=True)
        return errors.TERMINATED if term.received else errors.INTERRUPTED
    ok = written.error is None and all(r["status"] == "ok" for r in rows)
    return errors.OK if ok else errors.FAILED


def _run(plan: Any, jobs: int | None, scheduler: str | None, figures: bool, console: Any, quiet: bool) -> Any:
    from cosim import sweep

    if quiet:
        return sweep.run_plan(plan, jobs=jobs, scheduler=scheduler, figures=figures)
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    where = scheduler or f"{jobs or os.cpu_count()} jobs"
    with Progress(
        TextColumn(f"[bold]cosim sweep[/] ({where})"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("[green]{task.fields[ok]} done[/] [red]{task.fields[failed]} failed[/] "
                   "[dim]{task.fields[skipped]} skipped[/]"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=console,
    ) as bar:
        task = bar.add_task("runs", total=len(plan.runs), ok=0, failed=0, skipped=0)
        counts = {"ok": 0, "failed": 0}

        def on_start(todo: int, skipped: int) -> None:
            bar.update(task, total=todo, skipped=skipped)

        def on_outcome(o: sweep.Outcome) -> None:
            key = "ok" if o.status == "ok" else "failed" if o.status in ("failed", "crashed") else None
            if key:
                counts[key] += 1
            bar.update(task, advance=1, ok=counts["ok"], failed=counts["failed"])

        return sweep.run_plan(plan, jobs=jobs, scheduler=scheduler, figures=figures,
                              on_start=on_start, on_outcome=on_outcome)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(1)
