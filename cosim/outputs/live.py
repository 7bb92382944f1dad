"""``--live``: the channels of :mod:`cosim.outputs.foxglove` served while a run goes on, on a
Foxglove WebSocket server (foxglove-sdk, the ``viz`` extra) bound to 127.0.0.1 only.

Open it in Foxglove with "Open connection", "Foxglove WebSocket", ``ws://127.0.0.1:PORT``.
The server advertises the ``time`` capability and broadcasts the simulated time of each
sample it publishes. It accepts the WebSocket subprotocol ``foxglove.sdk.v1`` (foxglove-sdk's
name of the Foxglove WebSocket protocol) and ``foxglove.websocket.v1`` (its name before,
which the ws-protocol clients and older Foxglove apps offer alone): foxglove-sdk's server
refuses the latter with HTTP 400, so the port is a :class:`Relay`'s, which renames it in
the handshake and passes every byte after it through.

A :class:`Throttle` bounds what publishing costs the run: at most ``max_hz`` samples per
wall second, and only while the CPU time the simulation's thread spent publishing stays
below ``budget`` (2 %) of the CPU time it used since the start; nothing is built while no
viewer is subscribed.

* ``cosim run --live``: :class:`RunFeed` is called with the run's progress (every 250
  ticks) and publishes the recorder's latest sample, which is the time series' row at that
  simulated time, with the run's packet counters (the summary's ``packets`` as they stand) and
  any new fault events. The run's last sample is published whatever the throttle says, so
  a viewer always ends on the run's final state.
* ``cosim deploy --live``: :class:`DeployFeed` receives the agent processes' statuses from
  the coordinator (every ``deploy.status_interval_s`` of simulated time) and publishes a
  sample once every agent's state at that tick has come (or a later tick is complete).
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
import time
from collections.abc import Callable, Collection, Iterator, Mapping
from typing import Any

import numpy as np

from cosim.outputs.foxglove import Sample, Topics, ns

HOST = "127.0.0.1"
SUBPROTOCOL = "foxglove.sdk.v1"  #: the WebSocket subprotocol of foxglove-sdk's server
LEGACY = "foxglove.websocket.v1"  #: the same protocol's name before foxglove-sdk (ws-protocol's)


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

    def due(self, force: bool = False) -> bool:
        """Whether the action may run now (counted as allowed or held back); with ``force``,
        yes (a run's last sample: one action whatever the rate and the budget)."""
        now = self.clock()
        ok = force or (now - self.last >= self.period and self.used <= self.budget * (self.cost() - self.c0))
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


def _protocol_line(line: str) -> bool:
    return line.split(":", 1)[0].strip().lower() == "sec-websocket-protocol"


def offer(head: bytes) -> tuple[bytes, bool]:
    """A client's upgrade request (its head, to the blank line) as foxglove-sdk's server
    takes it, and whether it was renamed: one offering :data:`LEGACY` and not
    :data:`SUBPROTOCOL` offers :data:`SUBPROTOCOL` instead; any other is passed as it is."""
    lines = head.decode("latin-1").split("\r\n")
    offered = {t.strip() for ln in lines if _protocol_line(ln) for t in ln.split(":", 1)[1].split(",")}
    if SUBPROTOCOL in offered or LEGACY not in offered:
        return head, False
    first = next(k for k, ln in enumerate(lines) if _protocol_line(ln))
    lines = [f"Sec-WebSocket-Protocol: {SUBPROTOCOL}" if k == first else ln
             for k, ln in enumerate(lines) if k == first or not _protocol_line(ln)]
    return "\r\n".join(lines).encode("latin-1"), True


def answer(head: bytes) -> bytes:
    """The server's handshake response (its head) for a renamed offer: its subprotocol
    :data:`LEGACY`, the name the client offered."""
    lines = head.decode("latin-1").split("\r\n")
    return "\r\n".join(f"Sec-WebSocket-Protocol: {LEGACY}" if _protocol_line(ln) else ln
                         for ln in lines).encode("latin-1")


class Relay:
    """A TCP relay on 127.0.0.1:``port`` (0: a free port) to foxglove-sdk's server on
    127.0.0.1:``upstream``, in a thread of its own: each connection's handshake passes
    through :func:`offer` and, when renamed, the response through :func:`answer`; every
    other byte, both ways, as it is."""

    HEAD_LIMIT = 1 << 16  #: bytes of a handshake head at most

    def __init__(self, upstream: int, port: int = 0) -> None:
        self.upstream = upstream
        self._loop = asyncio.new_event_loop()
        self._conns: set[asyncio.Task[None]] = set()
        self._server = self._loop.run_until_complete(
            asyncio.start_server(self._serve, HOST, port, limit=self.HEAD_LIMIT))
        self.port = int(self._server.sockets[0].getsockname()[1])
        self._thread = threading.Thread(target=self._loop.run_forever, name="cosim-live-relay", daemon=True)
        self._thread.start()

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        if task is not None:
            self._conns.add(task)
        up: asyncio.StreamWriter | None = None
        try:
            head, renamed = offer(await reader.readuntil(b"\r\n\r\n"))
            up_reader, up = await asyncio.open_connection(HOST, self.upstream, limit=self.HEAD_LIMIT)
            up.write(head)
            if renamed:
                writer.write(answer(await up_reader.readuntil(b"\r\n\r\n")))
            await asyncio.gather(_pipe(reader, up), _pipe(up_reader, writer))
        except (OSError, asyncio.IncompleteReadError, asyncio.LimitOverrunError):
            pass  # the client or the server went away, or the head was too long: the connection ends
        finally:
            writer.close()
            if up is not None:
                up.close()
            if task is not None:
                self._conns.discard(task)

    def close(self, grace: float = 5.0) -> None:
        """Stop accepting, give the open connections up to ``grace`` s to end (they do once
        the server has closed them), then end the rest and the thread."""
        async def stop() -> None:
            self._server.close()
            if self._conns:
                await asyncio.wait(set(self._conns), timeout=grace)
            for t in set(self._conns):
                t.cancel()
            await asyncio.gather(*self._conns, return_exceptions=True)

        if self._loop.is_closed():
            return
        asyncio.run_coroutine_threadsafe(stop(), self._loop).result()
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join()
        self._loop.close()


async def _pipe(src: asyncio.StreamReader, dst: asyncio.StreamWriter) -> None:
    """Copy ``src`` to ``dst`` until it ends, then close ``dst`` (which ends the other way too)."""
    try:
        while data := await src.read(1 << 16):
            dst.write(data)
            await dst.drain()
    except OSError:
        pass
    finally:
        dst.close()


class LiveServer:
    """A Foxglove WebSocket server on 127.0.0.1:``port`` (0: a free port) serving :class:`Topics`
    (foxglove-sdk's, on a free port behind a :class:`Relay` on ``port``); ``/faults`` among
    them with ``faults``: :func:`cosim.outputs.foxglove.has_fault_events` of the run's
    configuration."""

    def __init__(self, port: int = 0, name: str = "cosim", faults: bool = False) -> None:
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
        self.topics = Topics(self.context, faults)
        self.server = foxglove.start_server(name=name, host=HOST, port=0, context=self.context,
                                            capabilities=[Capability.Time], server_listener=_Listener())
        try:
            self.relay = Relay(int(self.server.port), port)
        except OSError:
            self.server.stop()
            raise
        self.port = self.relay.port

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
        self.relay.close()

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
        rec = self.sim.recorder  # the last tick's sample is always published: the viewer ends on the run's end
        if (not rec.t or rec.t[-1] == self._t or not self.server.topics.has_sinks()
                or not self.throttle.due(force=tick >= total)):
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
                 throttle: Throttle | None = None, dims: int = 2) -> None:
        self.server = server
        self.n = n
        self.dims = dims  #: 3: a team in space (its statuses have each agent's altitude ``z``)
        self.dt = dt
        self.channel = channel
        # the coordinator's thread mostly waits: its budget is of wall time, not of its CPU time
        self.throttle = throttle or Throttle(cost=time.perf_counter)
        self.pending: dict[int, dict[int, tuple[tuple[float, ...], list[tuple[int, float, float]]]]] = {}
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
                state = (tuple(float(a[c]) for c in ("x", "y", "z")[:self.dims]), links)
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

    def sample(self, tick: int, row: Mapping[int, tuple[tuple[float, ...], list[tuple[int, float, float]]]]
               ) -> Sample:
        """The sample of a status at ``tick`` from the agents' states (spacing from their
        positions, true outage from the channel model, as the recorder computes them). A
        process sends its status at a window boundary, before tick ``tick`` runs: the state
        is that after tick ``tick - 1``, the recorder's sample at time ``(tick - 1) * dt``."""
        from radios.channel import outage

        pos = np.full((self.n, self.dims), np.nan)
        for i, (xyz, _) in row.items():
            pos[i] = xyz
        links = np.array([(i, j, r_hat, 0.0, est, np.nan) for i, (_, lk) in sorted(row.items())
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
