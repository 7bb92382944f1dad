"""CPU of one agent process's simulation thread per tick, without zenoh (prints figures).

One :class:`cosim.deploy.sync.WindowTransport` hosting the first process's agents
of a P-process split of the paper's scenario, with a session that publishes
nothing: each batch the process puts is answered at once, in the same thread, with
the other processes' batches of the window on its queue (built and tagged
beforehand, their agents standing still at their starting positions, beaconing
every tick; the process's own batch's tag checked, a few microseconds). What it measures is the Python and compiled work of the
simulation's thread (ticks, beacons, batches, tags, decoding, fates, the delivery
ring), warm, with no waiting and no middleware: the part of a deployment's cost
this code controls. The minimum over repeated runs is the figure to compare.

    python experiments/bench/bench_window.py -P 10 --window 1
    python experiments/bench/bench_window.py -P 2 --window 10 --ticks 3000 --repeat 5
"""

from __future__ import annotations

import argparse
import queue
import sys
import time
from typing import Any

import numpy as np

from cosim import config
from cosim.config import build
from cosim.deploy.control import ControlReader
from cosim.deploy.peers import Peers
from cosim.deploy.placement import blocks
from cosim.deploy.schedule import WindowSchedule
from cosim.deploy.sync import WindowPlan, WindowTransport
from cosim.net import auth, wire, wire_check, zsession
from cosim.sim.kernel import Simulation


class _Peers:
    """Stands in for the session and the other processes: a batch put is answered at once
    with the other processes' batches of that window on the queue (built and tagged
    beforehand), as the subscriber of ``win/*`` would hand them over."""

    def __init__(self, q: queue.SimpleQueue[zsession.Item], keys: zsession.Keys, mine: auth.Channel,
                 others: list[list[tuple[str, bytes]]]) -> None:
        self.q, self.keys, self.mine, self.others = q, keys, mine, others

    def declare_publisher(self, *_: Any, **__: Any) -> _Peers:
        return self

    def put(self, payload: bytes) -> None:
        batch = self.mine.open(payload)
        if batch is None:
            raise RuntimeError("bench_window: a batch whose tag does not check")
        w = wire.BATCH.unpack_from(batch)[6]
        for key, theirs in self.others[w]:
            self.q.put(("win", key, theirs, time.perf_counter()))

    def undeclare(self) -> None:
        return None


def make(processes: int, window: int, ticks: int) -> Simulation:
    """The first agent process's simulation, the other processes' batches of every window built."""
    sets = [f"sim.duration={ticks * 1e-3}"]
    if window > 1:
        sets.append(f"radio.latency_ms={window}")
    cfg = config.resolve({}, sets)
    n = len(cfg["scenario"]["positions"])
    procs = {g[0]: g for g in blocks(n, processes)}
    me = min(procs)
    keys = zsession.Keys("bench-window")
    run = wire.run_hash(keys.run_id)
    dt = float(cfg["sim"]["dt"])
    total = build.ticks(cfg, cfg["sim"]["duration"])
    schedule = WindowSchedule.uniform(total, window)
    plan = WindowPlan(proc=me, procs=procs, window_ticks=window, total_ticks=total, timeout_s=10.0,
                      status_ticks=10**9, schedule=schedule)
    q: queue.SimpleQueue[zsession.Item] = queue.SimpleQueue()
    pos = np.array(cfg["scenario"]["positions"], dtype=np.float64)
    a = auth.RunAuth(auth.new_secret(), keys.run_id)
    instances = {p: f"bench-{p}" for p in procs}
    chans = {p: a.channel("batch", keys.win(p), instances[p]) for p in procs}
    others = []
    for w in range(len(schedule)):
        s, e = schedule.span(w)
        others.append([(keys.win(p), chans[p].seal(wire.encode_batch(
            np.array([[i, t, t, t * dt, *pos[i], 0.0, 0.0, *pos[i], i] for t in range(s, e) for i in ids]
                     ).reshape(-1, wire.ROW_WIDTH), run, p, w, s, e)))
            for p, ids in procs.items() if p != me])
    session = _Peers(q, keys, chans[me], others)
    rejected: dict[str, int] = {}
    peers = Peers(a, keys, me, instances, schedule, rejected, {})
    ctl = ControlReader(a.channel("ctl", keys.ctl), rejected)
    return Simulation(cfg, agent_ids=procs[me], transport=lambda medium: WindowTransport(
        medium, session, keys, plan, q, n, dt, batch_ch=chans[me], peers=peers, ctl=ctl))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-P", "--processes", type=int, default=10, help="processes of the split (default 10)")
    p.add_argument("--window", type=int, default=1, help="window, ticks of 1 ms (default 1)")
    p.add_argument("--ticks", type=int, default=2000, help="ticks per run (default 2000)")
    p.add_argument("--repeat", type=int, default=3, help="runs (default 3)")
    args = p.parse_args(argv)
    Simulation(config.resolve({}, ["sim.duration=0.003", "sim.sample_interval=0.001"])).run()  # compile
    wire_check.warm_up()
    make(args.processes, args.window, 5 * args.window).run()
    runs = []
    for _ in range(args.repeat):
        sim = make(args.processes, args.window, args.ticks)
        t = time.thread_time()
        sim.run()
        runs.append(1e6 * (time.thread_time() - t) / sim.total_ticks)
    print(f"P={args.processes} window {args.window}: {len(sim.agents)} agent(s) hosted, simulation thread "
          f"{min(runs):.0f} us/tick (min of {' '.join(f'{x:.0f}' for x in runs)})", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
