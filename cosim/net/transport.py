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
from itertools import chain
from typing import Protocol

import numpy as np
import numpy.typing as npt

from cosim.model.beacon import ORIGIN, RX_WIDTH, WIDTH, Col
from cosim.model.tick import Own
from cosim.net import _medium_kernel as MK
from cosim.net.medium import Medium

Rows = npt.NDArray[np.float64]
_EMPTY = np.empty((0, RX_WIDTH))
_POS_3D = [int(Own.X), int(Own.Y), int(Own.Z)]
_NONE = np.empty(0, dtype=np.int64)
TICK = int(Col.TICK)


class DeliveryRing:
    """Delivered beacons waiting to become visible, by visibility tick.

    Once a tick is opened (:meth:`open`), its beacons are rows ordered by (receiver,
    sender, seq): receiver ``ids[i]`` takes rows ``lo[i]:hi[i]``, once, alone
    (:meth:`take`) or with others (:meth:`take_many`)."""

    def __init__(self) -> None:
        self._pending: dict[int, list[tuple[npt.NDArray[np.int64], Rows]]] = {}
        self._rows: Rows = _EMPTY
        self._ids, self._lo, self._hi = _NONE, _NONE, _NONE
        self._taken = np.zeros(0, dtype=bool)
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
            self._set_open(_EMPTY, _NONE, _NONE, _NONE, _NONE, 0)
            return
        if len(chunks) == 1:  # chunks come in (sender, seq) order: a stable sort by receiver
            rec, rows = chunks[0]
            order, ids, lo, hi = np.empty((4, rec.size), dtype=np.int64)
            self._set_open(rows, order, ids, lo, hi, MK.by_receiver(rec, order, ids, lo, hi))
        else:
            rec = np.concatenate([c[0] for c in chunks])
            rows = np.concatenate([c[1] for c in chunks])
            order = np.lexsort((rows[:, Col.SEQ], rows[:, Col.SENDER], rec))  # receiver, sender, seq
            ids = np.unique(rec)
            srec = rec[order]
            lo = np.searchsorted(srec, ids, "left")
            hi = np.searchsorted(srec, ids, "right")
            self._set_open(rows, order, ids, lo, hi, ids.size)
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
        if self._ids.size:
            self.untaken += self.open_count()

    def _set_open(self, rows: Rows, order: npt.NDArray[np.int64], ids: npt.NDArray[np.int64],
                  lo: npt.NDArray[np.int64], hi: npt.NDArray[np.int64], m: int) -> None:
        """Open ``rows`` in receiver order ``order``: the ``m`` receivers ``ids`` (ascending)
        take rows ``lo:hi``."""
        self._rows = rows[order] if order.size else rows
        self._ids, self._lo, self._hi = ids[:m], lo[:m], hi[:m]
        self._taken = np.zeros(m, dtype=bool)

    def open_for(self, receivers: set[int]) -> int:
        """How many beacons are open (visible, not taken) for these receivers."""
        if not receivers or not self._ids.size:
            return 0
        m = ~self._taken & np.isin(self._ids, np.fromiter(receivers, np.int64, len(receivers)))
        return int((self._hi[m] - self._lo[m]).sum())

    def open_count(self) -> int:
        return int(MK.open_count(self._taken, self._lo, self._hi))

    def take(self, receiver: int) -> Rows:
        """The beacons visible now to ``receiver``, ordered by (sender, seq); once."""
        i = int(np.searchsorted(self._ids, receiver))
        if i == self._ids.size or self._ids[i] != receiver or self._taken[i]:
            return _EMPTY
        self._taken[i] = True
        return self._rows[self._lo[i]:self._hi[i]]

    def take_many(self, receivers: npt.NDArray[np.int64]
                  ) -> tuple[Rows, npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """:meth:`take` for each of ``receivers`` (ascending) at once: the open rows and,
        per receiver, the span ``lo:hi`` of its own (empty if none)."""
        lo, hi = np.empty((2, receivers.size), dtype=np.int64)
        MK.take_spans(self._ids, self._lo, self._hi, self._taken, receivers, lo, hi)
        return self._rows, lo, hi

    def __len__(self) -> int:
        """Beacons filed and not yet opened (in flight)."""
        return self._count


class Outbox:
    """Beacons handed over and not yet decided, one at a time (tuples, :meth:`add`) or in
    blocks (:meth:`add_rows`); :meth:`take` gives them all as rows ordered by send tick, then
    by the agent that really sent them, as every agent sending in its own order would (a
    team's block comes before the beacons of the agents that run their own processes, and
    an agent restarted after a crash sends last)."""

    def __init__(self) -> None:
        self._single: list[tuple[float, ...]] = []
        self._blocks: list[Rows] = []

    def add(self, row: tuple[float, ...]) -> None:
        self._single.append(row)

    def add_rows(self, rows: Rows) -> None:
        if rows.shape[0]:
            self._blocks.append(rows)

    def __bool__(self) -> bool:
        return bool(self._single or self._blocks)

    def take(self) -> Rows:
        """Every beacon handed over, ``(m, WIDTH)`` rows in (send tick, origin) order; emptied."""
        single, blocks = self._single, self._blocks
        if single or len(blocks) != 1:
            w = len(single[0]) if single else WIDTH  # a 3-D run's rows are wider (cosim.model.beacon.WIDTH_3D)
            rows = np.fromiter(chain.from_iterable(single), np.float64, len(single) * w).reshape(len(single), w)
            if blocks:
                rows = np.concatenate([*blocks, rows]) if len(blocks) > 1 or single else blocks[0]
            single.clear()
        else:  # one block (a team's tick)
            rows = blocks[0]
        blocks.clear()
        if rows.shape[0] > 1 and not MK.ordered(rows, TICK, ORIGIN):
            rows = rows[np.lexsort((rows[:, ORIGIN], rows[:, TICK]))]  # stable: a sender's beacons of one tick
            # keep their order
        return rows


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

    def broadcast_rows(self, rows: Rows) -> None:
        """Hand over several beacons at once, ``(m, WIDTH)`` rows in the order of their senders."""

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
        self.dims = 2  #: 3: the agents are in space, their altitudes (Own.Z) in the positions too

    def attach(self, ids: Sequence[int], state: Rows) -> None:
        """Host the agents ``ids`` (sorted); ``state`` is the block whose rows are their
        own scalars in id order (columns :class:`cosim.model.tick.Own`: its first two
        are their true positions, m)."""
        self._ids = np.array(sorted(ids), dtype=np.int64)
        self._state = state

    def in_space(self) -> None:
        """The hosted agents are in space: their positions have the altitude (``Own.Z``)."""
        self.dims = 3

    def inbox(self, receiver: int) -> Rows:
        return self.ring.take(receiver)

    def broadcast_rows(self, rows: Rows) -> None:
        """Each row as :meth:`broadcast` takes it (a transport may do it at once)."""
        for row in rows.tolist():
            self.broadcast(tuple(row))  # type: ignore[attr-defined]

    def positions(self) -> Rows:
        """True positions (m) of the hosted agents, in id order: (k, 2), or in space (k, 3)."""
        return self._state[:, 0:2] if self.dims == 2 else self._state[:, _POS_3D]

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
        self._outbox = Outbox()
        self._tick = 0  # the last tick begun

    def broadcast(self, row: tuple[float, ...]) -> None:
        """Queue one beacon (a row of :class:`cosim.model.beacon.Col`)."""
        self._outbox.add(row)

    def broadcast_rows(self, rows: Rows) -> None:
        """Queue beacons at once (``(m, WIDTH)`` rows)."""
        self._outbox.add_rows(rows)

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
        if not self._outbox and self.medium.access is None and not self.medium.lock_step:
            return _NONE, _NONE, _EMPTY
        rows = self._outbox.take()
        return self.medium.deliver(rows, self._ids, self.positions(), span=(until - 1, until))

    def close(self) -> None:
        """Nothing to release."""
