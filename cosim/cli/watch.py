"""``cosim watch RUN_ID [zenoh flags]``: a live table of a running deployment.

Subscribes to ``cosim/<run_id>/status/*`` (each process's JSON status, every
``deploy.status_interval_s`` of simulated time) and ``cosim/<run_id>/agents/*/state``
(the agents' latest beacons, decoded from the wire format), and shows agents,
links, estimates and packet counters until the coordinator says the run is over.

With the run's secret (``--secret-file``) it shows only what is authentic (what
is not is counted); without it, it cannot tell a forged message from a real one
and says so above the table: anyone who can publish on the run's keys can then
put anything in it.

On a terminal the table is redrawn in place (rich's Live); when stdout is a pipe or
a file it prints plain lines instead, the coordinator's and each process's as they
change (at most ``--refresh`` times a second), and the table once at the end.
``--once`` prints the table once every live process of the run (the coordinator's
status names them) has reported.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import queue
import shlex
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from cosim.cli import errors
from cosim.deploy import protocol as P
from cosim.net import auth, wire, zsession


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_id", metavar="RUN_ID", help="the run to watch (its coordinator prints it)")
    p.add_argument("--refresh", type=float, default=4.0, metavar="HZ",
                   help="table refreshes per second (stdout not a terminal: prints of the lines that changed)")
    p.add_argument("--idle-timeout", type=float, default=30.0, metavar="S",
                   help="give up after this long without any message, s (default 30)")
    p.add_argument("--once", action="store_true",
                   help="print one table as soon as every live process of the run has reported")
    auth.add_secret_arguments(p, what="to show only authentic messages (without it what is shown is unverified)")
    zsession.add_zenoh_arguments(p, mode="client", listen=False, connect=True)


UNVERIFIED = "UNVERIFIED: no --secret-file, so anything below may be forged"
#: the columns of the table of processes (and the fields of their plain lines)
PROC_COLUMNS = ("proc", "tick", "sent", "delivered", "lost", "late", "rejected", "windows", "wait (s)")
#: the width of the tables when stdout is not a terminal, characters
PLAIN_WIDTH = 160


def command(run_id: str, endpoint: str, secret_file: str | None) -> str:
    """The ``cosim watch`` line to paste for run ``run_id`` whose router is at ``endpoint``
    (shell-quoted; what ``cosim deploy`` and ``cosim coordinator`` print)."""
    return shlex.join(["cosim", "watch", run_id, "--connect", endpoint,
                       *(["--secret-file", secret_file] if secret_file else [])])


class View:
    """What the watcher knows of a run (fed by :meth:`feed`, shown by :meth:`table`);
    ``secret``: the run's, to check every message (None: shown unverified)."""

    def __init__(self, run_id: str, secret: bytes | None = None) -> None:
        self.keys = zsession.Keys(run_id)
        self.run = wire.run_hash(run_id)
        self.auth = auth.RunAuth(secret, run_id) if secret is not None else None
        self._chans: dict[str, auth.Channel] = {}
        self.status: dict[str, dict[str, Any]] = {}
        self.states: dict[int, tuple[float, ...]] = {}
        self.rejected: dict[str, int] = {}
        self.done = False

    @property
    def verified(self) -> bool:
        return self.auth is not None

    def _channel(self, kind: str, key: str) -> auth.Channel | None:
        """The channel of a key of the run (None without the secret: tags are not checked)."""
        if self.auth is None:
            return None
        ch = self._chans.get(key)
        if ch is None:
            ch = self._chans[key] = self.auth.channel(kind, key)
        return ch

    def _open(self, kind: str, key: str, payload: bytes) -> bytes | None:
        ch = self._channel(kind, key)
        body = ch.open(payload) if ch is not None else payload[:-auth.TAG_SIZE] if len(payload) >= auth.TAG_SIZE \
            else None
        if body is None:
            wire.count(self.rejected, "mac")
        return body

    def feed(self, item: zsession.Item) -> None:
        """Take one message (total: anything that fails a check is counted by reason)."""
        tag, key, payload, _ = item
        if tag == "state":
            sender = wire.key_sender(key)
            if sender is None or key != self.keys.state(sender):
                wire.count(self.rejected, "sender")
                return
            body = self._open("state", key, payload)
            if body is None:
                return
            lay = {wire.PLANAR.record_size: wire.PLANAR, wire.SPACE.record_size: wire.SPACE}.get(len(body))
            if lay is not None:  # only the layout (a planar run's, or one in space) and the key: time is not checked
                rec = np.frombuffer(body, dtype=lay.dtype(False))[0]
                ok = (rec["magic"] == wire.MAGIC and rec["version"] == wire.VERSION and rec["kind"] == lay.kind
                      and rec["run"] == self.run and int(rec["sender"]) == sender)
                if ok:
                    vals = tuple(float(rec[k]) for k in ("tick", "t_send", "x", "y", "vx", "vy"))
                    if all(np.isfinite(vals)):
                        self.states[sender] = vals
                        return
            wire.count(self.rejected, "state")
        elif tag == "status":
            who = key.rsplit("/", 1)[-1]
            if key != self.keys.status(who):
                wire.count(self.rejected, "status")
                return
            ch = self._channel("status", key)
            if ch is None and len(payload) < auth.TAG_SIZE:
                wire.count(self.rejected, "mac")
                return
            msg = P.open_msg(ch, payload, ("coordinator",) if who == "coordinator" else ("status",),
                             self.rejected)
            if msg is None:
                return
            if str(msg["proc"]) != who:
                wire.count(self.rejected, "status")
                return
            self.status[who] = msg
            if who == "coordinator" and msg["done"]:
                self.done = True

    def waiting_for(self) -> list[str] | None:
        """The live processes of the run (the coordinator's status names them) that have
        not reported yet; None before the coordinator's status."""
        coord = self.status.get("coordinator")
        return None if coord is None else [str(p) for p in coord["live"] if str(p) not in self.status]

    def headline(self) -> str:
        """The run, and where it is by the coordinator's status."""
        out = f"cosim/{self.keys.run_id}"
        coord = self.status.get("coordinator")
        if coord:
            out += (f"  window {coord['window']}/{coord['windows']}  t = {coord['tick'] * coord['dt']:.2f} s"
                    f"  live {coord['live']}" + (f"  lost {[x['proc'] for x in coord['lost']]}" if coord["lost"] else "")
                    + ("  DONE" if self.done else ""))
        return out

    def proc_rows(self) -> list[list[str]]:
        """One row of :data:`PROC_COLUMNS` per agent process, by process id."""
        rows = []
        for p, st in sorted(self.status.items(), key=lambda kv: int(kv[0]) if kv[0].isdigit() else -1):
            if p == "coordinator":
                continue
            pk, sy = st["packets"], st["sync"]
            rows.append([p, str(st["tick"]), *(str(pk.get(k)) for k in ("sent", "delivered", "lost", "late", "rejected")),
                         str(sy.get("windows")), f"{sy.get('wait_s', 0.0):.2f}"])
        return rows

    def lines(self) -> dict[str, str]:
        """What the table says as plain lines, by who said it (``coordinator``, a process id)."""
        out = {"unverified": UNVERIFIED} if not self.verified else {}
        out["coordinator"] = self.headline()
        for row in self.proc_rows():
            out[row[0]] = "  ".join(f"{h} {v}" for h, v in zip(PROC_COLUMNS, row, strict=True))
        return out

    def table(self) -> Any:
        from rich.console import Group
        from rich.table import Table

        agents = Table(title=self.headline(), show_lines=False)
        for h in ("agent", "proc", "t (s)", "x (m)", "y (m)", "|v| (m/s)", "links", "r_hat (m)",
                  "P_out est", "recv", "stale"):
            agents.add_column(h, justify="right")
        procs = Table(title="packets per process")
        for h in PROC_COLUMNS:
            procs.add_column(h, justify="right")
        for r in self.proc_rows():
            procs.add_row(*r)
        rows = []
        for p, st in self.status.items():
            if p == "coordinator":
                continue
            for a in st["agents"]:
                lk = a["links"]
                rh = f"{np.mean([x[1] for x in lk]):.1f}" if lk else "-"
                po = f"{np.mean([x[2] for x in lk]):.3f}" if lk else "-"
                s = self.states.get(int(a["id"]))
                t = f"{s[1]:.3f}" if s else f"{st['t']:.3f}"
                rows.append((int(a["id"]), [str(a["id"]), p, t, f"{a['x']:.1f}", f"{a['y']:.1f}",
                                            f"{np.hypot(a['vx'], a['vy']):.2f}", str(len(lk)), rh, po,
                                            str(a.get("received", "")), str(a.get("stale", ""))]))
        for _, r in sorted(rows):
            agents.add_row(*r)
        if not self.verified:
            from rich.text import Text

            return Group(Text(UNVERIFIED, style="bold red"), agents, procs)
        return Group(agents, procs)


