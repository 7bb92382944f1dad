"""Faults at work on the medium: the pairs the radio delivered, acted on by each
medium fault in its order (:meth:`cosim.faults.MediumFault.act`).

:class:`MediumFaults` runs ``partition``, ``burst_loss``, ``corrupt``, ``duplicate`` and
``reorder`` (``blackout`` is the radio's own, :class:`radios.Blackout`); the agents run
their ``clock_offset`` and ``spoof`` faults on their beacons; the kernel runs ``crash``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from cosim.faults import Fault, FaultLog, MediumFault
from cosim.model.beacon import Col

if TYPE_CHECKING:
    from cosim.net.medium import Medium

Ints = npt.NDArray[np.int64]
Rows = npt.NDArray[np.float64]


@dataclass
class Pairs:
    """The delivered pairs the faults act on: receiver, visible tick, the row as received
    and the beacon it came from; what is kept, and the copies made."""

    rec: Ints
    ticks: Ints
    prow: Rows
    b: Ints
    medium: Medium
    log: FaultLog
    seed: int
    dt: float
    keep: npt.NDArray[np.bool_] = field(init=False)
    extra: list[tuple[Rows, Ints, Ints]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.keep = np.ones(self.rec.size, dtype=bool)

    def drop(self, f: Fault, hit: npt.NDArray[np.bool_]) -> None:
        """The pairs ``hit`` are lost to the fault ``f``."""
        n = int(hit.sum())
        if n:
            self.keep &= ~hit
            self.medium.counters.lost["fault"] += n
            self.log.add(f.index, "dropped", n)

    def reject(self, f: Fault, sel: Ints, reason: str, what: str) -> None:
        """The pairs ``sel`` are rejected by their receivers for ``reason`` (``what`` the fault did)."""
        self.keep[sel] = False
        rej = self.medium.counters.rejected
        rej[reason] = rej.get(reason, 0) + int(sel.size)
        self.log.add(f.index, what, sel.size)

    def duplicate(self, f: Fault, sel: npt.NDArray[np.bool_]) -> None:
        """The pairs ``sel`` arrive a second time, one tick later."""
        self.extra.append((self.prow[sel].copy(), self.rec[sel], self.ticks[sel] + 1))
        n = int(sel.sum())
        self.medium.counters.duplicated += n
        self.log.add(f.index, "duplicated", n)

    def result(self) -> tuple[Ints, Ints, Rows, Ints]:
        """(receiver, visible tick, row, beacon index; -1 for a copy) of what is left."""
        k = self.keep
        rec, ticks, prow, b = self.rec[k], self.ticks[k], self.prow[k], self.b[k]
        if self.extra:
            rec = np.concatenate([rec, *(e[1] for e in self.extra)])
            ticks = np.concatenate([ticks, *(e[2] for e in self.extra)])
            prow = np.concatenate([prow, *(e[0] for e in self.extra)])
            b = np.concatenate([b, np.full(sum(e[1].size for e in self.extra), -1, dtype=np.int64)])
        return rec, ticks, prow, b


class MediumFaults:
    """The medium faults of a run, each with what it keeps over the run."""

    def __init__(self, faults: Sequence[Fault], log: FaultLog, seed: int, n_agents: int, dt: float) -> None:
        self.log = log
        self.seed = seed
        self.dt = dt
        self.faults: list[tuple[MediumFault, Any]] = [
            (f, f.state(seed, n_agents)) for f in faults if isinstance(f, MediumFault)]

    def apply(self, rec: Ints, ticks: Ints, prow: Rows, b: Ints, medium: Medium) -> tuple[Ints, Ints, Rows, Ints]:
        """The delivered pairs after every medium fault, in their order."""
        p = Pairs(rec, ticks, prow, b, medium, self.log, self.seed, self.dt)
        for f, state in self.faults:
            on = f.active(p.prow[:, Col.T_SEND]) & p.keep
            if on.any():
                f.act(p, on, state)
        return p.result()
