"""``--live``: the channels of :mod:`cosim.outputs.foxglove` served while a run goes on, on a
Foxglove WebSocket server (foxglove-sdk, the ``viz`` extra) bound to 127.0.0.1 only.

Open it in Foxglove with "Open connection", "Foxglove WebSocket", ``ws://127.0.0.1:PORT``.
The server advertises the ``time`` capability and broadcasts the simulated time of each
sample it publishes.

A :class:`Throttle` bounds what publishing costs the run: at most ``max_hz`` samples per
wall second, and only while the CPU time the simulation's thread spent publishing stays
below ``budget`` (2 %) of the CPU time it used since the start; nothing is built while no
viewer is subscribed.

* ``cosim run --live``: :class:`RunFeed` is called with the run's progress (every 250
  ticks) and publishes the recorder's latest sample, which is the time series' row at that
  simulated time, with the run's packet counters (the summary's ``packets`` as they stand) and
  any new fault events.
* ``cosim deploy --live``: :class:`DeployFeed` receives the agent processes' statuses from
  the coordinator (every ``deploy.status_interval_s`` of simulated time) and publishes a
  sample once every agent's state at that tick has come (or a later tick is complete).
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Collection, Iterator, Mapping
from typing import Any

import numpy as np

from cosim.outputs.foxglove import Sample, Topics, ns

HOST = "127.0.0.1"
SUBPROTOCOL = "foxglove.sdk.v1"  #: the WebSocket subprotocol of foxglove-sdk's server


class Throttle:
    """Allows an action at most ``max_hz`` times per second of ``clock`` (wall time), and only
    while the ``cost`` time spent in it (measured by :meth:`charge`) is at most ``budget`` of
    the ``cost`` time since the start. ``cost`` defaults to the calling thread's CPU time, so
    the bound holds however loaded the machine is: the live view takes at most ``budget`` of
    what the simulation's thread itself uses."""

    def __init__(self, max_hz: float = 20.0, budget: float = 0.02,
                 clock: Callable[[], float] = time.perf_counter,
                 cost: Callable[[], float] = time.thread_time) -> None:
        if not max_hz > 0 or not 0 < budget <= 1:
            raise ValueError(f"Throttle needs max_hz > 0 and 0 < budget <= 1, got {max_hz!r}, {budget!r}")
        self.period = 1.0 / max_hz
        self.budget = budget
        self.clock = clock
        self.cost = cost
        self.c0 = cost()
        self.last = -float("inf")
        self.used = 0.0
        self.allowed = 0
        self.skipped = 0

    def due(self) -> bool:
        """Whether the action may run now (counted as allowed or held back)."""
        now = self.clock()
        ok = now - self.last >= self.period and self.used <= self.budget * (self.cost() - self.c0)
        if ok:
            self.last = now
            self.allowed += 1
        else:
            self.skipped += 1
        return ok

    @contextlib.contextmanager
    def charge(self) -> Iterator[None]:
        """Count the ``cost`` time of the block as spent in the action."""
        c = self.cost()
        try:
            yield
        finally:
            self.used += self.cost() - c

    def report(self) -> str:
        """One line: samples published, held back, the cost time spent and its share of the total."""
        total = self.cost() - self.c0
        share = 100 * self.used / total if total > 0 else 0.0
        return (f"live view: {self.allowed} samples published, {self.skipped} held back by the throttle, "
                f"{self.used:.3f} s publishing, {share:.2f} % of the {total:.2f} s of its thread")


