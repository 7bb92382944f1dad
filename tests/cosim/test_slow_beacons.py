"""Slow beacons (issue 29, TDMA at 10 Hz): the automatic tuning counts a sender as heard
within three beacon intervals at least. With a 100 ms superframe a beacon waits up to an
interval for its slot, so the latest one visible is up to two intervals old: with the
0.1 s timeout some links were held most of the time, their seekers standing still (the
chain's end link 8-9 stayed 27 % below r* for 120 s)."""

from __future__ import annotations

import pytest

from cosim import config

TDMA = ['radio.mac.preset="wirelesshart"', 'esc.j_source="packets"']


@pytest.mark.parametrize(("sets", "timeout"), [
    (["radio.beacon_hz=10.0"], 0.3),  # three intervals
    (["radio.beacon_hz=20.0"], 0.15),
    (["radio.beacon_hz=100.0"], 0.1),  # the default already spans ten intervals: unchanged
    ([], 0.1),  # 1 kHz
    (["radio.beacon_hz=10.0", "neighbours.timeout=0.12"], 0.12),  # the user's own key wins
    (["radio.beacon_hz=10.0", 'esc.tuning="measured-2026"'], 0.1),  # the tuning before issue 14: unchanged
])
def test_a_sender_counts_as_heard_within_three_beacon_intervals(sets: list[str], timeout: float) -> None:
    cfg = config.resolve({}, [*TDMA, *sets])
    assert cfg["neighbours"]["timeout"] == pytest.approx(timeout)
    assert cfg["neighbours"]["hold"] == 0.0 or cfg["neighbours"]["hold"] >= cfg["neighbours"]["timeout"]
