"""Real-time pacing of an agent process's windows (``cosim deploy --realtime``).

Every process holds the same absolute schedule: tick ``k`` is due at ``t0 + k dt /
factor``, ``t0`` the wall time the coordinator's ``go`` names (a little ahead of it, so
that start-up is not in it). A window starts when its first tick is due, and not
before (:meth:`WindowPacer.begin`, the :class:`cosim.sim.pacing.Pacer`'s wait); its ticks
are computed at once, then straight away its batch goes out, the others' come in and
the fates are decided (the boundary), in the slack before the next window is due. So
the exchange's latency is hidden whenever a window's work fits in its span, and a
process that falls behind (a window's work longer than the window, or a preemption)
does not wait, it catches up on the schedule.

What it counts: the :class:`~cosim.sim.pacing.Pacer`'s ``missed_ticks`` and ``max_lag_s``
(:meth:`WindowPacer.computed`: each tick of a window taken to start evenly spread over
the window's computing, missed when it starts after its own end), and the unpaced speed
(:meth:`WindowPacer.worked`: simulated time over the wall time of the windows' work,
exchange and fates included), judged once after :data:`cosim.sim.pacing.CALIBRATION_S`
of work from :data:`SETTLE_S` of simulated time on: below :data:`cosim.sim.pacing.HEADROOM` times the factor it is ``slow`` (the
statuses carry it and the coordinator warns).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from typing import Any

from cosim.config import ConfigError
from cosim.sim.pacing import CALIBRATION_S, HEADROOM, Pacer

#: simulated time after which the calibration starts counting, s: the first windows of a
#: run are slower (zenoh's first messages on each route, the first links), and a process
#: that catches up on them afterwards is not too slow
SETTLE_S = 0.5

#: a warm-up put's size, bytes: above zenoh's shared-memory threshold (3 KiB by default)
WARM_BYTES = 8192
WARM_EVERY_S = 0.01  #: warm-up puts this often, s (wall)
WARM_MARGIN_S = 0.03  #: the warm-up ends this long before tick 0 is due, s (wall)


def warm_path(session: Any, key: str, until: float, clock: Callable[[], float] = time.perf_counter,
              sleep: Callable[[float], None] = time.sleep) -> int:
    """Before a real-time run's clock starts: put :data:`WARM_BYTES` on ``key`` (which the
    other processes subscribe to and drop unread) every :data:`WARM_EVERY_S` until
    ``until`` (of ``clock``); returns how many. zenoh sets up its shared memory at a
    session's first put above its threshold to a peer (6 to 40 ms of CPU in the putting
    thread, measured), which was a process's batch of window 1 or 2: now it comes before
    the clock, and the path is in use when the first window is due."""
    payload = bytes(WARM_BYTES)
    n = 0
    while clock() < until:
        session.put(key, payload)
        n += 1
        sleep(max(0.0, min(WARM_EVERY_S, until - clock())))
    return n


class WindowPacer:
    """Paces windows of ticks of ``dt`` (s) at ``factor`` times the wall clock, tick 0 due
    at ``t0`` (of ``clock``; ``clock`` and ``sleep`` are the wall clock's, s, replaceable in tests;
    ``spin_s``: :attr:`cosim.sim.pacing.Pacer.spin_s`)."""

    def __init__(self, dt: float, factor: float, t0: float, clock: Callable[[], float] = time.perf_counter,
                 sleep: Callable[[float], None] = time.sleep, spin_s: float = 0.0) -> None:
        self.pacer = Pacer(dt, factor, clock=clock, sleep=sleep, spin_s=spin_s)
        self.pacer.start_at(t0)
        self.clock = clock
        self.dt = dt
        self.factor = factor
        self.pace_s = 0.0  #: waiting for windows to be due, s
        self.sim_s = 0.0  #: simulated time of the windows worked, s
        self.work_s = 0.0  #: wall time of their work, exchange and fates included, s
        self.slow: float | None = None  #: the unpaced speed, once judged too slow
        self._judged = False
        self._judge = [0.0, 0.0]  # simulated and working time counted for the judgement, s
        self._began = 0.0

    def begin(self, tick: int) -> None:
        """A window starts at ``tick``: wait until it is due."""
        t = self.clock()
        self.pacer.before(tick)
        self._began = self.clock()
        self.pace_s += self._began - t

    def computed(self, start: int, end: int) -> None:
        """The ticks of window ``[start, end)`` are computed (before its exchange)."""
        self.pacer.after(start, end)

    def worked(self, start: int, end: int) -> None:
        """Window ``[start, end)`` is through, its exchange and fates included."""
        sim, work = (end - start) * self.dt, self.clock() - self._began
        self.sim_s += sim
        self.work_s += work
        if self._judged or start * self.dt < SETTLE_S:
            return
        j = self._judge
        j[0] += sim
        j[1] += work
        if j[1] >= CALIBRATION_S:
            self._judged = True
            if j[0] < HEADROOM * self.factor * j[1]:
                self.slow = j[0] / j[1]

    def unpaced_rtf(self) -> float:
        """Simulated over working time: the process's speed without the waits."""
        return self.sim_s / self.work_s if self.work_s > 0 else math.inf

    def stats(self) -> dict[str, Any]:
        """``missed_ticks``, ``max_lag_s``, ``pace_s``, and ``unpaced_rtf`` and ``slow`` once known."""
        out: dict[str, Any] = {"missed_ticks": self.pacer.missed_ticks, "max_lag_s": self.pacer.max_lag_s,
                               "pace_s": self.pace_s}
        if self.work_s > 0:
            out["unpaced_rtf"] = self.unpaced_rtf()
        if self.slow is not None:
            out["slow"] = self.slow
        return out


def check_priority(prio: int | None, realtime: float | None, flag: str = "--realtime-priority") -> None:
    """Refuse ``--realtime-priority PRIO`` (ConfigError naming the flag) unless it is a
    SCHED_FIFO priority this process may take (root, or an ``RLIMIT_RTPRIO`` that high) in
    a real-time run; None (not asked for) passes."""
    if prio is None:
        return
    if realtime is None:
        raise ConfigError(f"{flag} {prio}: only with --realtime (it raises the agent processes' priority "
                          f"to keep the wall clock)")
    lo, hi = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
    if not lo <= prio <= hi:
        raise ConfigError(f"{flag} {prio}: a SCHED_FIFO priority is {lo} to {hi}")
    import resource

    soft = resource.getrlimit(resource.RLIMIT_RTPRIO)[0]
    if os.geteuid() != 0 and not (soft == resource.RLIM_INFINITY or soft >= prio):
        raise ConfigError(f"{flag} {prio}: SCHED_FIFO needs root, CAP_SYS_NICE or an RLIMIT_RTPRIO of at "
                          f"least {prio} (ulimit -r), got {soft}")


def raise_priority(prio: int) -> None:
    """Run this process's thread, and every thread it starts from now on (zenoh's, once
    its session opens), under SCHED_FIFO at ``prio``: the scheduler then wakes it when its
    window is due whatever else the machine runs. A runaway thread cannot lock the machine
    up: Linux leaves ordinary processes 5 % of each second (``sched_rt_runtime_us``)."""
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
