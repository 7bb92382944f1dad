"""The one SimPy event the kernel's processes yield again and again (:class:`Tick`)."""

from __future__ import annotations

import simpy
from simpy.core import URGENT


class Tick(simpy.events.Event):
    """A timeout one process yields again and again: built once, re-armed by :meth:`again`
    after each time it fired, instead of a new event object every tick.

    Scheduling goes through :meth:`simpy.Environment.schedule` exactly as a new event
    would (same time, priority and place in SimPy's order, an event id drawn at each
    arming), so reusing it changes nothing of the order of events. ``priority``: URGENT
    (runs before NORMAL events at t: the control ticks) or NORMAL (as ``env.timeout``)."""

    def __init__(self, env: simpy.Environment, priority: int = URGENT) -> None:
        self.env = env
        self.callbacks = None  # type: ignore[assignment]  # not armed: SimPy's own mark of an event processed
        self._ok = True
        self._value = None
        self._priority = priority

    def again(self, delay: int) -> Tick:
        """Arm it to fire ``delay`` ticks from now; it must have fired (or never been armed)."""
        if self.callbacks is not None:
            raise RuntimeError("Tick armed again before it fired")
        self.callbacks = []
        self.env.schedule(self, self._priority, delay)
        return self
