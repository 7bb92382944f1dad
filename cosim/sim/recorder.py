"""Samples the agents every ``sample_interval`` into a long-format time series.

Per sample: the time (s) and every agent's true position (m; (x, y), or in space
(x, y, z): positions (T, n, 2) or (T, n, 3)). Per link
(i hears j and counts it a neighbour) per sample: r_hat (m), the true spacing
(m), the estimated and the true outage; where the seeker runs on a sparser graph
than the law's (``neighbours.seek``) or not on the young links (``neighbours.seek_age``),
whether it runs on the link (``link_sought``).
Links are rows, so the series scales with the number of links, not with n^2.
"""

from __future__ import annotations

from collections.abc import Generator, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import simpy
from simpy.core import NORMAL

from cosim.model.tick import Own
from cosim.sim.agent import Agent
from cosim.sim.events import Tick
from radios.channel import ChannelParams, outage


class Recorder:
    """Per sample it keeps the raw tables alone (positions, alive flags, each agent's link
    rows); the columns that need every position (true spacing, true outage) are computed
    for all samples at once when :meth:`arrays` is asked for (:func:`true_columns`, the
    same per-row operations as :func:`snapshot`'s)."""

    def __init__(self, agents: Sequence[Agent], n_agents: int, dt: float, every: int,
                 channel: ChannelParams, dims: int = 2) -> None:
        self.agents = list(agents)
        self.n = n_agents
        self.dt = dt
        self.every = every
        self.channel = channel
        self.dims = dims  #: 2 in the plane, 3 in space
        self.t: list[float] = []
        self.pos: list[npt.NDArray[np.float64]] = []
        self.alive: list[npt.NDArray[np.bool_]] = []
        self._ids = np.array([a.id for a in self.agents], dtype=np.int64)
        self._links: list[npt.NDArray[np.float64]] = []  # per sample and agent with links: (k, 3) j, r_hat, est
        self._link_i: list[int] = []  # the agent of each of those blocks
        #: whether the seeker runs on a sparser graph than the law's, or not on young links
        #: (``neighbours.seek_age``): then per block, its links sought
        self.seek = any(a.p.nbr.seek != "all" or a.p.nbr.seek_age > 0.0 for a in self.agents)
        self._sought: list[npt.NDArray[np.bool_]] = []
        self._ends: list[int] = []  # per sample: its blocks and every earlier sample's

    def process(self, env: simpy.Environment) -> Generator[simpy.events.Event, Any, None]:
        ev = Tick(env, NORMAL)
        while True:
            self.sample(int(env.now))
            yield ev.again(self.every)

    def sample(self, tick: int) -> None:
        """Sample the agents at ``tick``. A sample is committed by its time, appended last:
        one interrupted part-way (Ctrl-C, SIGTERM) is dropped here and taken again."""
        n = len(self.t)
        if n and self.t[-1] == tick * self.dt:  # committed already
            return
        del self.alive[n:], self.pos[n:], self._ends[n:]  # what an interrupted sample left
        nb = self._ends[-1] if self._ends else 0
        del self._links[nb:], self._link_i[nb:], self._sought[nb:]
        pos = np.full((self.n, self.dims), np.nan)
        agents = self.agents
        if self.dims == 2:
            pos[self._ids] = [(a.G[Own.X], a.G[Own.Y]) for a in agents] if agents else np.empty((0, 2))
        else:
            pos[self._ids] = [(a.G[Own.X], a.G[Own.Y], a.G[Own.Z]) for a in agents] if agents else np.empty((0, 3))
        alive = np.zeros(self.n, dtype=bool)
        alive[self._ids] = [a.alive for a in agents]
        blocks = 0
        for a in agents:
            lk = a.links()
            if lk.shape[0]:
                self._links.append(lk)
                self._link_i.append(a.id)
                if self.seek:
                    self._sought.append(a.sought())
                blocks += 1
        self._ends.append(nb + blocks)
        self.alive.append(alive)
        self.pos.append(pos)
        self.t.append(tick * self.dt)  # the commit

    def last_rows(self) -> npt.NDArray[np.float64]:
        """The last sample's link rows, (k, 6): i, j, r_hat (m), true spacing (m), i's
        estimated outage, the true outage (as :func:`snapshot` gives them)."""
        if not self.t:
            return np.empty((0, 6))
        first = self._ends[-2] if len(self._ends) > 1 else 0
        lks = self._links[first:self._ends[-1]]
        if not lks:
            return np.empty((0, 6))
        sizes = np.array([b.shape[0] for b in lks], dtype=np.int64)
        lk = np.concatenate(lks)
        i = np.repeat(np.asarray(self._link_i[first:self._ends[-1]], dtype=np.int64), sizes)
        j = lk[:, 0].astype(np.int64)
        spacing, true = true_columns(self.pos[-1][None], np.zeros(i.size, dtype=np.int64), i, j, self.channel)
        return np.column_stack([i, j, lk[:, 1], spacing, lk[:, 2], true]).astype(np.float64)

    def arrays(self) -> dict[str, npt.NDArray[Any]]:
        """The time series as arrays (what ``timeseries.npz`` holds)."""
        positions = np.asarray(self.pos, dtype=np.float64).reshape(-1, self.n, self.dims)
        sizes = np.array([b.shape[0] for b in self._links], dtype=np.int64)
        lk = np.concatenate(self._links) if self._links else np.empty((0, 3))
        per_sample = np.diff(self._ends, prepend=0)  # blocks of each sample
        sample = np.repeat(np.repeat(np.arange(len(self.t)), per_sample), sizes).astype(np.int64)
        link_i = np.repeat(np.asarray(self._link_i, dtype=np.int64), sizes)
        link_j = lk[:, 0].astype(np.int64)
        spacing, true = true_columns(positions, sample, link_i, link_j, self.channel)
        sought = {"link_sought": np.concatenate(self._sought) if self._sought else np.empty(0, dtype=bool)}
        return {
            "t": np.asarray(self.t, dtype=np.float64),
            "positions": positions,
            "alive": np.asarray(self.alive, dtype=bool).reshape(-1, self.n),
            "link_sample": sample,
            "link_i": link_i,
            "link_j": link_j,
            "r_hat": lk[:, 1].copy(),
            "spacing": spacing,
            "outage_est": lk[:, 2].copy(),
            "outage_true": true,
            **(sought if self.seek else {}),
        }


