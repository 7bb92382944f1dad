"""Real-time pacing of a run in one process (``cosim run --realtime [FACTOR]``).

A :class:`Pacer` holds the kernel to ``factor`` times the wall clock: before the
ticks from ``k`` on are computed it waits until the wall clock reaches the time of
tick ``k`` (``t0 + (k - k0) dt / factor``); after them it measures how late they
came. The ticks are computed as fast as ever, only started later, so a paced run's
results are those of the unpaced run, bit for bit. The kernel's first tick (which loads
the compiled kernels) runs before the pacer starts. What it reports
(``summary["realtime"]``, the keys of a paced deployment's): ``factor``,
``missed_ticks`` (ticks finished after their wall-clock deadline), ``ticks``,
``max_lag_s`` (the largest lateness, s) and ``late_packets`` (0 in one process: a
beacon is delivered by simulated time whatever the wall clock does).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

#: a paced run computes at most this much wall time between two waits, s
GRANULE_S = 0.005
#: computing time after which a pacer judges whether the run can keep up, s
CALIBRATION_S = 0.2
#: the unpaced speed, in multiples of the factor, below which a run will fall behind
HEADROOM = 1.5
#: a wait sleeps until this long before its deadline, then naps until it is due, s: a
#: long sleep is woken late by the scheduler (0.1 ms on an idle machine, 1 to 4 ms under load)
SPIN_S = 0.002


def nap() -> None:
    """The shortest sleep (``time.sleep(0)``: the kernel's timer slack, about 50 us on
    Linux): the GIL and the CPU are free meanwhile, and the wake-up is prompt. Under load
    it wakes in time more often than :func:`os.sched_yield`, which hands the CPU to any
    runnable process for its whole slice (measured: cosim/docs/performance.md)."""
    time.sleep(0)


@dataclass
class Pacer:
    """Paces ticks of ``dt`` (s) at ``factor`` times the wall clock (``clock`` and
    ``sleep`` are the wall clock's, s; replaceable in tests)."""

    dt: float
    factor: float = 1.0
    clock: Callable[[], float] = time.perf_counter
    sleep: Callable[[float], None] = time.sleep
    #: the last part of a wait is spent napping (``yield_``, then the clock again, until
    #: due) rather than in one sleep, s (0: one sleep; real-time runs take :data:`SPIN_S`)
    spin_s: float = 0.0
    yield_: Callable[[], None] = nap
    missed_ticks: int = 0
    ticks: int = 0
    max_lag_s: float = 0.0
    busy_s: float = 0.0  #: wall time spent computing (not waiting), s
    elapsed_s: float = 0.0  #: wall time from the first paced tick to the last one computed, s
    #: called once, with the unpaced RTF, when after :data:`CALIBRATION_S` of computing the
    #: run goes slower than :data:`HEADROOM` times the factor (it will fall behind)
    on_slow: Callable[[float], None] | None = None
    _judged: bool = field(default=False, repr=False)
    _t0: float | None = field(default=None, repr=False)
    _k0: int = field(default=0, repr=False)
    _began: float = field(default=0.0, repr=False)

    def __post_init__(self) -> None:
        if not (self.factor > 0 and math.isfinite(self.factor)):
            raise ValueError(f"--realtime factor must be a finite number > 0, got {self.factor!r}")
        if not self.dt > 0:
            raise ValueError(f"dt must be > 0, got {self.dt!r}")

    @property
    def chunk(self) -> int:
        """Ticks computed between two waits: :data:`GRANULE_S` of wall time, at least one."""
        return max(1, int(GRANULE_S * self.factor / self.dt))

    def deadline(self, tick: int) -> float:
        """The wall-clock time (of :attr:`clock`) at which simulated tick ``tick`` is due."""
        if self._t0 is None:
            raise RuntimeError("the pacer has not started: call before() first")
        return self._t0 + (tick - self._k0) * self.dt / self.factor

    def start_at(self, t0: float, tick: int = 0) -> None:
        """Fix the schedule: tick ``tick`` is due at ``t0`` (of :attr:`clock`), e.g. a time
        agreed among processes; otherwise the first :meth:`before` starts it."""
        self._t0, self._k0 = t0, tick

    def before(self, tick: int) -> None:
        """Wait until tick ``tick`` is due (the first call starts the clock)."""
        now = self.clock()
        if self._t0 is None:
            self._t0, self._k0 = now, tick
        self.wait_until(self.deadline(tick), now)
        self._began = self.clock()

    def wait_until(self, due: float, now: float | None = None) -> None:
        """Return at wall time ``due`` (of :attr:`clock`) or at once if it is past: asleep
        until :attr:`spin_s` before it, then napping (:attr:`yield_`) until it comes."""
        now = self.clock() if now is None else now
        if due - now > self.spin_s:
            self.sleep(due - now - self.spin_s)
            now = self.clock()
        while now < due:
            self.yield_()
            now = self.clock()

    def after(self, first: int, end: int) -> None:
        """Ticks ``first`` to ``end - 1`` are computed. Each is taken to have started
        evenly spread over the computing time; one that started after its own end
        (``deadline(k + 1)``) is missed, as in a paced deployment, and its lateness
        (start less ``deadline(k)``) is a lag."""
        now = self.clock()
        busy = now - self._began
        self.elapsed_s = now - (self._t0 or now)
        self.busy_s += busy
        n = end - first
        self.ticks += n
        per = busy / n if n > 0 else 0.0
        for j in range(n):
            start = self._began + j * per
            lag = start - self.deadline(first + j)
            if lag > self.dt / self.factor:
                self.missed_ticks += 1
            self.max_lag_s = max(self.max_lag_s, lag)
        if not self._judged and self.busy_s >= CALIBRATION_S:
            self._judged = True
            if self.on_slow is not None and self.unpaced_rtf() < HEADROOM * self.factor:
                self.on_slow(self.unpaced_rtf())

    def unpaced_rtf(self) -> float:
        """Simulated over computing time so far: the run's speed without the waits."""
        return self.ticks * self.dt / self.busy_s if self.busy_s > 0 else math.inf

    def report(self) -> dict[str, Any]:
        return {"factor": self.factor, "late_packets": 0, "missed_ticks": self.missed_ticks,
                "ticks": self.ticks, "max_lag_s": self.max_lag_s, "unpaced_rtf": self.unpaced_rtf()}
