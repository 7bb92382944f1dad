"""``cosim export RUN --mcap --animate``: the viewable outputs of an existing run folder,
from its ``timeseries.npz``, ``summary.json`` and ``config.toml`` alone (nothing is rerun)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cosim.cli import viz


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", help="a run folder (holding timeseries.npz and summary.json)")
    viz.add_file_arguments(p)
    p.add_argument("--quiet", action="store_true", help="do not list the files written")


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    err = Console(stderr=True)
    d = Path(args.run)
    missing = [f for f in ("timeseries.npz", "summary.json") if not (d / f).is_file()]
    if missing:
        err.print(f"[bold red]cosim export:[/] {str(d)!r} is not a run folder (no {', '.join(missing)})",
                  highlight=False)
        return 2
    if not (args.mcap or args.animate):
        err.print("[bold red]cosim export:[/] nothing to export: give --mcap and/or --animate", highlight=False)
        return 2
    if viz.refused(args, err, "cosim export"):
        return 2
    viz.write_files(d, args, err)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(1)