class LiveServer:
    """A Foxglove WebSocket server on 127.0.0.1:``port`` (0: a free port) serving :class:`Topics`."""

    def __init__(self, port: int = 0, name: str = "cosim") -> None:
        import foxglove
        from foxglove.websocket import Capability, ServerListener

        self._cv = cv = threading.Condition()
        self._subscribed: set[str] = set()
        topics_seen = self._subscribed

        class _Listener(ServerListener):
            def on_subscribe(self, client: Any, channel: Any) -> None:
                with cv:
                    topics_seen.add(str(channel.topic))
                    cv.notify_all()

        import foxglove.messages  # imported now, not within the first publish's time

        from cosim.outputs.foxglove import outage_colours

        outage_colours(np.zeros(1))  # the colour map, likewise
        self.context = foxglove.Context()
        self.topics = Topics(self.context)
        self.server = foxglove.start_server(name=name, host=HOST, port=port, context=self.context,
                                            capabilities=[Capability.Time], server_listener=_Listener())
        self.port = int(self.server.port)

    @property
    def url(self) -> str:
        return f"ws://{HOST}:{self.port}"

    def wait_for_viewer(self, timeout: float, every: bool = False) -> bool:
        """Wait up to ``timeout`` s for a viewer to subscribe to a channel (``every``: to every
        channel); whether one did."""
        want = len(self.topics.all) if every else 1
        with self._cv:
            return self._cv.wait_for(lambda: len(self._subscribed) >= want, timeout)

    def publish(self, sample: Sample, packets: Mapping[str, Any] | None = None,
                events: list[dict[str, Any]] | None = None) -> None:
        """Publish a sample (and the counters and fault events that go with it), then the time."""
        for e in events or []:
            self.topics.fault(e)
        self.topics.sample(sample)
        if packets is not None:
            self.topics.packet_counters(sample.t, packets)
        self.server.broadcast_time(ns(sample.t))

    def close(self) -> None:
        self.topics.close()
        self.server.stop()

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class RunFeed:
    """A progress callback ``(tick, total, wall)`` of :meth:`cosim.sim.kernel.Simulation.run` that
    publishes the simulation's latest recorded sample on ``server`` (throttled)."""

    def __init__(self, server: LiveServer, sim: Any, throttle: Throttle | None = None) -> None:
        self.server = server
        self.sim = sim
        self.throttle = throttle or Throttle()
        self._events = 0
        self._t = -1.0

    def __call__(self, tick: int, total: int, wall: float) -> None:
        rec = self.sim.recorder
        if not rec.t or rec.t[-1] == self._t or not self.server.topics.has_sinks() or not self.throttle.due():
            return
        with self.throttle.charge():
            self._t = rec.t[-1]
            events = self.sim.fault_log.events
            new, self._events = events[self._events:], len(events)
            self.server.publish(Sample(rec.t[-1], rec.pos[-1], rec.alive[-1], rec.last_rows()),
                                self.sim.packets(), new)


class DeployFeed:
    """The coordinator's ``on_status(proc, msg)`` hook: files each agent's state by tick (from
    the statuses, untrusted: malformed entries are skipped) and publishes complete ticks."""

    def __init__(self, server: LiveServer, n: int, dt: float, channel: Any,
                 throttle: Throttle | None = None) -> None:
        self.server = server
        self.n = n
        self.dt = dt
        self.channel = channel
        # the coordinator's thread mostly waits: its budget is of wall time, not of its CPU time
        self.throttle = throttle or Throttle(cost=time.perf_counter)
        self.pending: dict[int, dict[int, tuple[float, float, list[tuple[int, float, float]]]]] = {}
        self.packets: dict[int, dict[int, dict[str, Any]]] = {}  # tick -> process -> its counters
        self.published = -1

    def __call__(self, proc: int, msg: Mapping[str, Any]) -> None:
        tick = msg.get("tick")
        agents = msg.get("agents")
        if not isinstance(tick, int) or tick <= self.published or not isinstance(agents, list):
            return
        row = self.pending.setdefault(tick, {})
        for a in agents:
            try:
                i = int(a["id"])
                links = [(int(r[0]), float(r[1]), float(r[2])) for r in a.get("links", [])]
                state = (float(a["x"]), float(a["y"]), links)
            except (KeyError, TypeError, ValueError, IndexError):
                continue
            if 0 <= i < self.n and all(0 <= j < self.n for j, _, _ in links):
                row[i] = state
        if isinstance(msg.get("packets"), dict):
            self.packets.setdefault(tick, {})[proc] = msg["packets"]
        complete = [t for t, r in self.pending.items() if len(r) == self.n]
        if complete:
            self._flush(max(complete))
        elif len(self.pending) > 4:  # an agent is gone: publish what the oldest tick has
            self._flush(min(self.pending))

    def _flush(self, tick: int) -> None:
        row = self.pending[tick]
        packets = self.packets.get(tick, {})
        for t in [t for t in self.pending if t <= tick]:
            del self.pending[t]
            self.packets.pop(t, None)
        self.published = tick
        if not self.server.topics.has_sinks() or not self.throttle.due():
            return
        with self.throttle.charge():
            self.server.publish(self.sample(tick, row), _total(packets.values()))

    def sample(self, tick: int, row: Mapping[int, tuple[float, float, list[tuple[int, float, float]]]]) -> Sample:
        """The sample of a status at ``tick`` from the agents' states (spacing from their
        positions, true outage from the channel model, as the recorder computes them). A
        process sends its status at a window boundary, before tick ``tick`` runs: the state
        is that after tick ``tick - 1``, the recorder's sample at time ``(tick - 1) * dt``."""
        from radios.channel import outage

        pos = np.full((self.n, 2), np.nan)
        for i, (x, y, _) in row.items():
            pos[i] = x, y
        links = np.array([(i, j, r_hat, 0.0, est, np.nan) for i, (_, _, lk) in sorted(row.items())
                          for j, r_hat, est in lk], dtype=np.float64).reshape(-1, 6)
        links[:, 3] = np.linalg.norm(pos[links[:, 1].astype(np.int64)] - pos[links[:, 0].astype(np.int64)], axis=1)
        ok = np.isfinite(links[:, 3]) & (links[:, 3] > 0)
        links[ok, 5] = outage(links[ok, 3], self.channel)
        return Sample(max(tick - 1, 0) * self.dt, pos, np.isfinite(pos).all(axis=1), links)


