"""The synchronization windows of a deployment (cosim.deploy.schedule): every beacon
sent in a window becomes visible after it (causality), and no window could be one
tick longer without breaking that (the longest windows)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cosim import config
from cosim.config import ConfigError
from cosim.deploy import crashes, schedule
from cosim.deploy.schedule import WindowSchedule


def _sends(total: int, period: int, phases: list[int]) -> list[int]:
    """Every tick at which an agent may send: from 0 and from each restart, every ``period``."""
    return sorted({t for s in {0, *phases} for t in range(s, total, period)})


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 400), st.integers(1, 30), st.integers(1, 120), st.lists(st.integers(1, 399), max_size=3),
       st.integers(0, 40))
def test_windows_are_causal_and_as_long_as_causality_allows(total: int, lookahead: int, period: int,
                                                             phases: list[int], cap: int) -> None:
    ws = WindowSchedule.build(total, lookahead, beacon_ticks=period, phases=phases, cap=cap)
    phases = [r for r in phases if r < total]
    sends = _sends(total, period, phases)
    assert ws.ends[-1] == total and (ws.ends[1:] > ws.ends[:-1]).all() and ws.ends[0] > 0
    for w in range(len(ws)):
        start, end = ws.span(w)
        inside = [s for s in sends if start <= s < end]
        assert all(s + lookahead >= end for s in inside), (w, start, end, inside)  # visible after the window
        if cap:
            assert end - start <= cap
        if end < total and (not cap or end - start < cap):  # one tick longer: the first beacon inside it
            first = next(s for s in sends if s >= start)
            assert first + lookahead == end, (w, start, end, first)
        assert ws.index(start) == ws.index(end - 1) == w
    assert ws.index(total) == len(ws)


def test_the_beacon_rate_sets_the_windows() -> None:
    """1 kHz beacons at dt = 1 ms: every tick is a send tick, windows of the lookahead;
    100 Hz: 10 ticks after the first (whose beacon at tick 0 is visible at 1); 10 Hz: 100."""
    assert WindowSchedule.build(300, 1).longest == 1 and len(WindowSchedule.build(300, 1)) == 300
    w100 = WindowSchedule.build(300, 1, beacon_ticks=10)
    assert w100.ends.tolist() == [1, *range(11, 300, 10), 300]
    assert WindowSchedule.build(300, 1, beacon_ticks=100).ends.tolist() == [1, 101, 201, 300]
    # a 5 ms delay and 100 Hz beacons: a beacon at 10 k is visible at 10 k + 5
    assert WindowSchedule.build(40, 5, beacon_ticks=10).ends.tolist() == [5, 15, 25, 35, 40]
    # a crashed agent restarts at tick 155: its beacons at 155, 165, ... shorten the windows around them
    assert WindowSchedule.build(200, 1, beacon_ticks=10, phases=[155]).ends.tolist()[14:19] == [141, 151, 156, 161,
                                                                                              166]


def test_plan_refuses_windows_longer_than_causality_allows() -> None:
    assert schedule.plan(300, 1, 10, [], 1e-3, 0.0, 0.0).longest == 10
    assert schedule.plan(300, 1, 10, [], 1e-3, 4.0, 0.0).longest == 4
    with pytest.raises(ConfigError, match="causality") as e:
        schedule.plan(300, 1, 10, [], 1e-3, 20.0, 0.0)
    assert "at most 10 ms" in str(e.value)
    with pytest.raises(ConfigError, match="whole number"):
        schedule.plan(300, 1, 10, [], 1e-3, 2.5, 0.0)


def test_crash_faults_fall_in_the_windows_that_hold_their_ticks() -> None:
    cfg = config.spec(config.resolve({"faults": [{"kind": "crash", "agent": 3, "start": 0.1, "restart": 0.155}]},
                                     ["sim.duration=0.3", "radio.beacon_hz=100"]))
    assert crashes.restart_ticks(cfg, 300) == [155]
    ws = WindowSchedule.build(300, 1, beacon_ticks=10, phases=[155])
    (c,) = crashes.schedule(cfg, 300, ws)
    assert ws.span(c.die_window)[0] <= 100 < ws.span(c.die_window)[1]
    assert ws.span(c.back_window)[0] <= 155 < ws.span(c.back_window)[1]
    assert crashes.schedule(cfg, 300, 1)[0].back_window == 155  # windows of one tick, as before
