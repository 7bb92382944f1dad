"""``cosim run [CONFIG] --set section.key=value ... --seed N --out DIR``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from cosim import config, viz


def add_config_arguments(p: argparse.ArgumentParser) -> None:
    """The flags every command that takes a configuration shares."""
    p.add_argument("config", nargs="?", help="TOML configuration (default: the paper's scenario)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override one key (repeatable); the value is read as TOML")
    p.add_argument("--seed", type=int, default=None, help="the run's seed (overrides run.seed)")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_config_arguments(p)
    p.add_argument("--out", default=None, help="output folder (default: a fresh folder under runs/)")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no table")
    p.add_argument("--no-figures", action="store_true", help="do not draw the figures")
    viz.add_arguments(p)


def load_config(args: argparse.Namespace) -> dict[str, dict[str, Any]]:
    from cosim import build

    cfg = config.load(args.config, args.sets, args.seed)
    build.validate(cfg)
    return cfg


def load_or_report(args: argparse.Namespace, err: Any) -> dict[str, dict[str, Any]] | None:
    """:func:`load_config`, or None after printing the error to ``err`` (a rich Console):
    the command then exits 2 with nothing run."""
    try:
        return load_config(args)
    except config.ConfigError as e:
        err.print(f"[bold red]configuration error:[/] {e}")
        return None


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    err = Console(stderr=True)
    cfg = load_or_report(args, err)
    if cfg is None:
        return 2
    if viz.refused(args, err, "cosim run"):
        return 2
    from cosim.kernel import Simulation
    from cosim.output import fresh_dir, write_run

    sim = Simulation(cfg)
    out = Path(args.out) if args.out else fresh_dir()
    with viz.live_run(args, err, sim) as feed:
        if args.quiet:
            result = sim.run(feed)
        else:
            result = _run_with_progress(sim, err, feed)
    write_run(out, result, figures=not args.no_figures)
    viz.write_files(out, args, err, result)
    if not args.quiet:
        print_table(result.summary, out, Console())
    return 0 if result.summary["complete"] else 130


def _run_with_progress(sim: Any, console: Any, also: Any = None) -> Any:
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from cosim.live import chain

    dt = sim.dt
    with Progress(
        TextColumn("[bold]cosim run[/]"),
        BarColumn(),
        TextColumn("{task.fields[simt]:>7.2f} / {task.fields[horizon]:.2f} s sim"),
        TextColumn("RTF {task.fields[rtf]:>6.2f}"),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    ) as bar:
        task = bar.add_task("run", total=sim.total_ticks, simt=0.0, horizon=sim.total_ticks * dt, rtf=0.0)

        def progress(tick: int, total: int, wall: float) -> None:
            bar.update(task, completed=tick, simt=tick * dt, rtf=(tick * dt / wall) if wall > 0 else 0.0)

        return sim.run(chain(progress, also))


def _fmt(v: Any) -> str:
    if v is None:
        return "never" if v is None else ""
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def print_table(s: dict[str, Any], out: Path, console: Any) -> None:
    from rich.table import Table

    t = Table(title=f"run {'complete' if s['complete'] else 'INTERRUPTED'}: {out}", show_header=False)
    rows = [
        ("seed", s["seed"]), ("J source", s["j_source"]), ("transport", s["transport"]),
        ("simulated / wall (s)", f"{s['sim_time_s']:.3g} / {s['wall_time_s']:.3g} (RTF {_fmt(s['rtf'])})"),
        ("r* (m)", s["r_star"]), ("links at end", s["links_final"]),
        ("estimate error median / max", f"{_fmt(s['estimate_error_median'])} / {_fmt(s['estimate_error_max'])}"),
        ("convergence time (s)", _fmt(s["convergence_time_s"])),
        ("spacing min / median / max (m)",
         f"{_fmt(s['spacing_min'])} / {_fmt(s['spacing_median'])} / {_fmt(s['spacing_max'])}"),
        ("connected throughout", s["connected_throughout"]), ("lambda2 min", _fmt(s["lambda2_min"])),
        ("hull area start / end (m^2)", f"{_fmt(s['hull_area_initial'])} / {_fmt(s['hull_area_final'])}"),
        ("packets sent / delivered / lost", f"{s['packets']['sent']} / {s['packets']['delivered']} / {s['packets']['lost']}"),
        ("outage estimate error", _fmt(s["outage_estimate_error"])),
    ]
    for k, v in rows:
        t.add_row(k, str(v))
    console.print(t)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(1)
