"""``cosim agent --agents 3,4 --run-id RUN --secret-file PATH [zenoh flags]``: one agent process of a
deployment (the secret file is the coordinator's, or ``$COSIM_SECRET_FILE``)."""

from __future__ import annotations

import argparse

from cosim.net import auth, zsession


def _agents(text: str) -> list[int]:
    """``3,4`` or ``0-4`` (or both, ``0-2,5``) as agent ids; argparse reports a bad one."""
    out: list[int] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part[1:]:
                a, b = part.split("-", 1)
                lo, hi = int(a), int(b)
                if hi < lo:
                    raise ValueError(part)
                out += list(range(lo, hi + 1))
            elif part:
                out.append(int(part))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected agent ids or ranges, e.g. 3,4 or 0-4, got {text!r}") from None
    return out


def ids_text(agents: list[int]) -> str:
    """Agent ids as ``--agents`` takes them, runs as ranges: ``0-4``, ``0-2,5`` (the inverse of :func:`_agents`)."""
    runs: list[list[int]] = []
    for a in sorted(agents):
        if runs and a == runs[-1][1] + 1:
            runs[-1][1] = a
        else:
            runs.append([a, a])
    return ",".join(str(lo) if lo == hi else f"{lo}-{hi}" for lo, hi in runs)


def command(run_id: str, agents: list[int], connect: tuple[str, ...], secret_file: str) -> str:
    """The ``cosim agent`` line to paste (shell-quoted) for a process hosting ``agents`` of
    run ``run_id`` whose coordinator is reached at ``connect`` (what ``cosim coordinator`` prints)."""
    import shlex

    return shlex.join(["cosim", "agent", "--run-id", run_id, "--agents", ids_text(agents),
                       *(x for e in connect for x in ("--connect", e)), "--secret-file", secret_file])


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--agents", required=True, type=_agents, metavar="IDS",
                   help="the agents this process hosts: comma-separated ids or ranges, e.g. 3,4 or 0-4")
    p.add_argument("--run-id", required=True, help="the run to join (the coordinator's --run-id)")
    p.add_argument("--startup-timeout", type=float, default=120.0, metavar="S",
                   help="longest wait for the coordinator's start, s (default 120)")
    p.add_argument("--life", type=int, default=0, metavar="L",
                   help="a new life of a process whose agent crashed (started by the coordinator's "
                        "launcher, or by hand when the coordinator asks for it; default 0)")
    p.add_argument("--quiet", action="store_true", help="no messages on stderr")
    auth.add_secret_arguments(p, what="the coordinator's (it prints where it is)", fd=True)
    zsession.add_zenoh_arguments(p, mode="client", listen=False, connect=True)


def run(args: argparse.Namespace) -> int:
    from cosim.config import ConfigError
    from cosim.deploy.agent import AgentProcess
    from cosim.deploy.serve import serve

    zsession.check_run_id(args.run_id, "--run-id")
    spec = zsession.spec_from_args(args)
    zsession.check_spec(spec)
    AgentProcess.check_args(args.agents, args.startup_timeout, args.life)
    try:
        got = auth.secret_from_args(args)
    except auth.SecretError as e:
        raise ConfigError(str(e)) from None
    if got is None:
        raise ConfigError(f"no secret: give --secret-file PATH (the coordinator's secret file, which it prints) "
                          f"or set {auth.SECRET_FILE_ENV}")
    # every flag is checked here (bad input: exit 2); the session opens in serve()
    return serve(args.agents, args.run_id, spec, got[0], args.startup_timeout, args.life, args.quiet)
