"""External agents (hardware in the loop): agents of the scenario that the co-simulation
does not simulate (``scenario.external``), whose beacons come from outside.

The agent process hosting an external agent's slot (alone in its process) holds an
:class:`ExternalLink` for it:

* **beacons in**: the external client puts beacon messages (the 88-byte beacon
  record of :mod:`cosim.net.wire` and its tag, channel ``ext-beacon`` on the key) on
  ``cosim/<run>/ext/<id>/beacon``. Each is untrusted: its tag is checked first, then
  the record (magic, version, kind, run, sender = the slot's id, finite values within
  :data:`cosim.net.wire.MAX_ABS`, ``(life, seq)`` growing); whatever fails is dropped
  and counted by reason. An accepted one moves the slot at once (its reported
  position and velocity are the agent's own report: what the recorder samples and
  what the radio takes as its true position) and waits, in arrival order, for the
  next window boundary.
* **the rule** (:meth:`ExternalLink.take`): at each window's boundary (in a real-time
  run it comes as soon as the window's ticks are computed, right after the window is
  due: :mod:`cosim.deploy.realtime`) the host takes the beacons pending since the last
  boundary, oldest first, and makes them the slot's sends of that window: the ``k``-th
  takes the ``k``-th beacon tick of the agent in the window (as a simulated agent would
  send), a fresh sequence number of the host's, ``t_send = tick * dt``, and its reported
  position as the true one. So a beacon's send tick is quantised to the window after
  the one in which it arrived (its simulated send time is up to about one window after
  its arrival, never much before it), or the next, if that window's beacon ticks were
  all taken; one still pending a window later is dropped (``late``). From there it is a
  beacon like any other: the same radio, faults, MAC and receivers' checks.
* **inbox out** (:meth:`ExternalLink.publish`): what the radio delivered to the slot at
  a tick (beacon records, visible at that tick) is put on ``cosim/<run>/ext/<id>/inbox``
  as consecutive 88-byte records and one tag over them (channel ``ext-inbox``).
* **silence**: no accepted beacon for ``bound_s`` (``deploy.timeout_s``; counted from
  the run's go) ends the hosting process with an error, which the coordinator handles
  as a lost process (``deploy.on_agent_loss``): its links die, the run goes on or stops.

Keys, wire format, the secret: cosim/docs/hil.md.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.deploy import protocol as P
from cosim.net import auth, wire, zsession

Rows = npt.NDArray[np.float64]
BEACON_DOMAIN = "ext-beacon"  #: the tag's kind of an external agent's beacon
INBOX_DOMAIN = "ext-inbox"  #: the tag's kind of an external agent's inbox


def beacon_key(keys: zsession.Keys, agent: int) -> str:
    """Where external agent ``agent`` puts its beacons."""
    return f"{keys.root}/ext/{agent}/beacon"


def inbox_key(keys: zsession.Keys, agent: int) -> str:
    """Where the host puts what the radio delivered to external agent ``agent``."""
    return f"{keys.root}/ext/{agent}/inbox"


class ExternalLink:
    """The link of one external agent's slot ``agent`` (its beacons in, its inbox out).

    ``beacon_ticks`` and ``phase``: the agent's beacon ticks are ``phase + k B`` (ticks);
    ``bound_s``: the silence after which it is lost (s, wall)."""

    def __init__(self, agent: int, keys: zsession.Keys, ra: auth.RunAuth, dt: float, beacon_ticks: int,
                 phase: int, bound_s: float) -> None:
        self.agent = agent
        self.keys = keys
        self.run = wire.run_hash(keys.run_id)
        self.dt = dt
        self.beacon_ticks = max(1, int(beacon_ticks))
        self.phase = int(phase) % self.beacon_ticks
        self.bound_s = bound_s
        self.key, self.inbox = beacon_key(keys, agent), inbox_key(keys, agent)
        self._in = ra.channel(BEACON_DOMAIN, self.key)
        self._out = ra.channel(INBOX_DOMAIN, self.inbox)
        self.pending: list[tuple[Rows, int]] = []  #: accepted beacons (row, boundary count at arrival)
        self.last: tuple[int, int] = (-1, -1)  #: (life, seq) of the last accepted beacon
        self.seq = 0  #: the host's sequence number of its next send
        self.heard_at = time.monotonic()  #: of the last accepted beacon (or the go)
        self.boundaries = 0
        self.slot: Any = None  #: the :class:`cosim.sim.external.ExternalAgent` it moves
        self.pub: Any = None  #: the inbox's zenoh publisher
        self.stats: dict[str, Any] = {"beacons": 0, "sent": 0, "dropped": {}, "inbox_records": 0,
                                      "inbox_messages": 0}

    def go(self) -> None:
        """The run starts: silence is counted from now."""
        self.heard_at = time.monotonic()

    # -- in ----------------------------------------------------------------------------
    def take_payload(self, payload: bytes, foreign: dict[str, int]) -> None:
        """One message from the beacon key: checked, then pending (or dropped, counted by
        reason here and, as not a packet of the run, in ``foreign``)."""
        reason = self._check(payload)
        if reason is not None:
            wire.count(self.stats["dropped"], reason)
            wire.count(foreign, reason)

    def _check(self, payload: bytes) -> str | None:
        body = self._in.open(payload)
        if body is None:
            return "mac"
        if len(body) != wire.BEACON.size:
            return "length"
        magic, version, kind, run, sender, life, seq, _tick, *f = wire.BEACON.unpack(body)
        if (magic, version, kind, run) != (wire.MAGIC, wire.VERSION, wire.KIND_BEACON, self.run):
            return "magic" if magic != wire.MAGIC else "version" if version != wire.VERSION else (
                "kind" if kind != wire.KIND_BEACON else "run")
        if sender != self.agent:
            return "sender"
        x, y, vx, vy = f[1:5]
        if not all(math.isfinite(v) for v in (x, y, vx, vy)):
            return "nonfinite"
        if max(abs(x), abs(y), abs(vx), abs(vy)) > wire.MAX_ABS:
            return "range"
        if (life, seq) <= self.last:
            return "seq"
        self.last = (life, seq)
        self.heard_at = time.monotonic()
        self.stats["beacons"] += 1
        row = np.array([self.agent, 0.0, 0.0, 0.0, x, y, vx, vy, x, y, self.agent])
        self.pending.append((row, self.boundaries))
        if self.slot is not None:
            self.slot.report(x, y, vx, vy)
        return None

    def take(self, start: int, end: int) -> list[Rows]:
        """At the boundary of window ``[start, end)``: the slot's sends of the window (the
        rule in the module's docstring)."""
        self.boundaries += 1
        b = self.beacon_ticks
        first = start + (self.phase - start) % b
        ticks = range(first, end, b)
        out: list[Rows] = []
        keep: list[tuple[Rows, int]] = []
        for row, born in self.pending:
            if len(out) < len(ticks):
                tick = ticks[len(out)]
                row[1], row[2], row[3] = self.seq, tick, tick * self.dt
                self.seq += 1
                out.append(row)
            elif self.boundaries - born > 1:
                wire.count(self.stats["dropped"], "late")
            else:
                keep.append((row, born))
        self.pending = keep
        self.stats["sent"] += len(out)
        return out

    def check_silence(self) -> None:
        """Raise (the hosting process fails: the coordinator loses it) after ``bound_s`` of silence."""
        quiet = time.monotonic() - self.heard_at
        if quiet > self.bound_s:
            raise P.DeployError(f"external agent {self.agent}: no valid beacon on {self.key} for {quiet:.1f} s "
                                f"(deploy.timeout_s = {self.bound_s:g} s): handled as a crash")

    # -- out ---------------------------------------------------------------------------
    def publish(self, rows: Rows) -> None:
        """What the radio delivered to the slot at this tick, on the inbox key."""
        if self.pub is None or rows.shape[0] == 0:
            return
        self.pub.put(self._out.seal(wire.encode_records(rows, self.run)))
        self.stats["inbox_records"] += int(rows.shape[0])
        self.stats["inbox_messages"] += 1

    def summary(self) -> dict[str, Any]:
        """Counters: ``beacons`` accepted, ``sent`` (entered as sends), ``dropped`` by
        reason, ``inbox_records`` and ``inbox_messages`` published; ``pending`` left."""
        return {**self.stats, "dropped": dict(self.stats["dropped"]), "pending": len(self.pending)}
