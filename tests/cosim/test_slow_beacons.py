"""Slow beacons (issue 29, TDMA at 10 Hz): the automatic tuning counts a sender as heard
within three beacon intervals at least. With a 100 ms superframe a beacon waits up to an
interval for its slot, so the latest one visible is up to two intervals old: with the
0.1 s timeout some links were held most of the time, their seekers standing still (the
chain's end link 8-9 stayed 27 % below r* for 120 s). And where the graph changes, the snr
estimator's ten beacons are at most 0.5 s: a Gabriel link lives seconds."""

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


@pytest.mark.parametrize(("sets", "tau"), [
    (['neighbours.rule="gabriel"', "radio.beacon_hz=10.0"], 0.5),  # ten beacons capped: the graph changes
    (['neighbours.rule="range"', "radio.beacon_hz=10.0"], 0.5),
    (['scenario.name="chain"', "radio.beacon_hz=10.0"], 1.0),  # the fixed chain keeps its ten beacons
    (['neighbours.rule="gabriel"', "radio.beacon_hz=50.0"], 0.2),  # ten beacons within the cap: unchanged
    (['neighbours.rule="gabriel"'], 0.05),  # 1 kHz: the 50 ms floor
    (['neighbours.rule="gabriel"', "radio.beacon_hz=10.0", "estimator.tau=0.8"], 0.8),  # the user's wins
])
def test_the_estimators_ten_beacons_are_at_most_half_a_second_where_the_graph_changes(
        sets: list[str], tau: float) -> None:
    cfg = config.resolve({}, [*TDMA, *sets])
    assert cfg["estimator"]["kind"] == "snr"
    assert cfg["estimator"]["tau"] == pytest.approx(tau)


def test_the_measured_memory_has_the_same_floor() -> None:
    """``estimator.memory = "measured"`` forgets over at least what the configured rule's floor is."""
    from cosim.config import tuning

    assert tuning.measured_memory(0.1, changing=True)[1] == pytest.approx(0.5)
    assert tuning.measured_memory(0.1, changing=False)[1] == pytest.approx(1.0)
    assert tuning.measured_memory(0.001, changing=True)[1] == pytest.approx(0.05)
