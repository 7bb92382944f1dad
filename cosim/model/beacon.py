"""The beacon: what an agent broadcasts every 1/beacon_hz, as one row of floats.

Inside the kernel a beacon is one row of floats (so that batches are arrays), its
columns named once by :class:`Col`. ``x, y, vx, vy`` are what the sender reports
(m, m/s); ``tx, ty`` are its true position at send time, an emulation-only header
that the emulated radio needs to draw the packet's fate at the link's true
distance and that no controller reads (they differ from x, y only under faults);
``origin`` is who really sent it (the transport's knowledge, which a zenoh key
expression or a batch entry gives too; it differs from ``sender`` only for a spoof).
Every row sent has all of them (:data:`WIDTH` columns).

A row as received has one column more, ``snr``: the SNR (dB) the receiver's radio
reported the packet with. It is the receiver's own measurement, never on the wire:
the medium sets it where it decides the packet's fate for that receiver
(:class:`cosim.net.medium.Medium`), NaN when nothing reads it (:data:`RX_WIDTH` columns).

A run in three dimensions (``scenario.dimensions = 3``) has three columns more, after the
SNR: ``z, vz, tz``, the sender's reported altitude, climb rate and true altitude. Its rows
are :data:`WIDTH_3D` wide, sent and received alike (the SNR column NaN until received):
a planar run's rows, and the wire, stay as they are.

The sequence number counts the sender's lives in its high part: ``life * EPOCH + n``
(:data:`radios.kernels.EPOCH`), so a restarted agent's beacons start a new life.
"""

from __future__ import annotations

from enum import IntEnum

from radios.kernels import EPOCH


class Col(IntEnum):
    """Columns of a beacon row."""

    SENDER = 0  #: the agent id it claims to come from
    SEQ = 1  #: life * EPOCH + per-life sequence number, from 0
    TICK = 2  #: send tick (the send time is tick * dt)
    T_SEND = 3  #: send time as stamped by the sender, s
    X = 4  #: reported position, m
    Y = 5
    VX = 6  #: reported velocity, m/s
    VY = 7
    TX = 8  #: true position at send time, m (emulation header)
    TY = 9
    ORIGIN = 10  #: the agent that really sent it
    SNR = 11  #: received only: the SNR it was received with, as reported, dB (NaN: not measured)
    Z = 12  #: 3-D rows only: reported altitude, m
    VZ = 13  #: 3-D rows only: reported climb rate, m/s
    TZ = 14  #: 3-D rows only: true altitude at send time, m (emulation header)


#: what a beacon record on the wire carries: every column but the origin and the SNR
FIELDS = tuple(c.name.lower() for c in Col if c < Col.SNR and c != Col.ORIGIN)
NF = len(FIELDS)
ORIGIN = int(Col.ORIGIN)
SNR = int(Col.SNR)
WIDTH = SNR  #: columns of a beacon row as sent (every column but the SNR)
RX_WIDTH = SNR + 1  #: columns of a beacon row as received (with the SNR)
WIDTH_3D = len(Col)  #: columns of a beacon row of a 3-D run, sent and received


def rx_width(sent: int) -> int:
    """Columns of a beacon row as received, of rows sent ``sent`` wide."""
    return RX_WIDTH if sent <= WIDTH else sent

__all__ = ["EPOCH", "FIELDS", "NF", "ORIGIN", "RX_WIDTH", "SNR", "WIDTH", "WIDTH_3D", "Col", "rx_width"]
