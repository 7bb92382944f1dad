"""Samples the agents every ``sample_interval`` into a long-format time series.

Per sample: the time (s) and every agent's true position (m). Per link
(i hears j and counts it a neighbour) per sample: r_hat (m), the true spacing
(m), the estimated and the true outage. Links are rows, so the series scales
with the number of links, not with n^2.
"""

from __future__ import annotations

from collections.abc import Generator, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import simpy

from cosim.sim.agent import Agent
from radios.channel import ChannelParams, outage


class Recorder:
    def __init__(self, agents: Sequence[Agent], n_agents: int, dt: float, every: int,
                 channel: ChannelParams) -> None:
        self.agents = list(agents)
        self.n = n_agents
        self.dt = dt
        self.every = every
        self.channel = channel
        self.t: list[float] = []
        self.pos: list[npt.NDArray[np.float64]] = []
        self.alive: list[npt.NDArray[np.bool_]] = []
        self.rows: list[npt.NDArray[np.float64]] = []  # per sample: (k, 6) i, j, r_hat, spacing, est, true

    def process(self, env: simpy.Environment) -> Generator[simpy.events.Event, Any, None]:
        while True:
            self.sample(int(env.now))
            yield env.timeout(self.every)

    def sample(self, tick: int) -> None:
        """Sample the agents at ``tick``. A sample is committed by its time, appended last:
        one interrupted part-way (Ctrl-C, SIGTERM) is dropped here and taken again."""
        n = len(self.t)
        if n and self.t[-1] == tick * self.dt:  # committed already
            return
        del self.alive[n:], self.pos[n:], self.rows[n:]  # what an interrupted sample left
        pos, alive, rows = snapshot(self.agents, self.n, self.channel)
        self.alive.append(alive)
        self.pos.append(pos)
        self.rows.append(rows)
        self.t.append(tick * self.dt)  # the commit

    def arrays(self) -> dict[str, npt.NDArray[Any]]:
        """The time series as arrays (what ``timeseries.npz`` holds)."""
        counts = [r.shape[0] for r in self.rows]
        rows = np.concatenate(self.rows) if self.rows else np.empty((0, 6))
        return {
            "t": np.asarray(self.t, dtype=np.float64),
            "positions": np.asarray(self.pos, dtype=np.float64).reshape(-1, self.n, 2),
            "alive": np.asarray(self.alive, dtype=bool).reshape(-1, self.n),
            "link_sample": np.repeat(np.arange(len(counts)), counts).astype(np.int64),
            "link_i": rows[:, 0].astype(np.int64),
            "link_j": rows[:, 1].astype(np.int64),
            "r_hat": rows[:, 2],
            "spacing": rows[:, 3],
            "outage_est": rows[:, 4],
            "outage_true": rows[:, 5],
        }


def snapshot(agents: Sequence[Agent], n_agents: int, channel: ChannelParams, ahead: float = 0.0) -> tuple[
        npt.NDArray[np.float64], npt.NDArray[np.bool_], npt.NDArray[np.float64]]:
    """The agents as they stand: true positions (n, 2; NaN for an agent not hosted), alive
    flags (n,), and one row per link i -> j: i, j, r_hat (m), true spacing (m), i's
    estimated outage, the true outage at that spacing. ``ahead`` (s): positions carried
    forward by the agents' velocity commands, as their next tick will integrate them (0:
    as they are)."""
    pos = np.full((n_agents, 2), np.nan)
    alive = np.zeros(n_agents, dtype=bool)
    for a in agents:
        pos[a.id] = a.position + ahead * a.velocity if ahead else a.position
        alive[a.id] = a.alive
    parts = []
    for a in agents:
        lk = a.links()
        k = lk.shape[0]
        if k == 0:
            continue
        blk = np.empty((k, 6))
        blk[:, 0] = a.id
        blk[:, 1] = lk[:, 0]
        blk[:, 2] = lk[:, 1]
        blk[:, 3] = np.linalg.norm(pos[lk[:, 0].astype(np.int64)] - pos[a.id], axis=1)
        blk[:, 4] = lk[:, 2]
        parts.append(blk)
    rows = np.concatenate(parts) if parts else np.empty((0, 6))
    rows[:, 5] = np.nan
    if rows.shape[0]:
        ok = np.isfinite(rows[:, 3]) & (rows[:, 3] > 0)
        rows[ok, 5] = outage(rows[ok, 3], channel)
    return pos, alive, rows