def true_columns(positions: npt.NDArray[np.float64], sample: npt.NDArray[np.int64], i: npt.NDArray[np.int64],
                 j: npt.NDArray[np.int64], channel: ChannelParams
                 ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Per link row (sample ``sample[k]``, link ``i[k] -> j[k]``): the true spacing (m) from
    ``positions`` (S, n, 2 or 3) and the true outage at it (NaN where the spacing is not
    finite and positive), as :func:`snapshot` computes them row by row."""
    spacing = np.linalg.norm(positions[sample, j] - positions[sample, i], axis=1)
    true = np.full(spacing.size, np.nan)
    ok = np.isfinite(spacing) & (spacing > 0)
    true[ok] = outage(spacing[ok], channel)
    return spacing, true


def snapshot(agents: Sequence[Agent], n_agents: int, channel: ChannelParams, ahead: float = 0.0) -> tuple[
        npt.NDArray[np.float64], npt.NDArray[np.bool_], npt.NDArray[np.float64]]:
    """The agents as they stand: true positions (n, 2, or in space n, 3; NaN for an agent not hosted), alive
    flags (n,), and one row per link i -> j: i, j, r_hat (m), true spacing (m), i's
    estimated outage, the true outage at that spacing. ``ahead`` (s): positions carried
    forward by the agents' velocity commands, as their next tick will integrate them (0:
    as they are)."""
    pos = np.full((n_agents, agents[0].dims if agents else 2), np.nan)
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
