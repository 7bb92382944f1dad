"""The ``cosim`` command: one subcommand per module, each with its own flags.

Bad input is refused here in one way for every command: a flag argparse cannot
read, and any :class:`~cosim.config.ConfigError` a command raises before it runs,
give one line on stderr (:func:`cosim.cli.errors.error`) and exit code 2
(:mod:`cosim.cli.errors`). A Ctrl-C that no command handles (one while ``cosim`` is still
importing its modules, or reading its configuration) is one line too, exit code 130:
nothing heavy is imported before :func:`main` is running, so that it can catch it.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import sys
from collections.abc import Sequence
from typing import NoReturn

from cosim.cli import errors

#: subcommand -> (module, one-line help); each module has add_arguments(p) and run(args) -> int
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("cosim.cli.run", "run a scenario (the paper's by default) and write its outputs"),
    "config": ("cosim.cli.config", "print the resolved configuration, or every key with --keys"),
    "radio": ("cosim.cli.radio", "print the paper's channel reference numbers and draw Fig. 1 and 2"),
    "sweep": ("cosim.cli.sweep", "run a configuration (the paper's by default) over a grid of keys and seeds, "
              "in parallel, resumable"),
    "report": ("cosim.cli.report", "redraw a sweep's aggregate and figures from its results.csv; "
               "--html: one self-contained report.html of a run or a sweep"),
    "export": ("cosim.cli.export", "write run.mcap (--mcap) and the formation movie (--animate) of a run folder"),
    "deploy": ("cosim.cli.deploy", "run a scenario on P agent processes over zenoh (loopback) and write its outputs"),
    "coordinator": ("cosim.cli.coordinator", "coordinate a deployment whose agent processes run elsewhere"),
    "agent": ("cosim.cli.agent", "one agent process of a deployment (joins a coordinator)"),
    "watch": ("cosim.cli.watch", "live table of a running deployment's agents, links and packets"),
}


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (no usage block) and exit 2."""

    def error(self, message: str) -> NoReturn:
        errors.error(self.prog, f"{message} (see {self.prog} --help)")
        self.exit(errors.BAD_INPUT)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="cosim",
        description="Co-simulate extremum-seeking cooperative control over an emulated radio.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (module, help_) in COMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_)
        importlib.import_module(module).add_arguments(p)
        p.set_defaults(_module=module)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; its exit code (see :mod:`cosim.cli.errors`). ``argv`` None: this
    process's command line, and it exits next."""
    try:
        return _main(argv)
    except KeyboardInterrupt:  # Ctrl-C before a command's own handling (importing, reading the configuration)
        errors.error("cosim", "interrupted (SIGINT)")
        return errors.INTERRUPTED


def _main(argv: Sequence[str] | None) -> int:
    from cosim.config import ConfigError

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help (0) or a flag argparse refused (2, printed)
        return e.code if isinstance(e.code, int) else errors.BAD_INPUT
    try:
        code: int = importlib.import_module(args._module).run(args)
    except ConfigError as e:
        errors.error(f"cosim {args.command}", str(e))
        return errors.BAD_INPUT
    if argv is None:
        # the process exits next: without this its last collection walks numba's object graph,
        # 0.5 to 2 s on a loaded machine, which an agent process's exit bound has to include
        gc.freeze()
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
