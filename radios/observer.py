"""What a receiver learns about its links from the packets that reach it.

Each packet carries ``(sender, seq, t_send)``. A receiver that sees seq ``n``
after ``m`` knows that ``m+1 .. n-1`` were missed; their send times are
interpolated between the two it saw. A sender that falls silent is noticed too:
when a beacon interval ``T`` has passed beyond the last one heard plus the
largest delay the link can have, the beacons that should have arrived count as
missed (provisionally: a later packet confirms them and is not counted twice).
A packet whose number was already accounted for (a duplicate, or a packet
that overtook the ones before it on a link that reorders) is reported, not
counted again. Every missed beacon, from a gap or from silence, is a lost sample:
for the ``snr`` estimator a loss in its censored likelihood.

The arithmetic lives in :mod:`radios._est_kernel` (compiled), shared with the
co-simulation's agents.
"""

from __future__ import annotations

import math
from enum import Enum

import numpy as np

from radios import _est_kernel as E
from radios.estimators import EstimatorParams


class Arrival(Enum):
    NEW_LINK = E.NEW_LINK
    IN_ORDER = E.IN_ORDER
    AFTER_GAP = E.AFTER_GAP
    STALE = E.STALE  #: seq already accounted for (duplicate or reordered)


class LinkObserver:
    """Per-receiver bookkeeping of its incoming links and their outage estimates.

    ``interval``: the senders' beacon interval, s; ``max_delay``: the largest time
    from sending to being seen, s.
    """

    def __init__(self, params: EstimatorParams, interval: float, max_delay: float) -> None:
        self.params = params
        self.interval = interval
        self.max_delay = max_delay
        self._ep = params.array()
        self._rows: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def on_packet(self, sender: int, seq: int, t_send: float, snr_db: float = math.nan) -> Arrival:
        """Account for a received packet, sent at ``t_send`` (s) and received with the
        reported SNR ``snr_db`` (dB; NaN: none, which only the ``snr`` estimator reads);
        updates the link's estimator."""
        link = self._rows.get(sender)
        new = link is None
        if link is None:
            link = (np.zeros(E.ROW), np.zeros(self.params.window))
            self._rows[sender] = link
        code = E.observe_packet_snr(link[0], link[1], self._ep, new, float(seq), float(t_send),
                                    float(snr_db))
        return Arrival(code)

    def on_tick(self, now: float) -> None:
        """Count beacons that should have been seen by ``now`` (s) and were not."""
        for row, win in self._rows.values():
            E.observe_silence(row, win, self._ep, now, self.interval, self.max_delay)

    def forget(self, sender: int) -> None:
        """Drop a link (it died); its state is lost."""
        self._rows.pop(sender, None)

    def senders(self) -> list[int]:
        return sorted(self._rows)

    def counts(self, sender: int) -> tuple[int, int]:
        """(received, missed) on the link from ``sender``."""
        row = self._rows[sender][0]
        return int(row[E.RECEIVED]), int(row[E.MISSED])

    def estimate(self, sender: int) -> float:
        """Estimated outage of the link from ``sender`` (nan if never heard)."""
        link = self._rows.get(sender)
        return float(E.est_value(link[0], self._ep)) if link else math.nan
