"""``cosim deploy [CONFIG] --processes P --set ... --seed N --out DIR [--secret-out PATH] [zenoh flags]``:
a coordinator in this process and P agent processes on this machine, over zenoh (on loopback
unless the flags say otherwise); the outputs of ``cosim run``. SIGINT or SIGTERM: the run
stops and the outputs so far are written (see :class:`cosim.cli.coordinator.Interrupts`).
At the start it prints the ``cosim watch`` line to paste; ``--secret-out`` writes the run's
secret to a new file (mode 600) that line names."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

from cosim.cli import viz
from cosim.cli.coordinator import Interrupts, add_deploy_arguments, finish
from cosim.cli.run import add_config_arguments
from cosim.net import zsession


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_config_arguments(p)
    p.add_argument("--processes", "-P", type=int, default=2, metavar="P",
                   help="agent processes (the agents are split in contiguous blocks; default 2)")
    add_deploy_arguments(p)
    p.add_argument("--realtime-priority", type=int, default=None, metavar="PRIO",
                   help="with --realtime: run the agent processes under SCHED_FIFO at PRIO (1 to 99; needs "
                        "root or CAP_SYS_NICE), so that other work on the machine does not delay their "
                        "windows (default: ordinary scheduling)")
    from cosim.net import auth

    auth.add_secret_arguments(p, what="the run's secret instead of a fresh one (external agents, "
                                      "scenario.external, sign their beacons with it)")
    p.add_argument("--secret-out", metavar="PATH", default=None,
                   help="write the run's secret to PATH, a new file of mode 600 (never over an existing file "
                        "nor through a symlink), for cosim watch --secret-file PATH: the line to paste is "
                        "printed at the start")
    # no default endpoint: the coordinator listens on a free loopback port unless told otherwise
    zsession.add_zenoh_arguments(p, mode="router", listen=False, connect=False)
    viz.add_arguments(p)


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from cosim.cli import errors
    from cosim.cli.run import announce, claim_out, load_config
    from cosim.config import ConfigError
    from cosim.deploy.launch import Deployment
    from cosim.net.zsession import check_run_id
    from cosim.outputs.outdir import OutDirRefused, contents

    err = Console(stderr=True)
    cfg = load_config(args)
    if args.run_id is not None:
        check_run_id(args.run_id, "--run-id")
    spec = _spec(args)
    from cosim.deploy.realtime import check_priority
    from cosim.net import auth

    check_priority(args.realtime_priority, args.realtime)

    try:
        given = auth.secret_from_args(args)
    except auth.SecretError as e:
        raise ConfigError(str(e)) from None
    _check_secret_out(args.secret_out)
    if viz.refused(args, err, "cosim deploy"):
        return errors.BAD_INPUT
    # every flag is checked here (bad input: exit 2); nothing is opened or started yet
    dep = Deployment(cfg, args.processes, log_dir="deploy", run_id=args.run_id, realtime=args.realtime,
                     lookahead_ms=args.lookahead_ms, spec=spec, secret=given[0] if given else None,
                     priority=args.realtime_priority,
                     log=None if args.quiet else (lambda m: err.print(m, highlight=False)))
    announce(args, cfg, processes=len(dep.assignment))
    try:
        lock = claim_out(args, cfg)
    except OutDirRefused as e:
        return errors.fail("cosim deploy", e)
    with lock:
        secret_file = given[1] if given else None
        if args.secret_out is not None:
            try:
                secret_file = str(auth.create_secret_file(args.secret_out, dep.secret))
            except OSError as e:
                return errors.fail("cosim deploy", f"--secret-out {args.secret_out}: {e.strerror or e}")
        try:
            return _deploy(args, cfg, dep, lock.path, spec, err, secret_file)
        except ConfigError:  # refused once claimed (a --live-port another program holds): nothing written
            lock.release(undo=not contents(lock.path))
            if args.secret_out is not None:  # nor the secret file it made for a run that never ran
                Path(args.secret_out).unlink(missing_ok=True)
            raise


def _check_secret_out(path: str | None) -> None:
    """``--secret-out PATH`` names a new file in an existing folder (ConfigError otherwise)."""
    import os

    from cosim.config import ConfigError

    if path is None:
        return
    if os.path.lexists(path):
        raise ConfigError(f"--secret-out {path}: it exists (a secret file is never written over, nor through "
                          f"a symlink); remove it or give another path")
    if not Path(path).parent.is_dir():
        raise ConfigError(f"--secret-out {path}: no folder {Path(path).parent}")


def watch_line(run_id: str, endpoint: str, secret_file: str | None) -> str:
    """What ``cosim deploy`` prints at the start: the ``cosim watch`` line to paste, and
    without a secret file how to have one."""
    from cosim.cli import watch

    line = f"watch it with: {watch.command(run_id, endpoint, secret_file)}"
    if secret_file is None:
        line += ("  (it shows the run unverified; to check what it shows, start cosim deploy with --secret-out "
                 "PATH, which writes the run's secret there, and add --secret-file PATH)")
    return line


def _deploy(args: argparse.Namespace, cfg: dict[str, dict[str, Any]], dep: Any, out: Path,
            spec: zsession.SessionSpec, err: Any, secret_file: str | None) -> int:
    """Run the deployment ``dep`` with its outputs in the claimed folder ``out``; the run's
    secret is in ``secret_file`` (None: in memory only)."""
    from cosim.cli import errors
    from cosim.cli.compiling import Compiling
    from cosim.deploy.coordinator import Interrupted
    from cosim.deploy.protocol import DeployError
    from cosim.net.zsession import SessionError

    args.out = str(out)
    dep.log_dir = out / "deploy"
    dep.coordinator.out = out  # partial outputs while it runs
    sig: Interrupts | None = None
    try:
        with _progress(args, err, dep.coordinator.dt) as progress, viz.live_deploy(args, err, cfg) as live:
            err.print(watch_line(dep.run_id, dep.endpoint, secret_file), soft_wrap=True, markup=False,
                      highlight=False)
            dep.coordinator.progress = progress
            dep.coordinator.on_status = live
            with Interrupts(dep.coordinator.interrupt) as sig:
                if not args.quiet:
                    where = (f"listening on {', '.join(spec.listen)}" if spec.listen
                             else f"connected to {', '.join(spec.connect)}")
                    err.print(f"run id [bold]{dep.run_id}[/], coordinator (in this process) {where}, "
                              f"{args.processes} agent process(es): {dep.assignment}", highlight=False)
                try:
                    with Compiling("cosim deploy", err, quiet=args.quiet) as shown:
                        dep.on_compile = shown  # the zygote's kernels
                        dep.start()
                    result = dep.run()
                finally:
                    dep.close()
                code = finish(result, args, err, also=lambda d: viz.write_files(d, args, err, result))
    except (DeployError, SessionError) as e:
        errors.error("cosim deploy", str(e))
        return (sig.code if sig else None) or errors.MIDDLEWARE
    except (KeyboardInterrupt, Interrupted) as e:
        errors.error("cosim deploy", str(e) or "interrupted again: left at once")
        return (sig.code if sig else None) or errors.INTERRUPTED
    return (sig.code if sig else None) or code


def _spec(args: argparse.Namespace) -> zsession.SessionSpec:
    """The coordinator's session from the zenoh flags: by default a router listening on a
    free port of 127.0.0.1; with ``--config``, ``--listen`` or ``--connect`` must say where
    the agent processes connect (they do not get the file). Bad flags: ConfigError."""
    from cosim.config import ConfigError
    from cosim.deploy.launch import agents_spec
    from cosim.deploy.protocol import DeployError

    spec = zsession.spec_from_args(args)
    if spec.config_file and not (spec.listen or spec.connect):
        raise ConfigError(f"--config {spec.config_file}: give --listen or --connect too (where the agent "
                          f"processes connect; they do not read the file)")
    zsession.check_spec(spec)
    if not (spec.listen or spec.connect):
        spec = dataclasses.replace(spec, listen=(zsession.loopback(zsession.free_port()),))
    try:
        agents_spec(spec)  # the agent processes can reach it
    except DeployError as e:
        raise ConfigError(str(e)) from None
    return spec


class _progress:
    """A rich progress bar as a (tick, total, wall) callback, or None with --quiet; the bar
    starts at the first tick (after the kernels compiled, which has its own)."""

    def __init__(self, args: argparse.Namespace, console: Any, dt: float) -> None:
        self.args = args
        self.console = console
        self.dt = dt
        self.bar: Any = None

    def __enter__(self) -> Any:
        if self.args.quiet:
            return None
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        bar = Progress(TextColumn("[bold]cosim deploy[/]"), BarColumn(),
                       TextColumn("{task.fields[simt]:>7.2f} s sim"),
                       TextColumn("RTF {task.fields[rtf]:>6.2f}"), TimeRemainingColumn(),
                       console=self.console)
        task = bar.add_task("deploy", total=1, simt=0.0, rtf=0.0)
        dt = self.dt

        def progress(tick: int, total: int, wall: float) -> None:
            if self.bar is None:
                self.bar = bar
                bar.start()
            bar.update(task, total=total, completed=tick, simt=tick * dt,
                       rtf=tick * dt / wall if wall > 0 else 0.0)

        return progress

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.stop()
