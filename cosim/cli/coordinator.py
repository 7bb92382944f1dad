"""``cosim coordinator [CONFIG] --run-id RUN --out DIR [--secret-file PATH] [--processes P] [zenoh flags]``:
the coordinator of a deployment whose agent processes (``cosim agent``) run elsewhere; without a
secret file it makes a fresh one, ``DIR/secret`` (mode 600), for them. Once it listens it prints the
``cosim agent`` lines to paste (the agents split as ``cosim deploy -P P`` splits them) and the
``cosim watch`` line."""

from __future__ import annotations

import argparse
import signal
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import Any

from cosim.cli.run import add_config_arguments
from cosim.net import auth, zsession


def add_deploy_arguments(p: argparse.ArgumentParser) -> None:
    """Flags shared by ``cosim coordinator`` and ``cosim deploy``."""
    p.add_argument("--out", default=None, help="output folder (default: a fresh folder under runs/)")
    p.add_argument("--force", action="store_true",
                   help="write into --out even when it holds other outputs (they are overwritten)")
    p.add_argument("--run-id", default=None, help="the run's id, the key chunk in cosim/<run_id>/** "
                   "(default: the time and 4 random hex digits)")
    p.add_argument("--realtime", nargs="?", type=float, const=1.0, default=None, metavar="FACTOR",
                   help="pace simulated time at FACTOR times the wall clock (default 1: real time)")
    p.add_argument("--lookahead-ms", type=float, default=None, metavar="MS",
                   help="synchronization window, ms: at most the smallest packet delay (deploy.lookahead_ms; "
                        "default: that delay, at least one tick)")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no table")
    p.add_argument("--no-figures", action="store_true", help="do not draw the figures")


