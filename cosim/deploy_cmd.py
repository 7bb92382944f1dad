"""``cosim deploy [CONFIG] --processes P --set ... --seed N --out DIR``: a coordinator here and
P agent processes on this machine, over zenoh on loopback; the outputs of ``cosim run``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from cosim.coordinator_cmd import add_deploy_arguments, finish
from cosim.run_cmd import add_config_arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_config_arguments(p)
    p.add_argument("--processes", "-P", type=int, default=2, metavar="P",
                   help="agent processes (the agents are split in contiguous blocks; default 2)")
    add_deploy_arguments(p)


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from cosim import errors
    from cosim.deploy.launch import Deployment
    from cosim.deploy.protocol import DeployError
    from cosim.output import fresh_dir
    from cosim.run_cmd import announce, load_config
    from cosim.zsession import SessionError, check_run_id

    err = Console(stderr=True)
    cfg = load_config(args)
    if args.run_id is not None:
        check_run_id(args.run_id, "--run-id")
    # every flag is checked here (bad input: exit 2); nothing is opened or started yet
    dep = Deployment(cfg, args.processes, log_dir="deploy", run_id=args.run_id, realtime=args.realtime,
                     lookahead_ms=args.lookahead_ms)
    announce(args, cfg, processes=len(dep.assignment))
    out = Path(args.out) if args.out else fresh_dir()
    args.out = str(out)
    dep.log_dir = out / "deploy"
    dep.coordinator.out = out  # partial outputs while it runs
    try:
        with _progress(args, err, float(cfg["sim"]["dt"])) as progress:
            dep.coordinator.progress = progress
            if not args.quiet:
                err.print(f"run id [bold]{dep.run_id}[/], coordinator on {dep.endpoint}, "
                          f"{args.processes} agent process(es): {dep.assignment}", highlight=False)
            with dep:
                result = dep.run()
    except (DeployError, SessionError) as e:
        return errors.fail("cosim deploy", str(e), errors.MIDDLEWARE)
    except KeyboardInterrupt:
        return errors.fail("cosim deploy", "interrupted", errors.INTERRUPTED)
    return finish(result, args, err)


class _progress:
    """A rich progress bar as a (tick, total, wall) callback, or None with --quiet."""

    def __init__(self, args: argparse.Namespace, console: Any, dt: float) -> None:
        self.args = args
        self.console = console
        self.dt = dt
        self.bar: Any = None

    def __enter__(self) -> Any:
        if self.args.quiet:
            return None
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        self.bar = Progress(TextColumn("[bold]cosim deploy[/]"), BarColumn(),
                            TextColumn("{task.fields[simt]:>7.2f} s sim"),
                            TextColumn("RTF {task.fields[rtf]:>6.2f}"), TimeRemainingColumn(),
                            console=self.console)
        self.bar.__enter__()
        task = self.bar.add_task("deploy", total=1, simt=0.0, rtf=0.0)
        dt = self.dt

        def progress(tick: int, total: int, wall: float) -> None:
            self.bar.update(task, total=total, completed=tick, simt=tick * dt,
                            rtf=tick * dt / wall if wall > 0 else 0.0)

        return progress

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
