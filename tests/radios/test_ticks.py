"""The seconds-to-ticks rule (:mod:`radios.ticks`): the compiled functions and their
plain-Python twins agree, and a time a rounding error off a tick counts as on it."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from radios.ticks import TOLERANCE, first_tick, first_tick_py, ticks_in, ticks_in_py, visible_tick

_DT = st.sampled_from([1e-3, 1e-4, 0.01, 0.1, 2.5e-3])
_T = st.floats(0.0, 1e4, allow_nan=False)


def test_a_time_on_a_tick_is_that_tick() -> None:
    dt = 1e-3
    assert 0.7 / dt < 700  # 699.9999999999999: the rounding the tolerance absorbs
    assert ticks_in_py(0.7, dt) == 700
    assert ticks_in_py(0.3, 0.1) == 3  # 2.9999999999999996
    assert first_tick_py(0.7, dt) == 700
    assert first_tick_py(700 * dt * (1 + 1e-14), dt) == 700  # just after the tick: on it
    assert first_tick_py(0.7 + 1e-6, dt) == 701
    assert ticks_in_py(0.7 - 1e-6, dt) == 699


@settings(deadline=None)  # the first example compiles the two functions
@given(_T, _DT)
def test_compiled_and_python_agree(t: float, dt: float) -> None:
    assert first_tick(t, dt) == first_tick_py(t, dt) == math.ceil(t / dt - TOLERANCE)
    assert ticks_in(t, dt) == ticks_in_py(t, dt) == math.floor(t / dt + TOLERANCE)


def test_a_packet_is_visible_at_its_arrival_never_before_the_tick_after_its_sending() -> None:
    dt = 1e-3
    assert visible_tick(0.0072, 5.0, dt) == 8  # arrives within tick 7's step: visible at 8
    assert visible_tick(0.007, 5.0, dt) == 7  # on a tick: that tick
    assert visible_tick(0.0051, 5.0, dt) == 6  # sent at 5, arrived at once: the tick after
    assert visible_tick(0.0, 5.0, dt) == 6
