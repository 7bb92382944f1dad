"""The flags of the viewable outputs (``--mcap``, ``--animate``, ``--live``) and their
wiring into ``cosim run``, ``cosim deploy`` and ``cosim export``.

``--mcap`` and ``--live`` need the ``viz`` extra (``pip install -e ".[viz]"``); without it
the command stops before running, with a message naming the extra. ``--animate`` needs
matplotlib and Pillow only (core dependencies).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

EXTRA_HINT = 'pip install -e ".[viz]"'
#: flag -> the modules it needs
NEEDS = {"mcap": ("foxglove",), "live": ("foxglove",), "html": ("jinja2",)}


def add_file_arguments(p: argparse.ArgumentParser) -> None:
    """``--mcap`` and ``--animate`` (run, deploy, export)."""
    p.add_argument("--mcap", action="store_true",
                   help="also write run.mcap (Foxglove's well-known schemas; needs the viz extra)")
    p.add_argument("--animate", action="store_true",
                   help="also write figures/formation.gif (and .mp4 where ffmpeg is present)")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Every viz flag of a command that runs a scenario (run, deploy)."""
    add_file_arguments(p)
    p.add_argument("--live", action="store_true",
                   help="serve the run live on a Foxglove WebSocket server on 127.0.0.1 (needs the viz extra)")
    p.add_argument("--live-port", type=int, default=0, metavar="PORT",
                   help="port of the live view (default: a free one, printed)")
    p.add_argument("--live-wait", type=float, default=0.0, metavar="SECONDS",
                   help="with --live, wait up to SECONDS for a viewer to subscribe before the run starts")


def _importable(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a broken or blocked module
        return False


def missing(args: argparse.Namespace) -> str | None:
    """The one-line error for a flag whose extra is not installed, or None."""
    for flag, modules in NEEDS.items():
        if getattr(args, flag, False):
            absent = [m for m in modules if not _importable(m)]
            if absent:
                return (f"--{flag} needs the viz extra ({', '.join(absent)} is not installed): "
                        f"{EXTRA_HINT}")
    port = getattr(args, "live_port", 0)
    if not 0 <= port <= 65535:
        return f"--live-port must be between 0 and 65535, got {port}"
    wait = getattr(args, "live_wait", 0.0)
    if not 0 <= wait < math.inf:
        return f"--live-wait must be a number of seconds >= 0, got {wait}"
    return None


def refused(args: argparse.Namespace, err: Any, command: str) -> bool:
    """Print :func:`missing`'s error on ``err`` (a rich Console) as ``command``'s; whether there was one."""
    from rich.markup import escape

    problem = missing(args)
    if problem is not None:
        err.print(f"[bold red]{command}:[/] {escape(problem)}", highlight=False)
    return problem is not None


@contextlib.contextmanager
def live_server(args: argparse.Namespace, err: Any, cfg: Any) -> Iterator[Any]:
    """A :class:`cosim.outputs.live.LiveServer` of the run of ``cfg`` (its resolved
    configuration) while the block runs if ``--live`` (its URL printed on ``err``, then the
    wait for a viewer of ``--live-wait``), else None."""
    if not getattr(args, "live", False):
        yield None
        return
    from cosim.config import ConfigError
    from cosim.outputs.foxglove import has_fault_events
    from cosim.outputs.live import LiveServer

    try:
        live = LiveServer(args.live_port, faults=has_fault_events(cfg))
    except OSError as e:  # the port is taken, or cannot be bound: bad input, nothing run
        raise ConfigError(f"--live-port {args.live_port}: cannot serve the live view on it "
                          f"({e.strerror or e})") from None
    with live as server:
        err.print(f"live view on {server.url} (Foxglove: Open connection, Foxglove WebSocket)",
                  highlight=False, soft_wrap=True)
        if args.live_wait > 0 and not server.wait_for_viewer(args.live_wait):
            err.print(f"no viewer subscribed within {args.live_wait:g} s: running anyway", highlight=False)
        yield server


@contextlib.contextmanager
def live_run(args: argparse.Namespace, err: Any, sim: Any) -> Iterator[Any]:
    """With ``--live``, a progress callback for ``sim.run`` that serves the run
    (:class:`cosim.outputs.live.RunFeed`); else None."""
    with live_server(args, err, sim.cfg) as server:
        if server is None:
            yield None
        else:
            from cosim.outputs.live import RunFeed

            feed = RunFeed(server, sim)
            yield feed
            err.print(feed.throttle.report(), highlight=False, soft_wrap=True)


@contextlib.contextmanager
def live_deploy(args: argparse.Namespace, err: Any, cfg: Any) -> Iterator[Any]:
    """With ``--live``, the coordinator's ``on_status`` hook that serves the deployment's
    statuses (:class:`cosim.outputs.live.DeployFeed`); else None."""
    with live_server(args, err, cfg) as server:
        if server is None:
            yield None
        else:
            from cosim import config
            from cosim.config import build
            from cosim.outputs.live import DeployFeed

            run = config.spec(cfg)
            feed = DeployFeed(server, run.team.n, run.time.dt, build.channel(cfg), dims=run.team.dims)
            yield feed
            err.print(feed.throttle.report(), highlight=False, soft_wrap=True)


def write_files(out: str | Path, args: argparse.Namespace, err: Any, result: Any = None) -> list[Path]:
    """After a run's outputs are in ``out``: ``run.mcap`` (``--mcap``) and the animation
    (``--animate``), from ``result`` (a :class:`cosim.sim.kernel.Result`) or else the folder,
    read and checked first (:func:`cosim.outputs.run_folder.read_run`: a tampered file is a
    ConfigError, with nothing written)."""
    d = Path(out)
    written: list[Path] = []
    if not (getattr(args, "mcap", False) or getattr(args, "animate", False)):
        return written
    if result is None:
        from cosim.outputs.run_folder import load_timeseries, read_run

        run = read_run(d)
        ts, summary, config_text = load_timeseries(d / "timeseries.npz"), run.summary, run.config_text
    else:
        from cosim import config

        ts, summary, config_text = result.timeseries, result.summary, config.dumps(result.cfg)
    if getattr(args, "mcap", False):
        from cosim.outputs import mcap as mcap_out

        written.append(mcap_out.write(d / mcap_out.NAME, ts, summary, config_text))
    if getattr(args, "animate", False):
        from cosim.outputs import animate

        written += animate.write(ts, d / "figures")
    if written and not getattr(args, "quiet", False):
        err.print("wrote " + ", ".join(str(p) for p in written), highlight=False)
    return written
