"""The other agent processes' batches, as one agent process gathers them, window by window.

Every agent process publishes its batch of window ``w`` (every beacon its agents sent
in it, one put, to the other sessions only) on ``cosim/<run>/win/<p>`` and takes the
others' from a zenoh FIFO channel on ``cosim/<run>/win/**`` (:mod:`cosim.deploy.inbox`);
it decides window
``w`` as soon as it holds the batch of ``w`` of every process *expected* to send
one: every live process of the run but itself and those down after a crash fault
(from the window after the one of the crash to the one before the restart).

What it takes of authenticated input (the rest is dropped and counted by reason):

* the tag first, on the sending process's key and bound to the instance the
  coordinator admitted for it (its new life's after a crash: announced by the
  coordinator's ``restart``), so a batch moved to another key, made by anyone
  without the secret, of an earlier run of the same id or of an earlier life fails
  (``mac``);
* then the header: of this run, the key's process (``proc``), a length that fits;
* one batch per process and window, only for the window the receiver is at or the
  next one (no process can be two windows ahead of another: it would need the
  receiver's batch of the window in between), spanning that window's ticks
  (``window``). A real batch replayed, as it was, is the one already taken or one
  for a window already decided: ``window`` too.

The entries are checked when the window is decided (:meth:`cosim.net.wire_check.Validator.aggregate`).
"""

from __future__ import annotations

from cosim.deploy.schedule import WindowSchedule
from cosim.net import auth, wire, zsession


def batch_channels(a: auth.RunAuth, keys: zsession.Keys, me: int, instances: dict[int, str]) -> dict[int, auth.Channel]:
    """The tags of the other processes' batches (all but ``me``): each on its own key, bound to
    the instance admitted for it."""
    return {p: a.channel("batch", keys.win(p), i) for p, i in instances.items() if p != me}


