"""Transports move beacons between agents; agents only see this interface.

Agents hand their beacons to :meth:`Transport.broadcast` (NORMAL priority, after
every control tick at t). At the start of the next tick the transport's
:meth:`Transport.before_tick` decides the fate of the pending beacons for the
receivers it hosts (:class:`cosim.net.medium.Medium`) and files the delivered ones
in a :class:`DeliveryRing` by the tick at which they become visible; each agent
then takes its share with :meth:`Transport.inbox`, ordered by
``(sender, seq)`` so that processing order never depends on the transport.

:class:`InProcess` hosts every agent and decides each broadcast for all
receivers at once.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import chain, pairwise
from typing import Protocol

import numpy as np
import numpy.typing as npt

from cosim.model.beacon import ORIGIN, RX_WIDTH, WIDTH
from cosim.net import _medium_kernel as MK
from cosim.net.medium import Medium

Rows = npt.NDArray[np.float64]
_EMPTY = np.empty((0, RX_WIDTH))
_NONE = np.empty(0, dtype=np.int64)


class DeliveryRing:
    """Delivered beacons waiting to become visible, by visibility tick."""

    def __init__(self) -> None:
        self._pending: dict[int, list[tuple[npt.NDArray[np.int64], Rows]]] = {}
        self._rows: Rows = _EMPTY
        self._span: dict[int, tuple[int, int]] = {}
        self._count = 0
        self.untaken = 0  #: delivered to a receiver that was not running (crashed)

    def add(self, receivers: npt.NDArray[np.int64], ticks: npt.NDArray[np.int64], rows: Rows) -> None:
        """File ``rows[k]`` for ``receivers[k]``, visible from ``ticks[k]``."""
        if receivers.size == 0:
            return
        self._count += receivers.size
        first = int(ticks.min())
        if int(ticks.max()) == first:
            self._pending.setdefault(first, []).append((receivers, rows))
            return
        for t in np.unique(ticks).tolist():
            m = ticks == t
            self._pending.setdefault(int(t), []).append((receivers[m], rows[m]))

    def open(self, tick: int) -> None:
        """Make the beacons visible at ``tick`` available to :meth:`take`; what was
        visible before and not taken (its receiver was down) is counted in :attr:`untaken`."""
        self._count_untaken()
        chunks = self._pending.pop(tick, None)
        if not chunks:
            self._rows = _EMPTY
            self._span = {}
            return
        if len(chunks) == 1:  # chunks come in (sender, seq) order: a stable sort by receiver
            rec, rows = chunks[0]
            order, ids, lo, hi = np.empty((4, rec.size), dtype=np.int64)
            self._set_open(rows, order, ids, lo, hi, MK.by_receiver(rec, order, ids, lo, hi))
        else:
            rec = np.concatenate([c[0] for c in chunks])
            rows = np.concatenate([c[1] for c in chunks])
            order = np.lexsort((rows[:, 1], rows[:, 0], rec))  # receiver, sender, seq
            rec, self._rows = rec[order], rows[order]
            ids = np.unique(rec)
            lo_ = np.searchsorted(rec, ids, "left").tolist()
            hi_ = np.searchsorted(rec, ids, "right").tolist()
            self._span = dict(zip(ids.tolist(), zip(lo_, hi_, strict=True), strict=True))
        self._count -= rec.size

    def file_and_open(self, receivers: npt.NDArray[np.int64], ticks: npt.NDArray[np.int64], rows: Rows,
                      tick: int) -> None:
        """:meth:`add` then :meth:`open` of ``tick``: in one compiled step when every pair is
        visible at ``tick`` and nothing filed before is (the same beacons, in the same order)."""
        if receivers.size and tick not in self._pending:
            order, ids, lo, hi = np.empty((4, receivers.size), dtype=np.int64)
            m = MK.by_receiver_at(receivers, ticks, tick, order, ids, lo, hi)
            if m >= 0:
                self._count_untaken()
                self._set_open(rows, order, ids, lo, hi, m)
                return
        self.add(receivers, ticks, rows)
        self.open(tick)

    def _count_untaken(self) -> None:
        """What is still open when the next tick opens was never taken (its receiver was down)."""
        if self._span:
            self.untaken += sum(b - a for a, b in self._span.values())

    def _set_open(self, rows: Rows, order: npt.NDArray[np.int64], ids: npt.NDArray[np.int64],
                  lo: npt.NDArray[np.int64], hi: npt.NDArray[np.int64], m: int) -> None:
        """Open ``rows`` in receiver order ``order``: the ``m`` receivers ``ids`` take rows ``lo:hi``."""
        self._rows = rows[order]
        self._span = dict(zip(ids[:m].tolist(), zip(lo[:m].tolist(), hi[:m].tolist(), strict=True), strict=True))

    def open_for(self, receivers: set[int]) -> int:
        """How many beacons are open (visible, not taken) for these receivers."""
        return sum(b - a for r, (a, b) in self._span.items() if r in receivers)

    def open_count(self) -> int:
        return sum(b - a for a, b in self._span.values())

    def take(self, receiver: int) -> Rows:
        span = self._span.pop(receiver, None)
        if span is None:
            return _EMPTY
        return self._rows[span[0]:span[1]]

    def __len__(self) -> int:
        """Beacons filed and not yet opened (in flight)."""
        return self._count


class Transport(Protocol):
    """What agents and the kernel need of a transport: agents hand it their beacons
    (:meth:`broadcast`) and take what is visible to them (:meth:`inbox`); the kernel
    calls :meth:`before_tick` at the start of every tick and :meth:`flush` at the end."""

    name: str
    medium: Medium
    ring: DeliveryRing

    def attach(self, ids: Sequence[int], state: Rows) -> None:
        """Host the agents ``ids``; ``state``: their own scalars, a row each in id order."""

    def broadcast(self, row: tuple[float, ...]) -> None:
        """Hand over one beacon (a row of :class:`cosim.model.beacon.Col`)."""

    def before_tick(self, tick: int) -> None:
        """Deliver what was sent before ``tick`` and open what is visible at it."""

    def flush(self) -> None:
        """Decide what was sent and not yet decided (at the end of the run)."""

    def inbox(self, receiver: int) -> Rows:
        """The beacons visible to ``receiver`` at this tick, ordered by (sender, seq)."""

    def in_flight(self) -> int:
        """(packet, receiver) pairs decided delivered and not yet seen."""

    def stop(self, reason: str) -> None:
        """The run stops early here, for ``reason`` (a component failed): a transport
        shared with other processes tells them, so that they stop at the same point."""

    def close(self) -> None:
        """Release resources (sessions, sockets)."""


class Hosting:
    """The part every transport shares: the hosted agents, their state block, the
    delivery ring they take their beacons from."""

    def __init__(self, medium: Medium) -> None:
        self.medium = medium
        self.ring = DeliveryRing()

    def attach(self, ids: Sequence[int], state: Rows) -> None:
        """Host the agents ``ids`` (sorted); ``state`` is the block whose rows are their
        own scalars in id order (columns :class:`cosim.model.tick.Own`: its first two
        are their true positions, m)."""
        self._ids = np.array(sorted(ids), dtype=np.int64)
        self._state = state

    def inbox(self, receiver: int) -> Rows:
        return self.ring.take(receiver)

    def positions(self) -> Rows:
        """True positions (m) of the hosted agents, in id order."""
        return self._state[:, 0:2]

    def in_flight(self) -> int:
        """(packet, receiver) pairs decided delivered and not yet seen."""
        return len(self.ring) + self.ring.open_count()

    def stop(self, reason: str) -> None:
        """Nothing to tell: the run is in this process alone."""


class InProcess(Hosting):
    """Direct delivery between agents of one process: the beacons of a tick are decided
    for every receiver at the start of the next."""

    name = "inproc"

    def __init__(self, medium: Medium) -> None:
        super().__init__(medium)
        self._outbox: list[tuple[float, ...]] = []
        self._tick = 0  # the last tick begun

    def broadcast(self, row: tuple[float, ...]) -> None:
        """Queue one beacon (a row of :class:`cosim.model.beacon.Col`)."""
        self._outbox.append(row)

    def before_tick(self, tick: int) -> None:
        self._tick = tick
        rec, ticks, prow = self._decide(tick)
        self.ring.file_and_open(rec, ticks, prow, tick)

    def flush(self) -> None:
        """Decide the fate of every queued beacon (they are then in flight), in the
        order of the agents that sent them (as a deployment does: an agent restarted
        after a crash broadcasts last in SimPy's order, but is decided in its place)."""
        self.ring.add(*self._decide(self._tick + 1))

    def _decide(self, until: int) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], Rows]:
        """The beacons sent at tick ``until - 1`` as delivered (:meth:`Medium.deliver`); with a
        MAC, advanced to ``until`` even when there are none."""
        out = self._outbox
        if not out and self.medium.access is None:
            return _NONE, _NONE, _EMPTY
        rows = np.fromiter(chain.from_iterable(out), np.float64, len(out) * WIDTH).reshape(len(out), WIDTH)
        if any(a[ORIGIN] > b[ORIGIN] for a, b in pairwise(out)):  # a restarted agent sent last
            rows = rows[np.argsort(rows[:, ORIGIN], kind="stable")]
        out.clear()
        return self.medium.deliver(rows, self._ids, self.positions(), span=(until - 1, until))

    def close(self) -> None:
        """Nothing to release."""
