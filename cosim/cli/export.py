"""``cosim export RUN --mcap --animate``: the viewable outputs of an existing run folder,
from its ``timeseries.npz``, ``summary.json`` and ``config.toml`` alone (nothing is rerun)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from cosim.cli import errors, viz


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", help="a run folder (holding timeseries.npz and summary.json)")
    viz.add_file_arguments(p)
    p.add_argument("--quiet", action="store_true", help="do not list the files written")


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    err = Console(stderr=True)
    d = Path(args.run)
    # present (whatever they are: reading them checks them, a ConfigError naming the file)
    missing = [f for f in ("timeseries.npz", "summary.json") if not os.path.lexists(d / f)]
    if missing:
        return errors.fail("cosim export", f"{str(d)!r} is not a run folder (no {', '.join(missing)})")
    if not (args.mcap or args.animate):
        return errors.fail("cosim export", "nothing to export: give --mcap and/or --animate")
    if viz.refused(args, err, "cosim export"):
        return errors.BAD_INPUT
    viz.write_files(d, args, err)
    return errors.OK


if __name__ == "__main__":  # pragma: no cover
    sys.exit(1)