class Peers:
    """The batches of the other processes of a run, for process ``me``.

    ``instances``: the instance admitted for each process (its batches' tags are
    bound to it); ``down``: a crashing process -> (the window after which it dies,
    the window its new life runs live from); ``lay``: the run's records (in space:
    :data:`cosim.net.wire.SPACE`)."""

    def __init__(self, a: auth.RunAuth, keys: zsession.Keys, me: int, instances: dict[int, str],
                 schedule: WindowSchedule, rejected: dict[str, int], down: dict[int, tuple[int, int]],
                 lay: wire.Layout = wire.PLANAR) -> None:
        self.me = me
        self.lay = lay
        self.keys = keys
        self.auth = a
        self.run = wire.run_hash(keys.run_id)
        self.schedule = schedule
        self._ends = [0, *schedule.ends.tolist()]  # window w is ticks [_ends[w], _ends[w + 1])
        self.rejected = rejected
        self.live = set(instances)  #: the processes not lost
        self.down = dict(down)
        self.life = {p: 0 for p in instances}  #: the life whose instance each process's channel is bound to
        self.acked: set[int] = set()  #: processes whose results the coordinator acknowledged
        self._ch = batch_channels(a, keys, me, instances)
        self._order = sorted(p for p in instances if p != me)
        self._got: dict[int, dict[int, tuple[bytes, float]]] = {}  # window -> proc -> (batch, arrival)
        self._held: dict[int, bytes] = {}  # a restarting process: what failed its old instance's tag
        self._last: dict[int, bytes] = {}  # the last batch taken from each process, as it came
        self._expected: tuple[int, list[int]] = (-1, [])  # (window, expected(window)), kept: asked often
        self._key_proc = {keys.win(p): p for p in instances}  # key expression -> process

    # -- who sends what --------------------------------------------------------------
    def is_down(self, p: int, w: int) -> bool:
        """Whether process ``p`` sends no batch of window ``w`` (between its crash and its new life)."""
        d = self.down.get(p)
        return d is not None and d[0] < w < d[1]

    def expected(self, w: int) -> list[int]:
        """The others that must send a batch of window ``w``, in process order."""
        if self._expected[0] != w:
            self._expected = (w, [p for p in self._order if p in self.live and not self.is_down(p, w)])
        return self._expected[1]

    def proc_of(self, key: str) -> int | None:
        """The process whose batches travel on ``key`` (None: not a process of the run)."""
        return self._key_proc.get(key)

    def logged(self, w: int) -> bool:
        """Whether a new life will replay window ``w`` (another process is down in it): the
        coordinator logs its batches, so this process publishes its own even if nobody
        else waits for it."""
        return any(self.is_down(p, w) for p in self.down if p != self.me and p in self.live)

    def new_life(self, p: int, life: int, instance: str) -> None:
        """The coordinator admitted ``instance`` as life ``life`` of process ``p``: its
        batches are checked against it from now on (one held back is checked again)."""
        if p == self.me or p not in self.life or life <= self.life[p]:
            return
        self.life[p] = life
        self._ch[p] = self.auth.channel("batch", self.keys.win(p), instance)
        self._expected = (-1, [])
        held = self._held.pop(p, None)
        if held is not None:
            self.take(p, held, 0.0, -1)

    def lose(self, p: int) -> None:
        """Process ``p`` is gone: no batch of it is expected or used any more."""
        self.live.discard(p)
        self._expected = (-1, [])

    # -- intake ------------------------------------------------------------------------
    def take(self, p: int | None, payload: bytes, arrived: float, at: int) -> int | None:
        """A payload on process ``p``'s key (None: not a process key) while the receiver is
        at window ``at`` (-1: a batch held back, whose window is checked as it comes);
        returns the window of the batch if it was taken (None: dropped, held or known)."""
        ch = self._ch.get(p) if p is not None else None
        if p is None or ch is None:
            wire.count(self.rejected, "proc")
            return None
        if p not in self.live:
            return None  # lost: its late batches no longer count
        body = ch.open(payload)
        if body is None:
            if p in self.down and self.life[p] == 0 and self.down[p][1] < len(self.schedule):
                old = self._held.get(p)  # perhaps its new life's, come before the restart: checked then
                self._held[p] = payload
                if old is not None:
                    wire.count(self.rejected, "mac")
                return None
            wire.count(self.rejected, "mac")
            return None
        head = wire.sent_batch(body, p, self.rejected, self.run, self.lay)
        if head is None:
            return None
        w = head.window
        got = self._got.get(w)
        if (at >= 0 and not at <= w <= at + 1) or w >= len(self._ends) - 1 or head.start_tick != self._ends[w] \
                or head.end_tick != self._ends[w + 1] or (got is not None and p in got):
            if payload != self._last.get(p):  # not the batch it sent again for a new life (see resend)
                wire.count(self.rejected, "window")
            return None
        if got is None:
            got = self._got[w] = {}
        got[p] = (body, arrived)
        self._last[p] = payload
        return w

    def reborn(self, p: int, w: int) -> bool:
        """Whether ``w`` is the window a new life of process ``p`` runs live from: its batch
        of it came on the same link as, and after, its subscriber's declaration, so a batch
        published to it from now on reaches it."""
        d = self.down.get(p)
        return d is not None and self.life.get(p, 0) > 0 and w == d[1]

    def has(self, w: int, p: int) -> bool:
        return p in self._got.get(w, ())

    def complete(self, w: int) -> bool:
        """Whether every expected batch of window ``w`` is here."""
        got = self._got.get(w)
        for p in self.expected(w):
            if got is None or p not in got:
                return False
        return True

    def missing(self, w: int) -> list[int]:
        """The expected processes whose batch of window ``w`` is not here yet."""
        got = self._got.get(w, {})
        return [p for p in self.expected(w) if p not in got]

    def gather(self, w: int) -> tuple[list[bytes], int, float]:
        """The batches of window ``w`` (every expected one must be here), in process order;
        their flags or-ed together; the latest arrival (``time.perf_counter()``). What is
        kept of windows up to ``w`` is dropped."""
        got = self._got.get(w, {})
        batches, flags, arrived = [], 0, 0.0
        for p in self.expected(w):
            body, t = got[p]
            batches.append(body)
            flags |= wire.BATCH.unpack_from(body)[5]
            arrived = max(arrived, t)
        for k in [k for k in self._got if k <= w]:
            del self._got[k]
        return batches, flags, arrived
