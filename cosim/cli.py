"""The ``cosim`` command: one subcommand per module, each with its own flags."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

#: subcommand -> (module, one-line help); each module has add_arguments(p) and run(args) -> int
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("cosim.run_cmd", "run a scenario (the paper's by default) and write its outputs"),
    "config": ("cosim.config_cmd", "print the resolved configuration, or every key with --keys"),
    "radio": ("cosim.radio_cmd", "print the paper's channel reference numbers and draw Fig. 1 and 2"),
    "sweep": ("cosim.sweep_cmd", "run a configuration over a grid of keys and seeds, in parallel, resumable"),
    "report": ("cosim.report_cmd", "redraw a sweep's aggregate and figures from its results.csv; "
               "--html: one self-contained report.html of a run or a sweep"),
    "export": ("cosim.export_cmd", "write run.mcap (--mcap) and the formation movie (--animate) of a run folder"),
    "deploy": ("cosim.deploy_cmd", "run a scenario on P agent processes over zenoh (loopback) and write its outputs"),
    "coordinator": ("cosim.coordinator_cmd", "coordinate a deployment whose agent processes run elsewhere"),
    "agent": ("cosim.agent_cmd", "one agent process of a deployment (joins a coordinator)"),
    "watch": ("cosim.watch_cmd", "live table of a running deployment's agents, links and packets"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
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
    parser = build_parser()
    args = parser.parse_args(argv)
    code: int = importlib.import_module(args._module).run(args)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
