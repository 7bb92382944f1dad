"""LinkObserver: gaps, silent senders, late and duplicate packets."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from radios import _est_kernel as E
from radios.estimators import EstimatorParams
from radios.observer import Arrival, LinkObserver

T, MAX_DELAY = 0.1, 0.05


def last_sample_time(obs: LinkObserver, sender: int) -> float:
    """Send time the link's latest estimator sample refers to (the observer keeps it in
    its compiled row; there is no public accessor)."""
    return float(obs._rows[sender][0][E.T_SAMPLE])


def test_gap_counts_as_missed_before_the_packet_that_reveals_it() -> None:
    """seq 0, 1, then 5: 2, 3, 4 are missed. With an EWMA of gain 1/2 the order of the
    samples shows in the value: misses first (0.5, 0.75, 0.875), then the success
    (0.4375); success first would give 0.875."""
    obs = LinkObserver(EstimatorParams("ewma", alpha=0.5), T, MAX_DELAY)
    assert obs.on_packet(7, 0, 0.0) is Arrival.NEW_LINK
    assert obs.on_packet(7, 1, 0.1) is Arrival.IN_ORDER
    assert obs.counts(7) == (2, 0)
    assert obs.on_packet(7, 5, 0.5) is Arrival.AFTER_GAP
    assert obs.counts(7) == (3, 3)
    assert obs.estimate(7) == pytest.approx(0.4375)
    assert last_sample_time(obs, 7) == 0.5  # the latest sample is the packet's own


def test_gap_with_a_window_estimator() -> None:
    obs = LinkObserver(EstimatorParams("window", window=10), T, MAX_DELAY)
    for seq in (10, 11, 15, 16, 20):  # first heard at 10: nothing before it counts
        obs.on_packet(3, seq, seq * T)
    assert obs.counts(3) == (5, 6)
    # the window holds the last 10 samples: 12..14 missed, 15, 16, 17..19 missed, 20
    assert obs.estimate(3) == pytest.approx(0.6)


def test_silent_sender_is_noticed_on_tick() -> None:
    """Beacon k is due at k T + max_delay; a tick at or after that counts it missed, at
    its own send time k T."""
    obs = LinkObserver(EstimatorParams("raw"), T, MAX_DELAY)
    obs.on_packet(2, 0, 0.0)
    obs.on_tick(0.1499)
    assert obs.counts(2) == (1, 0)
    assert obs.estimate(2) == 0.0
    obs.on_tick(0.15)
    assert obs.counts(2) == (1, 1)
    assert last_sample_time(obs, 2) == pytest.approx(0.1)
    obs.on_tick(0.4501)
    assert obs.counts(2) == (1, 4)
    assert last_sample_time(obs, 2) == pytest.approx(0.4)
    assert obs.estimate(2) == 1.0
    obs.on_tick(0.4501)  # nothing new is due
    assert obs.counts(2) == (1, 4)


def test_late_and_duplicate_packets_are_not_counted_twice() -> None:
    obs = LinkObserver(EstimatorParams("window", window=100), T, MAX_DELAY)
    obs.on_packet(4, 0, 0.0)
    obs.on_tick(0.4501)  # 1..4 provisionally missed
    assert obs.counts(4) == (1, 4)
    est = obs.estimate(4)
    assert obs.on_packet(4, 3, 0.3) is Arrival.STALE  # late: already counted missed
    assert obs.counts(4) == (1, 4)
    assert obs.estimate(4) == est
    obs.on_tick(0.46)  # the late packet moved the clock of the link: nothing new due
    assert obs.counts(4) == (1, 4)
    assert obs.on_packet(4, 5, 0.5) is Arrival.IN_ORDER  # 1..4 were accounted already
    assert obs.counts(4) == (2, 4)
    assert obs.on_packet(4, 5, 0.5) is Arrival.STALE  # duplicate
    assert obs.on_packet(4, 4, 0.4) is Arrival.STALE
    assert obs.counts(4) == (2, 4)
    assert obs.estimate(4) == pytest.approx(4 / 6)


def test_reordered_packet_is_stale() -> None:
    obs = LinkObserver(EstimatorParams("raw"), T, MAX_DELAY)
    obs.on_packet(1, 0, 0.0)
    assert obs.on_packet(1, 2, 0.2) is Arrival.AFTER_GAP
    assert obs.on_packet(1, 1, 0.1) is Arrival.STALE
    assert obs.counts(1) == (2, 1)


def test_links_are_independent_and_forgettable() -> None:
    obs = LinkObserver(EstimatorParams("raw"), T, MAX_DELAY)
    obs.on_packet(5, 0, 0.0)
    obs.on_packet(2, 10, 0.0)
    obs.on_packet(5, 3, 0.3)
    assert obs.senders() == [2, 5]
    assert obs.counts(5) == (2, 2) and obs.counts(2) == (1, 0)
    assert math.isnan(obs.estimate(9))
    obs.forget(5)
    assert obs.senders() == [2]
    assert math.isnan(obs.estimate(5))
    assert obs.on_packet(5, 8, 0.8) is Arrival.NEW_LINK  # reborn: its state was lost
    assert obs.counts(5) == (1, 0)
    obs.forget(42)  # forgetting an unknown link is harmless


@settings(max_examples=80, deadline=None)
@given(
    first=st.integers(0, 50),
    n=st.integers(1, 120),
    loss=st.floats(0.0, 0.9),
    rs=st.integers(0, 2**32 - 1),
    tick_every=st.floats(0.005, 0.3),
)
def test_every_beacon_is_accounted_exactly_once(
    first: int, n: int, loss: float, rs: int, tick_every: float
) -> None:
    """Beacons first..first+n-1 sent every T; a random subset is delivered, each within
    the delay bound, in order; ticks come at random-ish times. At the end (a tick at the
    last beacon's deadline) every beacon from the first heard one on is counted once:
    as received if it came, as missed if not."""
    r = np.random.default_rng(rs)
    seqs = np.arange(first, first + n)
    got = r.random(n) >= loss
    got[0] = True  # the link is born with its first packet
    delay = np.sort(r.uniform(0.0, MAX_DELAY * 0.99, n))  # FIFO: arrivals in order
    events = [(s * T + d, 0, int(s)) for s, d, g in zip(seqs, delay, got, strict=True) if g]
    t_end = seqs[-1] * T + MAX_DELAY
    events += [(float(t), 1, -1) for t in np.arange(first * T, t_end, tick_every)]
    events.sort()
    obs = LinkObserver(EstimatorParams("window", window=1000), T, MAX_DELAY)
    for t, kind, s in events:
        if kind == 0:
            assert obs.on_packet(0, s, s * T) is not Arrival.STALE
        else:
            obs.on_tick(t)
    obs.on_tick(t_end + 1e-9)
    received, missed = obs.counts(0)
    assert received == int(got.sum())
    assert received + missed == n
    if n <= 1000:
        assert obs.estimate(0) == pytest.approx(missed / n)
