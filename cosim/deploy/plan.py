"""What the coordinator's start fixes for one agent process's windows (:class:`WindowPlan`),
and where the process's wall time goes (:class:`SyncStats`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cosim.deploy.schedule import WindowSchedule


@dataclass
class SyncStats:
    """Where an agent process's wall time goes, and real-time misses."""

    windows: int = 0
    wait_s: float = 0.0  #: blocked at boundaries waiting for the other processes' batches, s
    decide_s: float = 0.0  #: decoding, validating and deciding fates, s
    pace_s: float = 0.0  #: sleeping to follow the wall clock (real time), s
    missed_ticks: int = 0  #: ticks that started after their real-time deadline
    late: int = 0  #: delivered pairs whose batch arrived after their visible tick's deadline
    max_lag_s: float = 0.0  #: largest lag behind the wall clock, s
    extra: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {"windows": self.windows, "wait_s": self.wait_s, "decide_s": self.decide_s,
                "pace_s": self.pace_s, "missed_ticks": self.missed_ticks, "late": self.late,
                "max_lag_s": self.max_lag_s, **self.extra}


@dataclass
class WindowPlan:
    """What the coordinator's start message fixes for this process."""

    proc: int
    procs: dict[int, list[int]]  #: every process's agents
    window_ticks: int  #: the longest window, ticks
    total_ticks: int
    #: the longest this process waits for anything of the run (a peer's batch, an
    #: acknowledgement, a word of the coordinator), s (wall): the spec's
    #: ``deploy.process_wait_s``, 2T + 5 for T = ``deploy.timeout_s``
    timeout_s: float
    status_ticks: int
    realtime: float | None = None  #: speed-up factor over the wall clock, or None (virtual time)
    die_after: int | None = None  #: crash fault: once this window is through, the process dies
    resume_window: int = 0  #: a new life after a crash: windows before this one are replayed from the log
    #: the windows (none given: of ``window_ticks`` each)
    schedule: WindowSchedule = field(default_factory=lambda: WindowSchedule(np.zeros(0, dtype=np.int64)))
    #: crashing processes: (the window after which each dies, the one its new life runs live from)
    down: dict[int, tuple[int, int]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not len(self.schedule):
            self.schedule = WindowSchedule.uniform(self.total_ticks, self.window_ticks)