def watch(url: str, topics: Collection[str] | None = None, timeout: float = 30.0
          ) -> Iterator[tuple[dict[str, Any], int, bytes]]:
    """A Foxglove WebSocket client (``websockets``, subprotocol ``foxglove.sdk.v1``): subscribes
    to ``topics`` (default: every channel advertised) and yields (channel as advertised, log
    time in ns, payload) for each message until the server closes the connection (the run
    ended) or sends nothing for ``timeout`` s. A script can follow a live run with it."""
    import json
    import struct

    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect
    from websockets.typing import Subprotocol

    channels: dict[int, dict[str, Any]] = {}
    subscribed: dict[int, dict[str, Any]] = {}
    with connect(url, subprotocols=[Subprotocol(SUBPROTOCOL)], open_timeout=timeout) as ws:
        while True:
            try:
                frame = ws.recv(timeout=timeout)
            except (ConnectionClosed, TimeoutError):
                return
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") == "advertise":
                    new = [c for c in msg["channels"] if topics is None or c["topic"] in topics]
                    subs: list[dict[str, int]] = []
                    for c in new:
                        sid = len(subscribed) + len(subs) + 1
                        channels[c["id"]] = subscribed[sid] = c
                        subs.append({"id": sid, "channelId": c["id"]})
                    if subs:
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            elif frame[:1] == b"\x01" and len(frame) >= 13:  # message data: u32 subscription, u64 log time
                sid, log_time = struct.unpack_from("<IQ", frame, 1)
                if sid in subscribed:
                    yield subscribed[sid], log_time, bytes(frame[13:])


def _total(parts: Any) -> dict[str, Any] | None:
    """The sum of the processes' packet counters (numbers, and dicts of numbers by key)."""
    out: dict[str, Any] = {}
    for p in parts:
        for k, v in p.items():
            if isinstance(v, int | float) and not isinstance(v, bool):
                out[k] = out.get(k, 0) + v
            elif isinstance(v, dict):
                d = out.setdefault(k, {})
                for c, x in v.items():
                    if isinstance(x, int | float) and not isinstance(x, bool):
                        d[c] = d.get(c, 0) + x
    return out or None


def chain(*callbacks: Callable[[int, int, float], None] | None) -> Callable[[int, int, float], None] | None:
    """One progress callback calling each given one in turn (None if none is given)."""
    given = [c for c in callbacks if c is not None]
    if not given:
        return None
    if len(given) == 1:
        return given[0]

    def both(tick: int, total: int, wall: float) -> None:
        for c in given:
            c(tick, total, wall)

    return both
