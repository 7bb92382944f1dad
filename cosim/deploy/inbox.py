"""What an agent process receives, as one queue its simulation thread reads.

The other processes' batches (one per process and window: most of what comes) are taken
from a zenoh FIFO channel on ``cosim/<run>/win/**``, which the simulation thread reads
itself, blocking in zenoh's ``recv`` with the GIL released: zenoh's receive thread runs
no Python for them, takes no GIL, and wakes the reader once. Handing each batch over
through a Python callback on zenoh's receive thread instead (as every other message
still is) cost 20 to 25 us of CPU more per message and process in the plain barrier
(``experiments/bench/bench_barrier.py --handler both``).

Everything else (control messages, the coordinator's statuses, liveliness, an external
agent's beacons, the replay of a new life) comes through callbacks
(:func:`cosim.net.zsession.queue_handler`) into :attr:`Inbox.callbacks`, which a waker
thread watches: it forwards each item to the reader and wakes it with a put on a key of
the channel that only this session receives (``win/<proc>/wake``, session-local), and
wakes it every :data:`WAKE_S` anyway, so that a wait with a timeout ends within that
much of it. Its own batches a process publishes to remote subscribers only
(:class:`cosim.deploy.sync.WindowTransport`), so its channel holds the others' alone, as
the subscriber of remote publications did before. What comes on ``win/`` keys of more
than one chunk (the wake-ups) is not a batch: skipped, as such keys were never
subscribed to.

A batch's arrival time (the fourth field of an item) is when the reader takes it: a
batch that came while the simulation computed is stamped at the boundary that takes it.
"""

from __future__ import annotations

import queue
import threading
import time
from typing import Any

from cosim.net import zsession

WAKE_S = 0.25  #: the waker wakes the reader at least this often, s (wall)
CAPACITY = 1 << 14  #: batches the channel holds unread; beyond, zenoh's receive thread waits for the reader


class Inbox:
    """The queue an agent process reads (:meth:`get`, :meth:`get_nowait`, :meth:`empty`,
    as a :class:`queue.SimpleQueue` of :data:`cosim.net.zsession.Item`), fed by a FIFO
    channel of the batches on ``keys.win("**")`` of ``session`` and by :attr:`callbacks`.
    ``proc``: this process (its wake-up key); :meth:`close` before the session closes."""

    def __init__(self, session: Any, keys: zsession.Keys, proc: int) -> None:
        import zenoh

        self.callbacks: queue.SimpleQueue[zsession.Item] = queue.SimpleQueue()  #: what the callbacks hand over
        self._side: queue.SimpleQueue[zsession.Item] = queue.SimpleQueue()  # ... forwarded by the waker
        self._prefix = keys.win("")
        self._sub = session.declare_subscriber(keys.win("**"), zenoh.handlers.FifoChannel(CAPACITY))
        self._ping = session.declare_publisher(keys.win(f"{proc}/wake"),
                                               allowed_destination=zenoh.Locality.SESSION_LOCAL)
        self._next: zsession.Item | None = None  # an item taken from the channel by empty(), not yet given
        self._closed = threading.Event()
        self._waker = threading.Thread(target=self._wake, name="cosim-waker", daemon=True)
        self._waker.start()

    def _wake(self) -> None:
        import zenoh

        while not self._closed.is_set():
            try:
                self._side.put(self.callbacks.get(timeout=WAKE_S))
            except queue.Empty:
                pass
            if self._closed.is_set():
                return
            try:
                self._ping.put(b"")
            except zenoh.ZError:  # the session is closing
                return

    def _batch(self, sample: Any) -> zsession.Item | None:
        """A sample of the channel as an item (None: a wake-up, or no batch's key)."""
        key = str(sample.key_expr)
        if "/" in key[len(self._prefix):]:
            return None
        return "win", key, sample.payload.to_bytes(), time.perf_counter()

    def _take(self) -> zsession.Item | None:
        """The next item there is (what the callbacks handed over first), or None."""
        if self._next is not None:
            item, self._next = self._next, None
            return item
        if not self._side.empty():  # this thread alone takes from it
            return self._side.get_nowait()
        while (sample := self._sub.try_recv()) is not None:
            got = self._batch(sample)
            if got is not None:
                return got
        return None

    def get_nowait(self) -> zsession.Item:
        """The next item there is, or :class:`queue.Empty`."""
        item = self._take()
        if item is None:
            raise queue.Empty
        return item

    def empty(self) -> bool:
        """Whether no item is there now."""
        if self._next is None:
            self._next = self._take()
        return self._next is None

    def get(self, timeout: float | None = None) -> zsession.Item:
        """The next item, waiting for one at most ``timeout`` s (and up to :data:`WAKE_S`
        more; None: for ever), else :class:`queue.Empty`."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            item = self._take()
            if item is not None:
                return item
            if deadline is not None and time.monotonic() >= deadline:
                raise queue.Empty
            got = self._batch(self._sub.recv())  # a batch, or the waker's put: the GIL released meanwhile
            if got is not None:
                return got

    def close(self) -> None:
        """Stop the waker; undeclare the channel's subscriber and the wake-up publisher."""
        self._closed.set()
        self.callbacks.put(("", "", b"", 0.0))  # wakes the waker at once
        self._waker.join(timeout=5.0)
        self._ping.undeclare()
        self._sub.undeclare()
