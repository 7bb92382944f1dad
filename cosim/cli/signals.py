"""SIGINT and SIGTERM for the commands that run a simulation in this process (``cosim run``).

Installed by the command itself (never at import), for the duration of a ``with`` block;
a signal raises only within :meth:`RunSignals.armed`, and only once::

    with RunSignals() as sig:
        with sig.armed(on_stuck=...):    # set-up: a signal stops it, nothing is run
            ...
        result = sim.run(interruptible=partial(sig.armed, on_stop=..., on_stuck=...))
        ...                              # the result, the outputs: a signal is recorded, never raised
    code = sig.code                      # 130 after SIGINT, 143 after SIGTERM, None without one

Within :meth:`~RunSignals.armed` the first signal raises
:class:`~cosim.model.components.Interrupted` (a ``KeyboardInterrupt``) in the main thread
and calls ``on_stop`` (the simulation calls no more user code: it stops as soon as the
user code under way returns control). If control does not come back to the command
within :data:`STOP_BOUND_S` of that signal (user code that hangs and swallows the
interrupt, or sits in C code), or a second signal comes first, a watchdog thread calls
``on_stuck(why)`` (write what is computed, from memory: it needs nothing of the main
thread) and ends the process at once with the signal's exit code. What this cannot
bound: C code that holds the GIL and never lets it go (no Python thread runs then);
only SIGKILL ends that.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

from cosim.model.components import Interrupted

STOP_BOUND_S = 5.0  #: how long the run waits, after a signal, for user code to give control back, s (wall)
SIGNALS = (signal.SIGINT, signal.SIGTERM)

#: ``on_stuck(why)``: write what can be written while the main thread is held (``why``: one line)
OnStuck = Callable[[str], None]


def name(signum: int) -> str:
    """``SIGTERM`` for 15."""
    return signal.Signals(signum).name


class _Watchdog(threading.Thread):
    """Ends the process :data:`STOP_BOUND_S` after a signal (at once on :attr:`now`),
    unless the main thread has control back first (:meth:`settle`)."""

    def __init__(self, bound_s: float, on_stuck: OnStuck | None, signum: int) -> None:
        super().__init__(name="cosim-stop-watchdog", daemon=True)
        self.bound_s = bound_s
        self.on_stuck = on_stuck
        self.signum = signum
        self.now = threading.Event()  #: set by a second signal, or by settle
        self._decided = threading.Lock()  # whoever holds it finishes the run: the main thread or this one
        self._settled = False

    def run(self) -> None:
        again = self.now.wait(self.bound_s)
        if self._settled or not self._decided.acquire(blocking=False):
            return
        sig = name(self.signum)
        why = (f"a second signal after {sig}, while user code still held the run" if again else
               f"user code did not give control back within {self.bound_s:g} s of {sig}")
        try:
            if self.on_stuck is not None:
                self.on_stuck(why)
        except Exception as e:  # writing failed: say so, and leave all the same
            from cosim.cli import errors

            errors.error("cosim run", f"{why}: left at once, and writing the outputs failed: "
                                      f"{type(e).__name__}: {e}")
        finally:
            for stream in (sys.stdout, sys.stderr):
                try:
                    stream.flush()
                except (OSError, ValueError):
                    pass
            os._exit(128 + self.signum)

    def settle(self) -> None:
        """The main thread has control back: the watchdog stands down. If it has taken
        over already, this waits for it to end the process."""
        self._decided.acquire()
        self._settled = True
        self.now.set()


class RunSignals:
    """The handlers of ``signals`` (default SIGINT and SIGTERM) in a command's main thread;
    :attr:`signum` is the first that came (None: none)."""

    def __init__(self, bound_s: float = STOP_BOUND_S, signals: tuple[int, ...] = SIGNALS) -> None:
        self.bound_s = bound_s
        self.signals = signals
        self.signum: int | None = None
        self._armed = False
        self._raised = False
        self._on_stop: Callable[[], None] | None = None
        self._on_stuck: OnStuck | None = None
        self._watch: _Watchdog | None = None
        self._previous: dict[int, Any] = {}

    @property
    def received(self) -> bool:
        return self.signum is not None

    @property
    def code(self) -> int | None:
        """130 after SIGINT, 143 after SIGTERM (the first that came), None without one."""
        return None if self.signum is None else 128 + self.signum

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is None:
            self.signum = signum
        if not self._armed:
            return  # recorded: the command acts on it when it is done
        if self._raised:  # again, before control came back: leave now (with a watchdog)
            if self._watch is not None:
                self._watch.now.set()
            return
        self._raised = True
        if self._on_stuck is not None:
            self._watch = _Watchdog(self.bound_s, self._on_stuck, self.signum)
            self._watch.start()
        if self._on_stop is not None:
            self._on_stop()
        raise Interrupted

    def __enter__(self) -> RunSignals:
        for s in self.signals:
            self._previous[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for s, old in self._previous.items():
            signal.signal(s, old if old is not None else signal.SIG_DFL)

    @contextmanager
    def armed(self, on_stop: Callable[[], None] | None = None, on_stuck: OnStuck | None = None) -> Iterator[None]:
        """Within: the first signal raises :class:`~cosim.model.components.Interrupted`
        (raised at once if one came before) and calls ``on_stop``; with ``on_stuck``, the
        watchdog of the module docstring bounds the wait for control to come back."""
        if self.received:
            raise Interrupted
        self._on_stop, self._on_stuck, self._watch, self._raised = on_stop, on_stuck, None, False
        self._armed = True
        try:
            yield
        finally:
            self._armed = False
            if self._watch is not None:
                self._watch.settle()
            self._watch = None
