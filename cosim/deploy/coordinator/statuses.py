"""The agent processes' statuses as the coordinator takes them: each newer than its
sender's last, from the instance admitted as it. A status is its sender's proof of
life, the run's progress, a sample of the partial outputs and, once, the warning that
a process cannot keep real time."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from cosim.deploy.coordinator.bus import Bus
from cosim.deploy.coordinator.partial import Partial
from cosim.deploy.coordinator.plan import Log, Plan
from cosim.deploy.coordinator.roster import Roster
from cosim.deploy.coordinator.windows import Windows

OnStatus = Callable[[int, dict[str, Any]], None]  #: (process, its status message)


class Statuses:
    """Takes the statuses of ``roster``'s processes from ``bus``: ``windows`` hears of
    the tick reached, ``partial`` files the samples, ``on_status`` (None: no one) hears
    of each status taken."""

    def __init__(self, plan: Plan, bus: Bus, roster: Roster, windows: Windows, partial: Partial,
                 say: Log) -> None:
        self.plan = plan
        self.bus = bus
        self.roster = roster
        self.windows = windows
        self.partial = partial
        self.say = say
        self.on_status: OnStatus | None = None
        self._warned: set[int] = set()  # processes said to be too slow for real time

    def take(self, key: str, payload: bytes) -> None:
        """A process's status: newer than its last, from the instance admitted as it."""
        bus = self.bus
        p, msg = bus.open_msg("status", key, payload, frozenset({"status"}))
        if p is None or msg is None:
            return
        sender = self.roster.get(p)
        if sender is None or not self.roster.is_from(msg, p):
            bus.count("control")
        elif msg["beat"] <= sender.status_beat:
            bus.count("seq")  # a replay: it proves nothing about the process now
        else:
            sender.status, sender.status_beat = msg, msg["beat"]
            sender.last_seen = time.monotonic()
            self._warn_slow(p, msg["sync"])
            self.windows.saw_tick(msg["tick"])
            self.partial.keep_sample(sender.agents, msg)
            if self.on_status is not None:
                self.on_status(p, msg)

    def _warn_slow(self, p: int, sync: dict[str, Any]) -> None:
        """Once per process: the warning that it cannot keep real time (its pacer's
        calibration: :mod:`cosim.deploy.realtime`)."""
        from cosim.deploy.realtime import SETTLE_S
        from cosim.sim.pacing import CALIBRATION_S, HEADROOM

        rtf = sync.get("slow")
        realtime = self.plan.realtime
        if rtf is None or p in self._warned or realtime is None:
            return
        self._warned.add(p)
        self.say(f"coordinator: warning: process {p} cannot keep real time: without the waits it runs at "
                 f"{rtf:.2f} x the wall clock (over {CALIBRATION_S:g} s of its work after the run's first "
                 f"{SETTLE_S:g} s, exchanges included), under the {HEADROOM:g} x {realtime:g} a paced run "
                 f"needs; it will fall behind (longer windows: radio latency or --lookahead-ms; fewer agents per "
                 f"process; a less loaded machine)")
