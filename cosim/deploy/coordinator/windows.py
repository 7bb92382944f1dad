"""The windows as the coordinator follows them, in runs with crash faults only: a batch
per live process and window, checked and filed; once a window's are all in, they go
to the log a new life replays (as one aggregate), and the crash plan moves on.

The agent processes do not wait for any of this: they exchange their batches among
themselves. The coordinator subscribes to them only when a crash fault may need a
replay, and may lag behind the processes by any number of windows (each process's
batches come in the order it sent them)."""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from cosim.deploy.coordinator.plan import Plan
from cosim.deploy.coordinator.roster import Roster
from cosim.deploy.protocol import proc_of_key
from cosim.net import wire, wire_check


class WindowLog:
    """The aggregates of the windows logged so far, in a temporary file (one per window)."""

    def __init__(self) -> None:
        self._file: Any = tempfile.TemporaryFile()
        self._index: list[tuple[int, int]] = []  # per window: (offset, length) in the file

    def append(self, aggregate: bytes) -> None:
        self._index.append((self._file.tell(), len(aggregate)))
        self._file.write(aggregate)

    def index(self, windows: int) -> list[tuple[int, int]]:
        """(offset, length) of each of the first ``windows`` windows logged."""
        return self._index[:windows]

    def read(self, entries: list[tuple[int, int]]) -> list[bytes]:
        """The logged aggregates at ``entries`` (offset, length)."""
        out = []
        for off, n in entries:
            self._file.seek(off)
            out.append(self._file.read(n))
        self._file.seek(0, 2)
        return out

    def close(self) -> None:
        self._file.close()


class Windows:
    """Checks the batches of the processes in ``roster`` against ``plan``'s windows and
    logs each window's into ``log`` (None: nothing to log), counting what it drops into
    ``rejected``; ``on_logged(w)`` once window ``w`` is logged."""

    def __init__(self, plan: Plan, run_hash: int, roster: Roster, rejected: dict[str, int],
                 log: WindowLog | None, on_logged: Callable[[int], None]) -> None:
        self.plan = plan
        self.run_hash = run_hash
        self.roster = roster
        self.rejected = rejected
        self.log = log
        self.on_logged = on_logged
        self._bv = wire_check.Validator(run_hash, plan.n, plan.dt, semantic=False, dims=plan.run.team.dims)  # entries
        self.reset()

    def reset(self) -> None:
        """Back to before the first window."""
        self._w = 0  # the window whose batches are being logged (crash faults only)
        self.tick_seen = 0  #: the furthest tick a process's status said it reached
        self.pending: dict[int, dict[int, bytes]] = {}  #: window -> process -> its batch
        self.halted = False  #: the run is stopping: nothing more is logged

    @property
    def window(self) -> int:
        """The window whose batches are being logged: every earlier one is (crash faults only)."""
        return self._w

    def halt(self) -> None:
        self.halted = True

    def saw_tick(self, tick: int) -> None:
        self.tick_seen = max(self.tick_seen, tick)

    def progress_tick(self) -> int:
        """The tick the run has reached: the log's, or the processes' statuses' if further."""
        p = self.plan
        logged = p.schedule.span(self._w)[0] if self._w < p.n_windows else p.total_ticks
        return min(max(logged, self.tick_seen), p.total_ticks)

    def batch(self, key: str, payload: bytes) -> None:
        """A process's batch: its tag checked (bound to the instance that joined as that
        process), its header and entries checked, and filed; the window is logged once
        every live process's is in."""
        p = proc_of_key(key)
        info = self.roster.get(p)
        if p is None or info is None:
            wire.count(self.rejected, "proc")
            return
        if not info.alive:
            return  # declared lost: its late batches no longer count
        if payload == info.last_batch:
            return  # sent again for a new life (cosim.deploy.sync): taken already
        body = info.batch_ch.open(payload, key) if info.batch_ch is not None else None
        if body is None:
            wire.count(self.rejected, "mac")
            return
        info.last_batch, payload = payload, body
        head = wire.sent_batch(payload, p, self.rejected, self.run_hash, self._bv.layout)
        if head is None:
            return
        window, start, end, n = head.window, head.start_tick, head.end_tick, head.count
        got = self.pending.get(window)
        if not self._w <= window < self.plan.n_windows or (start, end) != self.plan.schedule.span(window) \
                or (got is not None and p in got):
            wire.count(self.rejected, "window")
            return
        if n and not self._entries_ok(payload, n, p, start, end):
            return
        info.last_seen = time.monotonic()
        info.restarting = False
        if got is None:
            got = self.pending[window] = {}
        got[p] = payload
        self.advance()

    def _entries_ok(self, payload: bytes, n: int, p: int, start: int, end: int) -> bool:
        """Whether every entry of a batch from process ``p`` passes the integrity checks
        (one of its agents as origin, a send tick in the window, a finite true position,
        sequence numbers growing within the batch); if not, the whole batch is dropped
        and its failures counted by reason (a forged batch must not take the place of
        the real one)."""
        bad: dict[str, int] = {}
        self._bv.last_seq[:] = -1  # per batch: the receivers check the sequence across windows
        self._bv.records(payload, wire.HEADER_SIZE, n, bad, start, end,
                         owner=np.full(n, p, dtype=np.int64), proc_of=self.roster.proc_of)
        for reason, k in bad.items():
            wire.count(self.rejected, reason, k)
        return not bad

    def advance(self) -> None:
        """Log every window whose batches are all in, in order, and move the crash plan on."""
        plan = self.plan
        while not self.halted and self._w < plan.n_windows:
            got = self.pending.get(self._w)
            live = self.roster.barrier()
            if got is None or not all(p in got for p in live):
                return
            start, end = plan.schedule.span(self._w)
            flags = wire.FLAG_LAST if self._w == plan.n_windows - 1 else 0
            del self.pending[self._w]
            if self.log is not None and any(c.back_window > self._w for c in plan.crashes):
                self.log.append(wire.encode_aggregate([got[p] for p in live], self.run_hash, self._w, start, end,
                                                      flags, self._bv.layout))  # a new life will replay it
            self._w += 1
            self.on_logged(self._w - 1)
