"""``cosim deploy [CONFIG] --processes P --set ... --seed N --out DIR``: a coordinator here and
P agent processes on this machine, over zenoh on loopback; the outputs of ``cosim run``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from cosim import viz
from cosim.coordinator_cmd import add_deploy_arguments, finish
from cosim.run_cmd import add_config_arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_config_arguments(p)
    p.add_argument("--processes", "-P", type=int, default=2, metavar="P",
                   help="agent processes (the agents are split in contiguous blocks; default 2)")
    add_deploy_arguments(p)
    viz.add_arguments(p)


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from cosim.deploy.launch import Deployment
    from cosim.deploy.protocol import DeployError
    from cosim.output import fresh_dir
    from cosim.run_cmd import load_or_report
    from cosim.zsession import SessionError

    err = Console(stderr=True)
    cfg = load_or_report(args, err)
    if cfg is None:
        return 2
    if viz.refused(args, err, "cosim deploy"):
        return 2
    out = Path(args.out) if args.out else fresh_dir()
    args.out = str(out)
    try:
        with _progress(args, err, float(cfg["sim"]["dt"])) as progress, viz.live_deploy(args, err, cfg) as live:
            dep = Deployment(cfg, args.processes, log_dir=out / "deploy", run_id=args.run_id,
                             realtime=args.realtime, lookahead_ms=args.lookahead_ms,
                             progress=progress, out=out)
            dep.coordinator.on_status = live
            if not args.quiet:
                err.print(f"run id [bold]{dep.run_id}[/], coordinator on {dep.endpoint}, "
                          f"{args.processes} agent process(es): {dep.assignment}", highlight=False)
            with dep:
                result = dep.run()
    except (DeployError, SessionError) as e:
        err.print(f"[bold red]cosim deploy:[/] {e}", highlight=False)
        return 3
    except KeyboardInterrupt:
        err.print("[bold red]cosim deploy:[/] interrupted")
        return 130
    code = finish(result, args, err)
    viz.write_files(out, args, err, result)
    return code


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
