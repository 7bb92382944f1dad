"""The one rule that turns seconds into ticks, for the whole project.

A time grid of step ``dt`` s has its tick ``k`` at ``k dt`` s. Two questions are asked
of it, each answered here once, with one tolerance (:data:`TOLERANCE`, in ticks) for the
rounding of ``t / dt``: :func:`first_tick`, the first tick at or after a time (when a
delivered beacon becomes visible), and :func:`ticks_in`, the number of whole ticks in
a duration (a horizon, a fault's start, beacons due); and on them :func:`visible_tick`,
the tick a delivered packet becomes visible at. They are compiled and inlined into
every compiled caller; :func:`first_tick_py` and :func:`ticks_in_py` are the same
functions as plain Python, for code outside the kernels (no dispatch, no compiling).
"""

from __future__ import annotations

import math

from radios._jit import jit_inline

#: how far, in ticks, ``t / dt`` may fall off a whole number and still count as on it
TOLERANCE = 1e-9


@jit_inline
def first_tick(t: float, dt: float) -> int:
    """The first tick at or after ``t`` s on a grid of ``dt`` s: ``ceil(t / dt)``, a time
    within :data:`TOLERANCE` ticks after a tick counting as on it."""
    return math.ceil(t / dt - TOLERANCE)


@jit_inline
def ticks_in(duration: float, dt: float) -> int:
    """The number of whole ticks of ``dt`` s in ``duration`` s: ``floor(duration / dt)``, a
    duration within :data:`TOLERANCE` ticks short of a whole number counting as it."""
    return math.floor(duration / dt + TOLERANCE)


@jit_inline
def visible_tick(arrival: float, send_tick: float, dt: float) -> int:
    """The tick a packet sent at tick ``send_tick`` and arriving at ``arrival`` s becomes
    visible at: the first tick at or after its arrival, and never before the tick after
    its sending (``max(send_tick + 1, first_tick(arrival, dt))``)."""
    t = first_tick(arrival, dt)
    s = send_tick + 1.0
    return int(t if t > s else s)


#: :func:`first_tick` as plain Python
first_tick_py = getattr(first_tick, "py_func", first_tick)
#: :func:`ticks_in` as plain Python
ticks_in_py = getattr(ticks_in, "py_func", ticks_in)
