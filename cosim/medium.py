"""The emulated medium: who can hear a beacon, and when it is first visible.

Wraps :class:`radios.Radio` (the per-packet fate) with the kernel's time grid:
a packet sent at tick ``s`` arriving at ``t_a`` (s) is first visible at tick
``max(s + 1, ceil(t_a / dt))``, i.e. the first tick at or after its arrival and
strictly after its sending. Transports call :meth:`Medium.fates` either at the
sender (in-process: all receivers at once) or at each receiver (zenoh): the
draws are keyed per packet, so where they are made does not change them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from cosim import _medium_kernel as MK
from radios import Radio
from radios._kernels import CAUSE_NAMES

#: above this many candidate receivers a k-d tree finds those within the cutoff
KDTREE_MIN = 64


@dataclass
class PacketCounters:
    """(packet, receiver) accounting."""

    sent: int = 0  #: pairs within the cutoff
    delivered: int = 0  #: handed to a receiver
    lost: dict[str, int] = field(default_factory=lambda: {c: 0 for c in CAUSE_NAMES[1:]})
    late: int = 0  #: arrived after its delivery time (real-time mode)
    rejected: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict[str, object]:
        return {
            "sent": self.sent,
            "delivered": self.delivered,
            "lost": sum(self.lost.values()),
            "lost_by_cause": dict(self.lost),
            "late": self.late,
            "rejected": sum(self.rejected.values()),
            "rejected_by_reason": dict(self.rejected),
        }


class Medium:
    """Per-packet fate on the kernel's tick grid."""

    def __init__(self, radio: Radio, dt: float) -> None:
        self.radio = radio
        self.dt = dt
        self.cutoff = radio.params.cutoff
        self.counters = PacketCounters()

    def pairs(self, rows: npt.NDArray[np.float64], candidates: npt.NDArray[np.int64],
              positions: npt.NDArray[np.float64]
              ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """(beacon index, receiver, true distance) of every pair within the cutoff,
        ordered by beacon then receiver. ``positions``: of ``candidates`` at send time."""
        m, c = rows.shape[0], candidates.size
        if c > KDTREE_MIN:
            from scipy.spatial import cKDTree

            near = cKDTree(rows[:, 8:10]).sparse_distance_matrix(
                cKDTree(positions), self.cutoff * (1 + 1e-9), output_type="ndarray")
            order = np.lexsort((near["j"], near["i"]))
            bi, ci = near["i"][order].astype(np.int64), near["j"][order].astype(np.int64)
            out_b = np.empty(bi.size, dtype=np.int64)
            out_r = np.empty(bi.size, dtype=np.int64)
            out_d = np.empty(bi.size)
            q = MK.indexed_pairs(rows, candidates, positions, self.cutoff, bi, ci, out_b, out_r, out_d)
            return out_b[:q], out_r[:q], out_d[:q]
        out_b = np.empty(m * c, dtype=np.int64)
        out_r = np.empty(m * c, dtype=np.int64)
        out_d = np.empty(m * c)
        q = MK.all_pairs(rows, candidates, positions, self.cutoff, out_b, out_r, out_d)
        return out_b[:q], out_r[:q], out_d[:q]

    def fates(self, rows: npt.NDArray[np.float64], candidates: npt.NDArray[np.int64],
              positions: npt.NDArray[np.float64]
              ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """For the beacons ``rows`` (sorted by tick, sender, seq) and the receivers
        ``candidates`` at true ``positions`` (k, 2) at send time: the delivered pairs
        as (receiver, first visible tick, beacon index)."""
        b, rec, dist = self.pairs(rows, candidates, positions)
        k = rec.size
        if k == 0:
            z = np.zeros(0, dtype=np.int64)
            return z, z, z
        fate = self.radio.decide_pairs(rows[b, 0].astype(np.int64), rows[b, 1].astype(np.int64),
                                       rows[b, 3], rec, dist)
        counts = np.zeros(len(CAUSE_NAMES), dtype=np.int64)
        out_r = np.empty(k, dtype=np.int64)
        out_t = np.empty(k, dtype=np.int64)
        out_b = np.empty(k, dtype=np.int64)
        q = MK.visible(fate.cause, fate.arrival, b, rec, rows, self.dt, counts, out_r, out_t, out_b)
        c = self.counters
        c.sent += k
        if q < k:
            for code in (np.flatnonzero(counts[1:]) + 1).tolist():
                c.lost[CAUSE_NAMES[code]] += int(counts[code])
        return out_r[:q], out_t[:q], out_b[:q]

    def lookahead_ticks(self) -> int:
        """Smallest possible send-to-visible distance, ticks (>= 1)."""
        return max(1, math.ceil(self.radio.params.delay.min / self.dt - 1e-9))
