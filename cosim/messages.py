"""The beacon: what an agent broadcasts every 1/beacon_hz.

Inside the kernel a beacon is one row of floats (so that batches are arrays), in
the order of :data:`FIELDS`. ``x, y, vx, vy`` are what the sender reports (m,
m/s); ``tx, ty`` are its true position at send time, an emulation-only header
that the emulated radio needs to draw the packet's fate at the link's true
distance and that no controller reads (they differ from x, y only under faults).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

FIELDS = ("sender", "seq", "tick", "t_send", "x", "y", "vx", "vy", "tx", "ty")
NF = len(FIELDS)
#: in process a beacon row carries one more column: who really sent it (the
#: transport's knowledge of the origin, which a zenoh key expression gives too)
ORIGIN = NF


class Beacon(NamedTuple):
    sender: int
    seq: int  #: per-sender sequence number, from 0 (plus epoch * 2**32 after restarts)
    tick: int  #: send tick; the send time is tick * dt, s
    t_send: float  #: s
    x: float
    y: float
    vx: float
    vy: float
    tx: float
    ty: float

    @staticmethod
    def from_row(row: np.ndarray) -> Beacon:
        return Beacon(int(row[0]), int(row[1]), int(row[2]), *map(float, row[3:NF]))
