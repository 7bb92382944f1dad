"""What ``cosim run`` and ``cosim deploy`` show while the compiled kernels compile (numba,
the first run after an install or an edit): a line saying so, then on a terminal a
progress bar over the kernels, elsewhere (a pipe, a log) one more line when they are
done. Nothing at all when every kernel loads from numba's cache."""

from __future__ import annotations

import time
from typing import Any

#: what compiling costs, measured (cosim/docs/performance.md, the first run)
ABOUT = "about 10 s on an idle core"


class Compiling:
    """A :data:`radios.kernels.CompileProgress` shown on ``console`` (stderr) for the
    command ``prog``; a context manager (its bar stops on leaving). ``quiet``: shows nothing."""

    def __init__(self, prog: str, console: Any, quiet: bool = False) -> None:
        self.prog = prog
        self.console = console
        self.quiet = quiet
        self.t0: float | None = None  #: when the first kernel started compiling (monotonic s)
        self.done = self.total = 0
        self._bar: Any = None
        self._task: Any = None

    def __call__(self, done: int, total: int, name: str) -> None:
        if self.quiet:
            return
        if self.t0 is None:
            self.t0 = time.monotonic()
            self.console.print(f"{self.prog}: compiling the kernels, once: {ABOUT} (numba caches them for "
                               f"the next runs)", soft_wrap=True, highlight=False)
            if self.console.is_terminal:
                from rich.progress import (
                    BarColumn,
                    MofNCompleteColumn,
                    Progress,
                    TextColumn,
                    TimeElapsedColumn,
                )

                self._bar = Progress(TextColumn("[bold]compiling[/]"), BarColumn(), MofNCompleteColumn(),
                                     TextColumn("kernels"), TimeElapsedColumn(), TextColumn("{task.fields[name]}"),
                                     console=self.console)
                self._bar.start()
                self._task = self._bar.add_task("compile", total=total, name=name)
        self.done, self.total = done, max(total, done)
        if self._bar is not None:
            self._bar.update(self._task, completed=done, total=self.total, name=name)

    def __enter__(self) -> Compiling:
        return self

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            if exc[0] is None:  # done: the static call graph can count a kernel no call reaches
                self._bar.update(self._task, completed=self.total, name="")
            self._bar.stop()
            self._bar = None
        elif self.t0 is not None and exc[0] is None:
            self.console.print(f"{self.prog}: compiled {self.done} kernel{'' if self.done == 1 else 's'} in "
                               f"{time.monotonic() - self.t0:.1f} s", soft_wrap=True, highlight=False)
