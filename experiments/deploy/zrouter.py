"""A zenoh router in a few lines of eclipse-zenoh, for where ``zenohd`` cannot be had.

It takes the flags of every ``cosim`` command's zenoh session (``--mode``, ``--listen``,
``--connect``, ``--config FILE``, ``--cfg KEY:VALUE``; default mode router, listening on
``tcp/127.0.0.1:7447``, multicast scouting off) and ``--connect-timeout S``: how long
opening keeps trying to reach the ``--connect`` endpoints, s; it fails past that (exit 3;
a flag or file that zenoh refuses: exit 2). Once its session is open (listening, and
connected to every ``--connect`` endpoint; endpoints of a ``--config`` file alone follow
the file's ``connect`` settings, by default a router opens at once and keeps trying in
the background) it prints one line starting ``zrouter: ready`` on stdout, then routes
until SIGTERM or SIGINT, closes its session and exits 0.

    python experiments/deploy/zrouter.py --listen tcp/127.0.0.1:7447 --connect tcp/198.18.0.10:7447
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import sys
from typing import Any

from cosim.config import ConfigError
from cosim.net import zsession


def _endpoints(conf: Any, key: str, mode: str) -> list[str]:
    """The endpoints of ``key`` (listen, connect) a zenoh configuration gives ``mode``."""
    value = json.loads(conf.get_json(f"{key}/endpoints"))
    return list(value.get(mode, []) if isinstance(value, dict) else value)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--connect-timeout", type=float, default=60.0, metavar="S",
                   help="how long opening keeps trying to reach the --connect endpoints, s (default 60)")
    zsession.add_zenoh_arguments(p, mode="router", listen=True, connect=False)
    args = p.parse_args(argv)
    if args.connect_timeout <= 0:
        p.error(f"--connect-timeout must be > 0, got {args.connect_timeout:g}")
    spec = dataclasses.replace(zsession.spec_from_args(args), connect_timeout_s=args.connect_timeout)
    # block the signals before zenoh starts its threads (they inherit the mask), so that
    # they reach sigwait below and nothing else
    stop = {signal.SIGINT, signal.SIGTERM}
    signal.pthread_sigmask(signal.SIG_BLOCK, stop)
    try:
        conf = spec.config()
        session = zsession.open_session(spec)
    except ConfigError as e:  # a flag's value or the file that zenoh refuses
        print(f"zrouter: {e}", file=sys.stderr)
        return 2
    except zsession.SessionError as e:
        print(f"zrouter: {e}", file=sys.stderr)
        return 3
    try:
        print(f"zrouter: ready (zid {session.info.zid()}, mode {spec.mode}, listening on "
              f"{_endpoints(conf, 'listen', spec.mode)}, connect {_endpoints(conf, 'connect', spec.mode)})",
              flush=True)
        signal.sigwait(stop)
    finally:
        session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
