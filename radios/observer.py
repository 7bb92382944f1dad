"""What a receiver learns about its links from the packets that reach it.

Each packet carries ``(sender, seq, t_send)``. A receiver that sees seq ``n``
after ``m`` knows that ``m+1 .. n-1`` were missed; their send times are
interpolated between the two it saw. A sender that falls silent is noticed too:
when a beacon interval ``T`` has passed beyond the last one heard plus the
largest delay the link can have, the beacons that should have arrived count as
missed (provisionally: a later packet confirms them and is not counted twice).
A packet whose number was already accounted for (a duplicate, or a packet
that overtook the ones before it on a link that reorders) is reported, not
counted again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

from radios.estimators import EstimatorParams, OutageEstimator


class Arrival(Enum):
    NEW_LINK = "new_link"
    IN_ORDER = "in_order"
    AFTER_GAP = "after_gap"
    STALE = "stale"  #: seq already accounted for (duplicate or reordered)


@dataclass
class _Link:
    est: OutageEstimator
    last_seq: int  #: highest seq heard
    last_t: float  #: its send time, s
    accounted: int  #: highest seq counted (heard or inferred missed)
    received: int = 1
    missed: int = 0


@dataclass
class LinkObserver:
    """Per-receiver bookkeeping of its incoming links and their outage estimates.

    ``interval``: the senders' beacon interval, s; ``max_delay``: the largest delay
    a packet can have, s (the radio's delay model bound).
    """

    params: EstimatorParams
    interval: float
    max_delay: float
    links: dict[int, _Link] = field(default_factory=dict)

    def on_packet(self, sender: int, seq: int, t_send: float) -> Arrival:
        """Account for a received packet; updates the link's estimator."""
        link = self.links.get(sender)
        if link is None:
            est = self.params.make()
            est.update(1.0, t_send)
            self.links[sender] = _Link(est, seq, t_send, seq)
            return Arrival.NEW_LINK
        if seq <= link.accounted:
            if seq > link.last_seq:  # it was provisionally counted missed, but came
                link.last_seq, link.last_t = seq, t_send
            return Arrival.STALE
        gap = seq - link.accounted - 1
        if gap > 0:
            t0, s0 = link.last_t, link.last_seq
            step = (t_send - t0) / (seq - s0)
            for k in range(link.accounted + 1, seq):
                link.est.update(0.0, t0 + step * (k - s0))
            link.missed += gap
        link.est.update(1.0, t_send)
        link.received += 1
        link.last_seq, link.last_t, link.accounted = seq, t_send, seq
        return Arrival.AFTER_GAP if gap > 0 else Arrival.IN_ORDER

    def on_tick(self, now: float) -> None:
        """Count beacons that should have arrived by ``now`` (s) and did not."""
        for link in self.links.values():
            due = math.floor((now - self.max_delay - link.last_t) / self.interval + 1e-9)
            expected = link.last_seq + due
            while link.accounted < expected:
                link.accounted += 1
                link.est.update(0.0, link.last_t + (link.accounted - link.last_seq) * self.interval)
                link.missed += 1

    def forget(self, sender: int) -> None:
        """Drop a link (it died); its state is lost."""
        self.links.pop(sender, None)

    def estimate(self, sender: int) -> float:
        """Estimated outage of the link from ``sender`` (nan if never heard)."""
        link = self.links.get(sender)
        return link.est.value if link else math.nan
