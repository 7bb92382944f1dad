"""The synchronization windows of a deployment, as long as causality allows (ticks).

Two facts bound how soon a beacon can be seen:

* the medium: a beacon sent at tick ``s`` is first visible at ``s + L`` or later, with
  ``L = medium.lookahead_ticks()`` (at least 1: a beacon sent at ``s`` is first
  visible at ``max(s + 1, ceil(arrival / dt))``; the smallest packet delay, or
  whatever else the medium guarantees, enters through it);
* the beacon schedule: an agent sends at ticks ``0, B, 2B, ...`` (``B`` the beacon
  period, ``1 / radio.beacon_hz``, ticks), and an agent restarted after a crash at
  tick ``r`` at ``r, r + B, ...``: no beacon is sent at any other tick.

The rule: window ``w`` is ``[T_w, T_{w+1})`` with ``T_0 = 0`` and

    T_{w+1} = min(first_send(T_w) + L, T_w + cap, total)

where ``first_send(T)`` is the first tick at or after ``T`` at which some agent may
send (none: no bound) and ``cap`` the longest window asked for (none by default).
Every beacon sent inside the window is sent at ``first_send(T_w)`` or later, so it is
first visible at ``T_{w+1}`` or later: no process needs it before the window is
over, and every beacon visible inside it was sent in an earlier window. A longer
window could hold the first beacon's earliest visible tick: this is the longest.
With 1 kHz beacons and ``dt = 1 ms`` every tick is a send tick and the windows are
``L`` ticks; with 10 Hz beacons and ``L = 1`` they are 100 ticks.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from cosim.config.errors import ConfigError


@dataclass(frozen=True)
class WindowSchedule:
    """The windows' end ticks (``ends[w]`` is the boundary of window ``w``; the last is the horizon)."""

    ends: npt.NDArray[np.int64]

    @classmethod
    def build(cls, total_ticks: int, lookahead: int, *, beacon_ticks: int = 1, phases: Iterable[int] = (),
              cap: int = 0) -> WindowSchedule:
        """The windows of the rule (module docstring) over ``[0, total_ticks)``:
        ``lookahead`` ``L`` (>= 1), ``beacon_ticks`` ``B``, ``phases`` the ticks at which
        agents restart (their beacons follow from there), ``cap`` the longest window
        (0: none)."""
        if lookahead < 1 or beacon_ticks < 1 or cap < 0 or total_ticks < 0:
            raise ValueError(f"windows need lookahead >= 1, beacon_ticks >= 1, cap >= 0, total_ticks >= 0; got "
                             f"{lookahead}, {beacon_ticks}, {cap}, {total_ticks}")
        starts = sorted({0, *(int(r) for r in phases if 0 < int(r) < total_ticks)})
        if beacon_ticks == 1 or (cap and cap <= lookahead):  # every tick is a send tick, or cap <= L: uniform
            w = min(lookahead, cap) if cap else lookahead
            return cls(np.minimum(np.arange(w, total_ticks + w, w, dtype=np.int64), total_ticks))
        out: list[int] = []
        t = 0
        while t < total_ticks:
            e = _first_send(t, starts, beacon_ticks) + lookahead
            if cap:
                e = min(e, t + cap)
            t = min(e, total_ticks)
            out.append(t)
        return cls(np.asarray(out, dtype=np.int64))

    @classmethod
    def uniform(cls, total_ticks: int, window_ticks: int) -> WindowSchedule:
        """Windows of ``window_ticks`` each (the last one may be short)."""
        return cls.build(total_ticks, window_ticks)

    def __len__(self) -> int:
        return int(self.ends.size)

    def span(self, w: int) -> tuple[int, int]:
        """Ticks ``[start, end)`` of window ``w``."""
        return (int(self.ends[w - 1]) if w > 0 else 0), int(self.ends[w])

    def index(self, tick: int) -> int:
        """The window holding ``tick`` (``len(self)`` at or beyond the horizon)."""
        return int(np.searchsorted(self.ends, tick, side="right"))

    @property
    def longest(self) -> int:
        """The longest window, ticks (0 without any)."""
        if not self.ends.size:
            return 0
        return int(np.diff(self.ends, prepend=0).max())


def _first_send(t: int, starts: list[int], period: int) -> int:
    """The first tick at or after ``t`` at which an agent whose beacons start at one of
    ``starts`` (every ``period`` ticks from there) sends."""
    best = math.inf
    for s in starts:
        k = s if t <= s else s + -(-(t - s) // period) * period
        best = min(best, k)
    return int(best)


def plan(total_ticks: int, lookahead: int, beacon_ticks: int, phases: Iterable[int], dt: float,
         lookahead_ms: float, min_delay_s: float, mac: str | None = None) -> WindowSchedule:
    """The run's windows: the rule's, or with ``lookahead_ms`` > 0 none longer than
    that (a whole number of ticks of ``dt``, s, and at most the longest the rule
    allows: :class:`~cosim.config.ConfigError` otherwise, naming the smallest packet
    delay ``min_delay_s``, s, or with a MAC its kind ``mac``: ``radio.mac.kind``). With a
    MAC a frame goes on air at any tick, not at its beacon's: the caller passes
    ``beacon_ticks = 1`` (the coordinator does, and sends the processes that rule)."""
    if not (math.isfinite(lookahead_ms) and lookahead_ms >= 0):
        raise ConfigError(f"--lookahead-ms must be a number of ms >= 0 (0: the longest windows causality "
                          f"allows), got {lookahead_ms!r}")
    free = WindowSchedule.build(total_ticks, lookahead, beacon_ticks=beacon_ticks, phases=phases)
    if lookahead_ms == 0:
        return free
    w = lookahead_ms * 1e-3 / dt
    n = round(w)
    if n < 1 or abs(w - n) > 1e-6 * max(w, 1.0):
        raise ConfigError(f"lookahead {lookahead_ms:g} ms (--lookahead-ms or deploy.lookahead_ms) is not a "
                          f"whole number (>= 1) of ticks of sim.dt = {dt:g} s")
    most = max(lookahead, free.longest)
    if n > most and mac is not None:
        why = {"csma": "a frame's fate is known only once its transmission has ended, at any tick",
               "tdma": "a frame is final when its slot begins, and visible tx_offset + airtime later"}
        raise ConfigError(
            f"lookahead {lookahead_ms:g} ms (--lookahead-ms or deploy.lookahead_ms, {n} ticks) is longer than "
            f"radio.mac.kind = {mac!r} guarantees ({lookahead} tick(s) from final to visible: "
            f"{why.get(mac, 'its own rule')}): a packet could then become visible inside the window it was "
            f"final in, before the others have it (causality). Use at most {lookahead * dt * 1e3:g} ms")
    if n > most:
        raise ConfigError(
            f"lookahead {lookahead_ms:g} ms (--lookahead-ms or deploy.lookahead_ms, {n} ticks) is longer than "
            f"causality allows: the smallest packet delay is {min_delay_s * 1e3:g} ms ({lookahead} tick(s) from "
            f"send to visible) and with beacons every {beacon_ticks} tick(s) no window can be longer than "
            f"{most} tick(s) without a packet becoming visible inside the window it was sent in, before the "
            f"others have it. Use at most {most * dt * 1e3:g} ms, or raise the minimum delay "
            f"(e.g. radio.latency_ms)")
    return WindowSchedule.build(total_ticks, lookahead, beacon_ticks=beacon_ticks, phases=phases, cap=n)
