"""An agent process's statuses count what is in flight as they did when a window's pairs
went into the delivery ring at once: a one-tick window's pairs wait for the ring's next
opening (filed and opened in one step), unless a status reads the ring first. No zenoh:
a session that answers each batch put with the other process's batch of that window."""

from __future__ import annotations

import queue
import time
from typing import Any

import numpy as np
import pytest

from cosim import config
from cosim.config import build
from cosim.deploy.control import ControlReader
from cosim.deploy.peers import Peers
from cosim.deploy.schedule import WindowSchedule
from cosim.deploy.sync import WindowPlan, WindowTransport
from cosim.net import auth, wire, zsession
from cosim.sim.kernel import Simulation

_PROCS = {0: [0, 1, 2, 3, 4], 5: [5, 6, 7, 8, 9]}


class _Other:
    """The session: a batch put is answered with process 5's batch of that window (its
    agents standing still at their starting positions, each beaconing every tick)."""

    def __init__(self, q: queue.SimpleQueue[zsession.Item], key: str, mine: auth.Channel,
                 theirs: list[bytes]) -> None:
        self.q, self.key, self.mine, self.theirs = q, key, mine, theirs

    def declare_publisher(self, *_: Any, **__: Any) -> _Other:
        return self

    def put(self, payload: bytes) -> None:
        body = self.mine.open(payload)
        assert body is not None
        self.q.put(("win", self.key, self.theirs[wire.BATCH.unpack_from(body)[6]], time.perf_counter()))

    def undeclare(self) -> None:
        return None


def _run(ticks: int) -> tuple[list[tuple[int, int, int]], Any]:
    """Process 0's run with a status every tick: (tick, in flight, untaken) at each, and the result."""
    cfg = config.resolve({}, [f"sim.duration={ticks * 1e-3}"])
    keys = zsession.Keys("window-status")
    run, dt = wire.run_hash(keys.run_id), float(cfg["sim"]["dt"])
    total = build.ticks(cfg, cfg["sim"]["duration"])
    schedule = WindowSchedule.uniform(total, 1)
    a = auth.RunAuth(auth.new_secret(), keys.run_id)
    chans = {p: a.channel("batch", keys.win(p), f"i{p}") for p in _PROCS}
    pos = np.array(cfg["scenario"]["positions"], dtype=np.float64)
    theirs = [chans[5].seal(wire.encode_batch(
        np.array([[i, t, t, t * dt, *pos[i], 0.0, 0.0, *pos[i], i] for i in _PROCS[5]]), run, 5, t, t, t + 1))
        for t in range(total)]
    q: queue.SimpleQueue[zsession.Item] = queue.SimpleQueue()
    plan = WindowPlan(proc=0, procs=_PROCS, window_ticks=1, total_ticks=total, timeout_s=10.0, status_ticks=1,
                      schedule=schedule)
    rejected: dict[str, int] = {}
    peers = Peers(a, keys, 0, {p: f"i{p}" for p in _PROCS}, schedule, rejected, {})
    seen: list[tuple[int, int, int]] = []
    box: list[WindowTransport] = []

    def status(tick: int) -> None:
        tr = box[0]
        seen.append((tick, tr.in_flight(), tr.ring.untaken))

    def transport(medium: Any) -> WindowTransport:
        box.append(WindowTransport(medium, _Other(q, keys.win(5), chans[0], theirs), keys, plan, q, 10, dt,
                                   batch_ch=chans[0], peers=peers, ctl=ControlReader(a.channel("ctl", keys.ctl),
                                                                                     rejected),
                                   on_status=status))
        return box[0]

    sim = Simulation(cfg, agent_ids=_PROCS[0], transport=transport)
    try:
        return seen, sim.run()
    finally:
        sim.close()


def test_statuses_count_the_pairs_waiting_for_the_next_opening(monkeypatch: pytest.MonkeyPatch) -> None:
    now, res = _run(40)
    boundary = WindowTransport._boundary

    def at_once(self: WindowTransport, tick: int, last: bool = False, opening: bool = False) -> None:
        boundary(self, tick, last)  # every window's pairs into the ring at once, as before

    monkeypatch.setattr(WindowTransport, "_boundary", at_once)
    before, ref = _run(40)
    assert now == before and len(now) >= 40
    assert sum(n for _, n, _ in now) > 0  # pairs were in flight at the statuses
    assert all(np.array_equal(res.timeseries[k], ref.timeseries[k], equal_nan=True) for k in ref.timeseries)
    assert res.summary["packets"] == ref.summary["packets"]
