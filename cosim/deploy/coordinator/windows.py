"""The windows as the coordinator follows them, in runs with crash faults only: a batch
per live process and window, checked and filed; once a window's are all in, they go
to the log a new life replays (as one aggregate), and the crash plan moves on.

The agent processes do not wait for any of this: they exchange their batches among
themselves. The coordinator subscribes to them only when a crash fault may need a
replay, and may lag behind the processes by any number of windows (each process's
batches come in the order it sent them)."""

from __future__ import annotations

import time

import numpy as np

from cosim.deploy.coordinator.replay import Replay
from cosim.deploy.protocol import proc_of_key
from cosim.net import wire


class Windows(Replay):
    """Checks the batches and logs each window's."""

    def _batch(self, key: str, payload: bytes) -> None:
        """A process's batch: its tag checked (bound to the instance that joined as that
        process), its header and entries checked, and filed; the window is logged once
        every live process's is in."""
        p = proc_of_key(key)
        info = self.procs.get(p) if p is not None else None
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
        head = wire.sent_batch(payload, p, self.rejected, self.run_hash)
        if head is None:
            return
        window, start, end, n = head.window, head.start_tick, head.end_tick, head.count
        got = self._pending.get(window)
        if not self._w <= window < self.n_windows or (start, end) != self.schedule.span(window) \
                or (got is not None and p in got):
            wire.count(self.rejected, "window")
            return
        if n and not self._entries_ok(payload, n, p, start, end):
            return
        info.last_seen = time.monotonic()
        info.restarting = False
        if got is None:
            got = self._pending[window] = {}
        got[p] = payload
        self._advance()

    def _entries_ok(self, payload: bytes, n: int, p: int, start: int, end: int) -> bool:
        """Whether every entry of a batch from process ``p`` passes the integrity checks
        (one of its agents as origin, a send tick in the window, a finite true position,
        sequence numbers growing within the batch); if not, the whole batch is dropped
        and its failures counted by reason (a forged batch must not take the place of
        the real one)."""
        bad: dict[str, int] = {}
        self._bv.last_seq[:] = -1  # per batch: the receivers check the sequence across windows
        self._bv.records(payload, wire.HEADER_SIZE, n, bad, start, end,
                         owner=np.full(n, p, dtype=np.int64), proc_of=self._proc_of)
        for reason, k in bad.items():
            wire.count(self.rejected, reason, k)
        return not bad

    def _advance(self) -> None:
        """Log every window whose batches are all in, in order, and move the crash plan on."""
        while self._stopped is None and self._w < self.n_windows:
            got = self._pending.get(self._w)
            live = self._barrier()
            if got is None or not all(p in got for p in live):
                return
            start, end = self.schedule.span(self._w)
            flags = wire.FLAG_LAST if self._w == self.n_windows - 1 else 0
            del self._pending[self._w]
            if self._log_file is not None and any(c.back_window > self._w for c in self.crashes):
                agg = wire.encode_aggregate([got[p] for p in live], self.run_hash, self._w, start, end, flags)
                self._log_index.append((self._log_file.tell(), len(agg)))  # a new life will replay it
                self._log_file.write(agg)
            self._w += 1
            self._crash_plan(self._w - 1)