class Lines:
    """The plain output (stdout is not a terminal): each of :meth:`View.lines` that
    changed since it was last printed, at most every ``period`` s (and once the run is
    over)."""

    def __init__(self, view: View, console: Any, period: float) -> None:
        self.view = view
        self.console = console
        self.period = period
        self._shown: dict[str, str] = {}
        self._due = 0.0

    def __call__(self) -> None:
        now = time.monotonic()
        if now < self._due and not self.view.done:
            return
        self._due = now + self.period
        for who, line in self.view.lines().items():
            if self._shown.get(who) != line:
                self._shown[who] = line
                self.console.print(line, markup=False, highlight=False, soft_wrap=True)


def follow(view: View, q: queue.SimpleQueue[zsession.Item], args: argparse.Namespace,
           show: Callable[[], None]) -> int:
    """Feed ``view`` from ``q`` until the coordinator says the run is over (``--once``:
    until every live process has reported, saying on stderr which it waits for),
    calling ``show`` after each batch of messages and every 1/``--refresh`` s; the exit code."""
    period = min(1.0 / args.refresh, args.idle_timeout)
    last_msg = time.monotonic()
    waiting: list[str] | None = None
    while not view.done:
        try:
            view.feed(q.get(timeout=period))
            last_msg = time.monotonic()
            zsession.drain(q, view.feed, 10_000)
        except queue.Empty:
            if time.monotonic() - last_msg > args.idle_timeout:
                errors.error("cosim watch", f"nothing from run {args.run_id!r} for {args.idle_timeout:g} s")
                return errors.FAILED
        show()
        if args.once:
            missing = view.waiting_for()
            if missing == []:
                break
            if missing and missing != waiting:
                errors.note("cosim watch", f"waiting for process(es) {', '.join(missing)} to report")
            waiting = missing
    return errors.OK


