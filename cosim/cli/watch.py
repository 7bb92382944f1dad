"""``cosim watch RUN_ID [zenoh flags]``: a live table of a running deployment.

Subscribes to ``cosim/<run_id>/status/*`` (each process's JSON status, every
``deploy.status_interval_s`` of simulated time) and ``cosim/<run_id>/agents/*/state``
(the agents' latest beacons, decoded from the wire format), and shows agents,
links, estimates and packet counters until the coordinator says the run is over.

With the run's secret (``--secret-file``) it shows only what is authentic (what
is not is counted); without it, it cannot tell a forged message from a real one
and says so above the table: anyone who can publish on the run's keys can then
put anything in it.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import queue
import time
from typing import Any

import numpy as np

from cosim.cli import errors
from cosim.deploy import protocol as P
from cosim.net import auth, wire, zsession


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_id", metavar="RUN_ID", help="the run to watch (its coordinator prints it)")
    p.add_argument("--refresh", type=float, default=4.0, metavar="HZ", help="table refreshes per second")
    p.add_argument("--idle-timeout", type=float, default=30.0, metavar="S",
                   help="give up after this long without any message, s (default 30)")
    p.add_argument("--once", action="store_true", help="print one table as soon as every process has reported")
    auth.add_secret_arguments(p, what="to show only authentic messages (without it what is shown is unverified)")
    zsession.add_zenoh_arguments(p, mode="client", listen=False, connect=True)


UNVERIFIED = "UNVERIFIED: no --secret-file, so anything below may be forged"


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
            if len(body) == wire.BEACON.size:  # only the layout and the key: time is not checked here
                rec = np.frombuffer(body, dtype=wire.BEACON_DTYPE)[0]
                ok = (rec["magic"] == wire.MAGIC and rec["version"] == wire.VERSION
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

    def table(self) -> Any:
        from rich.console import Group
        from rich.table import Table

        coord = self.status.get("coordinator", {})
        title = f"cosim/{self.keys.run_id}"
        if coord:
            title += (f"  window {coord.get('window')}/{coord.get('windows')}"
                      f"  t = {coord.get('tick', 0) * coord.get('dt', 0.0):.2f} s"
                      f"  live {coord.get('live')}" + (f"  lost {[x['proc'] for x in coord['lost']]}"
                                                       if coord.get("lost") else "")
                      + ("  DONE" if self.done else ""))
        agents = Table(title=title, show_lines=False)
        for h in ("agent", "proc", "t (s)", "x (m)", "y (m)", "|v| (m/s)", "links", "r_hat (m)",
                  "P_out est", "recv", "stale"):
            agents.add_column(h, justify="right")
        procs = Table(title="packets per process")
        for h in ("proc", "tick", "sent", "delivered", "lost", "late", "rejected", "windows", "wait (s)"):
            procs.add_column(h, justify="right")
        rows = []
        for p, st in sorted(self.status.items()):
            if p == "coordinator":
                continue
            for a in st.get("agents", []):
                lk = a.get("links", [])
                rh = f"{np.mean([x[1] for x in lk]):.1f}" if lk else "-"
                po = f"{np.mean([x[2] for x in lk]):.3f}" if lk else "-"
                s = self.states.get(int(a["id"]))
                t = f"{s[1]:.3f}" if s else f"{st.get('t', 0.0):.3f}"
                rows.append((int(a["id"]), [str(a["id"]), p, t, f"{a['x']:.1f}", f"{a['y']:.1f}",
                                            f"{np.hypot(a['vx'], a['vy']):.2f}", str(len(lk)), rh, po,
                                            str(a.get("received", "")), str(a.get("stale", ""))]))
            pk = st.get("packets", {})
            sy = st.get("sync", {})
            procs.add_row(p, str(st.get("tick")), str(pk.get("sent")), str(pk.get("delivered")),
                          str(pk.get("lost")), str(pk.get("late")), str(pk.get("rejected")),
                          str(sy.get("windows")), f"{sy.get('wait_s', 0.0):.2f}")
        for _, r in sorted(rows):
            agents.add_row(*r)
        if not self.verified:
            from rich.text import Text

            return Group(Text(UNVERIFIED, style="bold red"), agents, procs)
        return Group(agents, procs)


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
    period = min(1.0 / args.refresh, args.idle_timeout)
    last_msg = time.monotonic()
    try:
        z_ctx = zsession.open_session(spec)
    except zsession.SessionError as e:
        return errors.fail("cosim watch", str(e), errors.MIDDLEWARE)
    with z_ctx as z:
        subs = [z.declare_subscriber(view.keys.status("*"), zsession.queue_handler(q, "status")),
                z.declare_subscriber(view.keys.state("*"), zsession.queue_handler(q, "state"))]
        try:
            with Live(view.table(), console=Console(), refresh_per_second=args.refresh, transient=args.once) as live:
                while not view.done:
                    try:
                        view.feed(q.get(timeout=period))
                        last_msg = time.monotonic()
                        zsession.drain(q, view.feed, 10_000)
                    except queue.Empty:
                        if time.monotonic() - last_msg > args.idle_timeout:
                            errors.error("cosim watch", f"nothing from run {args.run_id!r} for {args.idle_timeout:g} s")
                            return errors.FAILED
                    live.update(view.table())
                    if args.once and len(view.status) > 1:
                        break
            if args.once:
                Console().print(view.table())
        except KeyboardInterrupt:
            return errors.INTERRUPTED
        finally:
            for s in subs:
                s.undeclare()
    return errors.OK