#: the protocols whose address is HOST:PORT (zenoh's locators ``proto/address[?meta][#config]``)
class Interrupts:
    """SIGINT and SIGTERM while a deployment runs (``with Interrupts(coord.interrupt)``,
    installed by the commands only, restored on exit). The first asks the coordinator to
    stop and gather what the agent processes have (``stop(reason)``); a second raises
    :class:`KeyboardInterrupt` (leave at once: the partial outputs last written stay);
    any later one is ignored while leaving. :attr:`code` is the exit code: 130 after
    SIGINT, 143 after SIGTERM, None without a signal."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, stop: Callable[[str], None]) -> None:
        self.stop = stop
        self.signum: int | None = None
        self.count = 0
        self._old: dict[int, Any] = {}

    @property
    def code(self) -> int | None:
        return None if self.signum is None else 128 + self.signum

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.count += 1
        if self.count == 1:
            self.signum = signum
            self.stop(f"interrupted ({signal.Signals(signum).name})")
        elif self.count == 2:
            raise KeyboardInterrupt

    def __enter__(self) -> Interrupts:
        for s in self.SIGNALS:
            self._old[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_config_arguments(p)
    add_deploy_arguments(p)
    p.add_argument("--processes", "-P", type=int, default=None, metavar="P",
                   help="the agent processes the printed cosim agent lines split the agents into, as cosim "
                        "deploy does (default: the fewest the scenario allows: one, and one of its own for "
                        "each agent with a crash fault or external); any split that hosts every agent once "
                        "is accepted")
    auth.add_secret_arguments(p, what="which every agent process must hold (default: a fresh one in "
                                       "OUT/secret, mode 600)")
    zsession.add_zenoh_arguments(p, mode="router", listen=True, connect=False)


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from cosim.cli import errors
    from cosim.cli.run import announce, claim_out, load_config
    from cosim.config import ConfigError
    from cosim.deploy.coordinator import Coordinator, default_run_id
    from cosim.outputs.outdir import OutDirRefused

    err = Console(stderr=True)
    cfg = load_config(args)
    if args.run_id is not None:
        zsession.check_run_id(args.run_id, "--run-id")
    run_id = args.run_id or default_run_id()
    try:
        got = auth.secret_from_args(args)
    except auth.SecretError as e:
        raise ConfigError(str(e)) from None
    spec = zsession.spec_from_args(args)
    zsession.check_spec(spec)
    from cosim import config
    from cosim.deploy import placement

    run = config.spec(cfg)
    suggested = placement.of_config(run, 1 if args.processes is None else args.processes)
    # every flag is checked here (bad input: exit 2); nothing is opened yet
    coord = Coordinator(run, run_id, spec, realtime=args.realtime, lookahead_ms=args.lookahead_ms,
                        log=(lambda m: None) if args.quiet else (lambda m: err.print(m, highlight=False)),
                        secret=got[0] if got else None)
    announce(args, cfg)
    try:
        lock = claim_out(args, cfg)
    except OutDirRefused as e:
        return errors.fail("cosim coordinator", e)
    with lock:
        return _coordinate(args, coord, lock.path, got, spec, err, suggested)


def start_lines(run_id: str, spec: zsession.SessionSpec, secret_file: str, assignment: list[list[int]]) -> str:
    """What ``cosim coordinator`` prints once it listens: a ``cosim agent`` line to paste for
    each process of ``assignment`` (its agents), connecting where the coordinator's session
    ``spec`` is reached, and the ``cosim watch`` line."""
    from cosim.cli import agent, watch
    from cosim.deploy.launch import agents_spec
    from cosim.deploy.protocol import DeployError

    try:
        ends = agents_spec(spec).connect
        where = f"listening on {', '.join(spec.listen)}" if spec.listen else f"connected to {', '.join(spec.connect)}"
    except DeployError:  # --config alone: the endpoints are in the file
        ends, where = ("ENDPOINT",), f"on the endpoints of --config {spec.config_file}"
    wild = [e for e in spec.listen if e not in ends]  # 0.0.0.0 or [::], reached here as loopback
    lines = [f"run id {run_id}, {where}: start the agent processes with"
             + (" (from another machine, with this machine's address instead of loopback)" if wild else "")]
    lines += [f"  {agent.command(run_id, a, ends, secret_file)}" for a in assignment]
    lines += ["and watch the run with", f"  {watch.command(run_id, ends[0], secret_file)}"]
    return "\n".join(lines)


def _coordinate(args: argparse.Namespace, coord: Any, out: Path, got: tuple[bytes, str | None] | None,
                spec: zsession.SessionSpec, err: Any, suggested: list[list[int]]) -> int:
    """Run the coordinator ``coord`` with its outputs in the claimed folder ``out``; ``suggested``:
    the agents of each process to print a ``cosim agent`` line for."""
    from cosim.cli import errors
    from cosim.deploy.coordinator import Interrupted
    from cosim.deploy.protocol import DeployError
    from cosim.net.zsession import SessionError

    run_id = coord.keys.run_id
    coord.out = out  # partial outputs while it runs
    args.out = str(out)
    if got is not None and got[1] is not None:
        secret_file = got[1]
    else:  # a fresh secret, in a file of the owner's alone, for the agent processes to be given
        coord.out.mkdir(parents=True, exist_ok=True)
        secret_file = str(auth.write_secret_file(coord.out / "secret", coord.secret))
        err.print(f"the run's secret is in {secret_file} (mode 600): every agent process needs it (copy it to "
                  f"other machines by a safe way, e.g. scp, never in the clear)", highlight=False)
    coord.secret_file = secret_file
    sig = Interrupts(coord.interrupt)
    try:
        with sig:
            with coord:
                err.print(start_lines(run_id, spec, secret_file, suggested), soft_wrap=True, markup=False,
                          highlight=False)
                result = coord.run()
            code = finish(result, args, err)
    except (DeployError, SessionError) as e:
        errors.error("cosim coordinator", str(e))
        return sig.code or errors.MIDDLEWARE
    except (KeyboardInterrupt, Interrupted) as e:
        errors.error("cosim coordinator", str(e) or "interrupted again: left at once")
        return sig.code or errors.INTERRUPTED
    return sig.code or code


def finish(result: Any, args: argparse.Namespace, err: Any, also: Callable[[Path], object] | None = None) -> int:
    """Write the outputs of a deployed run (then ``also(folder)``) as ``cosim run`` does, into
    a fallback folder when they cannot be written where asked
    (:func:`cosim.outputs.run_folder.write_outputs`), and print its table; 0 if it is
    complete, else 1 (it stopped early, e.g. an agent process was lost, or the outputs are
    not where asked)."""
    from rich.console import Console

    from cosim.cli import errors
    from cosim.cli.run import print_table
    from cosim.outputs.run_folder import fresh_dir, write_outputs

    out = Path(args.out) if args.out else fresh_dir()
    written = write_outputs(out, result, figures=not args.no_figures, also=also, prefix=f"cosim-{args.command}-")
    if written.path is not None and not args.quiet:
        print_table(result.summary, written.path, Console())
        lost = result.summary.get("deploy", {}).get("lost_agents", [])
        for x in lost:
            Console(stderr=True).print(f"lost process {x['proc']} (agents {x['agents']}) at "
                                       f"t = {x['sim_time_s']:.3f} s: {x['reason']}", highlight=False)
    if written.error is not None:
        return errors.fail(f"cosim {args.command}", written.message(out), errors.FAILED)
    return errors.OK if result.summary["complete"] else errors.FAILED