def _stdout() -> Any:
    """stdout's console: a terminal's, else (a pipe, a file: no width of its own) one
    :data:`PLAIN_WIDTH` wide (rich would cut the tables' columns to $COLUMNS or 80)."""
    from rich.console import Console

    out = Console()
    return out if out.is_terminal else Console(width=PLAIN_WIDTH)


def run(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.live import Live

    from cosim.config import ConfigError

    err = Console(stderr=True)
    zsession.check_run_id(args.run_id, "RUN_ID")
    for flag, value in (("--refresh", args.refresh), ("--idle-timeout", args.idle_timeout)):
        if not (value > 0 and math.isfinite(value)):
            raise ConfigError(f"{flag} must be a finite number > 0, got {value!r}")
    try:
        got = auth.secret_from_args(args)
    except auth.SecretError as e:
        raise ConfigError(str(e)) from None
    # reaching the router counts against the idle timeout too: it is the wait for the first message
    spec = dataclasses.replace(zsession.spec_from_args(args), connect_timeout_s=args.idle_timeout)
    zsession.check_spec(spec)
    view = View(args.run_id, got[0] if got else None)
    if not view.verified:
        err.print(f"[bold red]cosim watch:[/] {UNVERIFIED} (give the run's secret file to check)", highlight=False)
    q: queue.SimpleQueue[zsession.Item] = queue.SimpleQueue()
    try:
        z_ctx = zsession.open_session(spec)
    except zsession.SessionError as e:
        return errors.fail("cosim watch", str(e), errors.MIDDLEWARE)
    out = _stdout()
    with z_ctx as z:
        subs = [z.declare_subscriber(view.keys.status("*"), zsession.queue_handler(q, "status")),
                z.declare_subscriber(view.keys.state("*"), zsession.queue_handler(q, "state"))]
        try:
            if out.is_terminal:
                with Live(view.table(), console=out, refresh_per_second=args.refresh, transient=args.once) as live:
                    code = follow(view, q, args, lambda: live.update(view.table()))
            else:
                code = follow(view, q, args, (lambda: None) if args.once else Lines(view, out, 1.0 / args.refresh))
            if code == errors.OK and (args.once or not out.is_terminal):
                out.print(view.table())
        except KeyboardInterrupt:
            return errors.INTERRUPTED
        finally:
            for s in subs:
                s.undeclare()
    return code
