"""The coordinator's side of the wire: the zenoh session (its subscriptions feed one
queue), the authenticated channels bound to the run's secret, and what it sends
(control messages, counted; its statuses; the replay of a new life). Also the
coordinator's clock since the session opened and since ``go``."""

from __future__ import annotations

import queue
import secrets
import time
from collections.abc import Callable, Iterable
from typing import Any, Self

from cosim.deploy import protocol as P
from cosim.deploy.protocol import proc_of_key
from cosim.net import auth, wire, zsession


class Clock:
    """When the session was opened and the run went (``time.perf_counter()``, s)."""

    def __init__(self) -> None:
        self.opened_at = 0.0  #: before any process started
        self.go: float | None = None  #: when ``go`` was sent

    def since_go(self) -> float:
        """Wall seconds since ``go`` (0 before it)."""
        return time.perf_counter() - self.go if self.go is not None else 0.0


class Bus:
    """The session of a coordinator of run ``keys.run_id`` on ``spec``: what it receives
    goes to :attr:`q` as :data:`cosim.net.zsession.Item`; messages that fail their checks
    are counted into ``rejected`` by reason; ``say`` logs a line for the user."""

    def __init__(self, keys: zsession.Keys, spec: zsession.SessionSpec, secret: bytes, n: int,
                 rejected: dict[str, int], clock: Clock, say: Callable[[str], None], *, replays: bool) -> None:
        self.keys = keys
        self.say = say
        self.spec = spec
        self.rejected = rejected
        self.clock = clock
        self.replays = replays  #: subscribe to the batches (the log a new life replays: crash faults)
        self.run_hash = wire.run_hash(keys.run_id)
        self.auth = auth.RunAuth(secret, keys.run_id)
        #: this coordinator's random id, in every control message (with a count, ``seq``) and bound
        #: to the aggregates' tags: what a coordinator of an earlier run of the same id sent is stale
        self.session = secrets.token_hex(8)
        self._seq = 0
        self.q: queue.SimpleQueue[zsession.Item] = queue.SimpleQueue()
        a = self.auth
        self._ctl_ch = a.channel("ctl", keys.ctl)
        self._cstatus_ch = a.channel("status", keys.status("coordinator"))
        #: per kind of message from the processes, each process's channel
        self._chans = {kind: [a.channel(kind, getattr(keys, kind)(p)) for p in range(n)]
                       for kind in ("hello", "status", "result")}
        self._z: Any = None
        self._opened: list[Any] = []
        self._token: Any = None
        self._ctl: Any = None
        self._status_pub: Any = None
        self._replay_pubs: dict[int, Any] = {}

    @property
    def is_open(self) -> bool:
        return self._z is not None

    def attach(self, session: Any, ctl: Any, status_pub: Any) -> None:
        """Use ``session`` and these publishers (of control messages, of statuses) without
        subscribing: a session opened elsewhere, or a stand-in of one."""
        self._z, self._ctl, self._status_pub = session, ctl, status_pub

    def open(self) -> None:
        """Open the session and subscribe (before any agent process starts)."""
        if self._z is not None:
            return
        import zenoh

        self.clock.opened_at = time.perf_counter()
        z = zsession.open_session(self.spec)
        self._z = z
        k, q = self.keys, self.q
        self._opened = [
            z.declare_subscriber(k.hello("*"), zsession.queue_handler(q, "hello")),
            z.declare_subscriber(k.result("*"), zsession.queue_handler(q, "result")),
            z.declare_subscriber(k.status("*"), zsession.queue_handler(q, "status")),
            z.liveliness().declare_subscriber(k.alive("proc/**"), zsession.liveliness_handler(q, "live"),
                                              history=True),
        ]
        if self.replays:  # the log a new life replays: off the processes' path (they do not wait for it)
            self._opened.append(z.declare_subscriber(k.win("*"), zsession.queue_handler(q, "win")))
        self._token = z.liveliness().declare_token(k.alive("coordinator"))
        block = zenoh.CongestionControl.BLOCK
        self._ctl = z.declare_publisher(k.ctl, congestion_control=block)
        self._status_pub = z.declare_publisher(k.status("coordinator"))

    def close(self) -> None:
        """Undeclare everything and close the session (idempotent)."""
        if self._z is None:
            return
        z, self._z = self._z, None
        try:
            for s in self._opened:
                s.undeclare()
            if self._token is not None:  # None: attached, not opened here
                self._token.undeclare()
            for p in (self._ctl, self._status_pub, *self._replay_pubs.values()):
                p.undeclare()
        finally:
            z.close()

    def __enter__(self) -> Self:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def send(self, msg: dict[str, Any]) -> None:
        """A control message to every process, with this coordinator's ``session`` and the next ``seq``."""
        self._seq += 1
        msg["session"], msg["seq"] = self.session, self._seq
        self._ctl.put(P.seal_msg(self._ctl_ch, msg))

    def reject(self, p: int, msg: dict[str, Any], reason: str) -> None:
        """Tell the process that sent ``msg`` (its instance) that it is not part of the run."""
        wire.count(self.rejected, "proc")
        self.say(f"coordinator: rejecting process {p} (pid {msg.get('pid')} on {msg.get('host')}): {reason}")
        self.send({"type": "reject", "proc": p, "instance": msg["instance"], "reason": reason})

    def publish_status(self, msg: dict[str, Any]) -> None:
        """The coordinator's own status (its proof, to the processes, that it is there)."""
        self._status_pub.put(P.seal_msg(self._cstatus_ch, msg))

    def token_gone(self, key: str) -> bool:
        """Whether no liveliness token is left on ``key`` (:func:`cosim.deploy.protocol.token_gone`)."""
        return P.token_gone(self._z, key, self.rejected)

    def open_result(self, p: int, key: str, payload: bytes
                    ) -> tuple[dict[str, Any], dict[str, Any]] | None:
        """(meta, arrays) of process ``p``'s result envelope that came on ``key``
        (:func:`cosim.deploy.protocol.unpack_result`), or None, counted."""
        return P.unpack_result(self._chans["result"][p], payload, self.rejected, came_on=key)

    def batch_channel(self, p: int, instance: str) -> auth.Channel:
        """The channel of process ``p``'s batches, bound to the ``instance`` admitted as it."""
        return self.auth.channel("batch", self.keys.win(p), instance)

    def replay(self, p: int, instance: str, chunks: Iterable[bytes]) -> None:
        """The replay chunks to the new life ``instance`` of process ``p``, each sealed as it comes."""
        ch = self.auth.channel("replay", self.keys.replay(p), instance)
        pub = self._replay_pubs.get(p)
        if pub is None:
            import zenoh

            pub = self._replay_pubs[p] = self._z.declare_publisher(
                self.keys.replay(p), congestion_control=zenoh.CongestionControl.BLOCK)
        for chunk in chunks:
            pub.put(ch.seal(chunk))

    def count(self, reason: str) -> None:
        """One more message dropped for ``reason`` (:data:`cosim.net.wire.REASONS`)."""
        wire.count(self.rejected, reason)

    def get(self, timeout: float) -> zsession.Item:
        """The next item received (``queue.Empty`` after ``timeout`` s)."""
        return self.q.get(timeout=timeout)

    def interrupt(self, reason: str) -> None:
        """An ``interrupt`` item on the queue (all a signal handler may do)."""
        self.q.put(("interrupt", "", reason.encode(), 0.0))

    def where(self) -> list[str]:
        """The endpoints the session listens on (or else connects to)."""
        return list(self.spec.listen) or list(self.spec.connect)

    def open_msg(self, kind: str, key: str, payload: bytes,
                 schemas: frozenset[str]) -> tuple[int, dict[str, Any]] | tuple[None, None]:
        """(process, message) of a JSON message of ``kind`` (``hello`` or ``status``) on
        ``.../<p>`` (``p`` spelled as the keys spell it) whose tag checks on process
        ``p``'s channel for that key, of one of ``schemas``, naming ``p``; else (None,
        None), counted."""
        chans = self._chans[kind]
        p = proc_of_key(key)
        if p is None or p >= len(chans):
            wire.count(self.rejected, "proc")
            return None, None
        msg = P.open_msg(chans[p], payload, schemas, self.rejected, came_on=key)
        if msg is None:
            return None, None
        if msg["proc"] != p:
            wire.count(self.rejected, "proc")
            return None, None
        return p, msg
