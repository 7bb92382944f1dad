"""``sim.transport = "zenoh"``: every beacon is a zenoh put, in one process.

Each hosted agent has a publisher on ``cosim/<run_id>/agents/<id>/state``; one
subscriber on ``cosim/<run_id>/agents/*/state`` hands the payloads to a queue
(nothing else happens in zenoh's callback). At each tick :meth:`before_tick`
takes from the queue every beacon published during the previous tick (waiting,
up to ``timeout_s``, for any still on their way), validates and decodes them
(:mod:`cosim.net.wire`), decides their fates for the receivers hosted here
(:meth:`cosim.net.medium.Medium.fates`, the same draws as in process) and files the
delivered ones in the ring. Results are those of ``inproc``, bit for bit.

Every beacon carries a tag (:mod:`cosim.net.auth`) under a secret that the transport
makes for itself and never sends: a beacon put by anyone else on the run's keys,
however well formed, fails it and is counted as foreign (``mac``).

Environment (checked up front by :func:`check_environment`, bad values are bad input):

* ``COSIM_RUN_ID``: the run id (1 to 64 letters, digits, ``-``, ``_``, ``.``), the
  key chunk of ``cosim/<run_id>/**``; default ``local-<pid>``;
* ``COSIM_ZENOH_CONFIG``: the path of a JSON5 zenoh configuration file, used as it is
  (mode peer) instead of the default session: loopback only
  (``tcp/127.0.0.1:<free port>``, no multicast scouting).
"""

from __future__ import annotations

import atexit
import os
import queue
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from cosim.model.beacon import ORIGIN
from cosim.net import auth, wire, wire_check, zsession
from cosim.net.medium import Medium
from cosim.net.transport import Hosting, Rows


class TransportError(RuntimeError):
    """The middleware did not deliver what it was given (names the wait that failed)."""


RUN_ID_ENV = "COSIM_RUN_ID"
CONFIG_ENV = "COSIM_ZENOH_CONFIG"


def env_run_id() -> str:
    """``COSIM_RUN_ID`` if set (checked), else ``local-<pid>``."""
    run_id = os.environ.get(RUN_ID_ENV)
    if not run_id:
        return f"local-{os.getpid()}"
    zsession.check_run_id(run_id, RUN_ID_ENV)
    return run_id


def _env_spec() -> zsession.SessionSpec | None:
    path = os.environ.get(CONFIG_ENV)
    if not path:
        return None
    spec = zsession.SessionSpec(mode="peer", config_file=path)
    zsession.check_spec(spec, CONFIG_ENV)
    return spec


def default_spec() -> zsession.SessionSpec:
    """Loopback peer on a free port, or ``COSIM_ZENOH_CONFIG`` if set (checked)."""
    return _env_spec() or zsession.SessionSpec(mode="peer", listen=(zsession.loopback(zsession.free_port()),))


def check_environment() -> None:
    """:class:`~cosim.config.ConfigError` if ``COSIM_RUN_ID`` or ``COSIM_ZENOH_CONFIG``
    is bad (before any session is opened)."""
    env_run_id()
    _env_spec()


