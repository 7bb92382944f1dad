"""The slot of an external agent (``scenario.external``, hardware in the loop): an agent
of the scenario that runs outside the co-simulation.

It has an agent's face (id, position, velocity, counters, links: what the recorder,
the statuses and the summary read) but no controller and no beacon process: its
position and velocity are what its own beacons report (:meth:`ExternalAgent.report`),
its beacons are entered by the transport that hosts it, and at every tick it takes
what the radio delivered to it and hands it to ``forward`` (the host publishes it
to the real agent: :mod:`cosim.deploy.external`). Its links are the real agent's
business: it records none.
"""

from __future__ import annotations

from collections.abc import Callable, Generator
from typing import Any

import numpy as np
import numpy.typing as npt
import simpy

from cosim.model.tick import Own
from cosim.sim.agent import Agent
from cosim.sim.events import Tick

Rows = npt.NDArray[np.float64]


class ExternalAgent(Agent):
    """An agent slot whose agent is outside; ``forward`` takes its inbox of each tick."""

    forward: Callable[[Rows], None] | None = None

    def runs_plain(self) -> bool:
        return False  # its agent is outside: the team has nothing of it to run

    def start(self) -> None:
        self.env.process(self._take())

    def _take(self) -> Generator[simpy.events.Event, Any, None]:
        g = self.G
        ev = Tick(self.env)
        while self.alive:
            rows = self._inbox(self.id)
            if rows.shape[0]:
                g[Own.RECEIVED] += rows.shape[0]
                if self.forward is not None:
                    self.forward(rows)
            yield ev.again(1)
            self.tick += 1

    def report(self, x: float, y: float, vx: float, vy: float) -> None:
        """The agent's own report (from a beacon): position (m) and velocity (m/s)."""
        g = self.G
        g[Own.X], g[Own.Y], g[Own.UX], g[Own.UY] = x, y, vx, vy
