"""SIGTERM treated like Ctrl-C, for the commands that run a simulation.

Installed by the command itself (never at import), for the duration of a
``with`` block::

    with SigtermAsInterrupt() as term:
        ...                      # set-up: a SIGTERM is only recorded
        with term.armed():       # the run: a SIGTERM raises KeyboardInterrupt, which
            result = sim.run()   # the kernel turns into a result with complete = False
        ...                      # writing the outputs: recorded, not raised
    code = errors.TERMINATED if term.received else ...

A SIGTERM during set-up makes :meth:`SigtermAsInterrupt.armed` raise
KeyboardInterrupt at once, so nothing is run; one while the outputs are written
does not cut them short.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any


class SigtermAsInterrupt:
    """A SIGTERM handler for the main thread; ``received`` says whether one came."""

    def __init__(self) -> None:
        self.received = False
        self._armed = False
        self._previous: Any = None

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.received = True
        if self._armed:
            self._armed = False  # one KeyboardInterrupt per run
            raise KeyboardInterrupt

    def __enter__(self) -> SigtermAsInterrupt:
        self._previous = signal.signal(signal.SIGTERM, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        signal.signal(signal.SIGTERM, self._previous if self._previous is not None else signal.SIG_DFL)

    @contextmanager
    def armed(self) -> Iterator[None]:
        """Within: a SIGTERM raises KeyboardInterrupt (raised at once if one came before)."""
        if self.received:
            raise KeyboardInterrupt
        self._armed = True
        try:
            yield
        finally:
            self._armed = False