class ZenohTransport(Hosting):
    """All hosted agents' beacons over zenoh pub/sub (one session).

    ``timeout_s``: longest wait (s) for a published beacon to come back through
    the subscriber before :class:`TransportError`. The team and the tick are the
    medium's (``medium.radio.n_agents``, ``medium.dt``).
    """

    name = "zenoh"

    def __init__(self, medium: Medium, *, run_id: str | None = None,
                 spec: zsession.SessionSpec | None = None, timeout_s: float = 10.0) -> None:
        super().__init__(medium)
        self.run_id = run_id or env_run_id()
        self.keys = zsession.Keys(self.run_id)
        self.run = wire.run_hash(self.run_id)
        self.timeout_s = timeout_s
        n = medium.radio.n_agents
        a = auth.RunAuth(auth.new_secret(), self.run_id)  # in this process only: nobody else can tag
        self._ch = [a.channel("beacon", self.keys.state(i)) for i in range(n)]  # per agent's key
        self.validator = wire_check.Validator(self.run, n, medium.dt, semantic=False)  # the medium checks the rest
        self._q: queue.SimpleQueue[zsession.Item] = queue.SimpleQueue()
        #: published, not yet back: (origin, payload) -> copies
        self._pending: dict[tuple[int, bytes], int] = {}
        self._n_pending = 0
        self._raw: list[tuple[bytes, int | None, bool]] = []  # taken: (payload, its key's agent, one of ours)
        self._tick = 0
        self._pubs: dict[int, Any] = {}
        self._session: Any = zsession.open_session(spec or default_spec())
        self._closed = False
        atexit.register(self.close)
        import zenoh

        self._zenoh = zenoh
        self._sub = self._session.declare_subscriber(
            self.keys.state("*"), zsession.queue_handler(self._q, "state"))

    # -- Transport -----------------------------------------------------------------
    def in_space(self) -> None:
        """The agents are in space: their beacons' records carry the altitude (:data:`wire.SPACE`)."""
        super().in_space()
        self.validator = wire_check.Validator(self.run, self.validator.n_agents, self.validator.dt, semantic=False, dims=3)

    def attach(self, ids: Sequence[int], state: Rows) -> None:
        super().attach(ids, state)
        z = self._zenoh
        for i in self._ids.tolist():
            if i not in self._pubs:
                self._pubs[i] = self._session.declare_publisher(
                    self.keys.state(i), congestion_control=z.CongestionControl.BLOCK, express=True)

    def broadcast(self, row: tuple[float, ...]) -> None:
        # on the key of the agent that really sends it, whatever sender it claims
        origin = int(row[ORIGIN])
        payload = self._ch[origin].seal(wire.encode_beacon(row, self.run))
        self._pending[origin, payload] = self._pending.get((origin, payload), 0) + 1
        self._n_pending += 1
        self._pubs[origin].put(payload)

    def before_tick(self, tick: int) -> None:
        self._deliver(tick - 1, tick)
        self._tick = tick
        self.ring.open(tick)

    def flush(self) -> None:
        self._deliver(self._tick, self._tick + 1)


    def close(self) -> None:
        """Undeclare everything and close the session (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            atexit.unregister(self.close)
            self._sub.undeclare()
            for p in self._pubs.values():
                p.undeclare()
        finally:
            self._session.close()

    # -- receiving -----------------------------------------------------------------
    def _deliver(self, tick_lo: int, tick_hi: int) -> None:
        """Take every payload in the queue, waiting for those published and not yet
        back; decide the fates of the valid beacons sent in ``[tick_lo, tick_hi)``."""
        deadline = None
        while True:
            try:
                item = self._q.get_nowait()
            except queue.Empty:
                if self._n_pending == 0:
                    break
                if deadline is None:
                    deadline = time.monotonic() + self.timeout_s
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TransportError(
                        f"zenoh transport: {self._n_pending} beacon(s) published before tick {tick_hi} "
                        f"did not come back on {self.keys.state('*')} within {self.timeout_s:g} s"
                    ) from None
                try:
                    item = self._q.get(timeout=left)
                except queue.Empty:
                    continue
            self._take(item)
        mac = self.medium.access is not None  # advanced at every tick, beacons or not
        if not self._raw and not mac:
            return
        rows = self._decode(tick_lo, tick_hi) if self._raw else np.empty((0, self.validator.layout.width))
        self._raw.clear()
        if rows.shape[0] or mac:
            rec, ticks, prow = self.medium.deliver(rows, self._ids, self.positions(), span=(tick_lo, tick_hi))
            self.ring.add(rec, ticks, prow)

    def _take(self, item: zsession.Item) -> None:
        _, key, payload, _ = item
        ks = wire.key_sender(key)
        k = self._pending.get((ks, payload)) if ks is not None else None
        if ks is not None and k is not None:
            self._n_pending -= 1
            if k == 1:
                del self._pending[ks, payload]
            else:
                self._pending[ks, payload] = k - 1
        self._raw.append((payload, ks, k is not None))

    def _decode(self, tick_lo: int, tick_hi: int) -> Rows:
        rej = self.validator.tally(self.medium.counters)
        good: list[bytes] = []
        origin: list[int] = []
        for payload, ks, ours in self._raw:
            if ks is None or ks >= len(self._ch):
                wire.count(rej, "origin")
                continue
            # the tag first: nothing unauthenticated is read; but a payload byte for byte one this
            # transport tagged and put on that very key is authentic as it stands (half the tags' cost)
            body = payload[:-auth.TAG_SIZE] if ours else self._ch[ks].open(payload)
            if body is None:
                wire.count(rej, "mac")
            elif len(body) != self.validator.layout.record_size:
                wire.count(rej, "length")
            else:
                good.append(body)
                origin.append(ks)
        if not good:
            return np.empty((0, self.validator.layout.width))
        return self.validator.records(b"".join(good), 0, len(good), rej, tick_lo, tick_hi,
                                      origin=np.array(origin, dtype=np.int64))
