"""CPU of one agent process's simulation thread per tick, without zenoh (prints figures).

One :class:`cosim.deploy.sync.WindowTransport` hosting the first process's agents
of a P-process split of the paper's scenario, with a session that publishes
nothing: each batch the process puts is answered at once, in the same thread, with
the window's aggregate (the other processes' batches built beforehand, their
agents standing still at their starting positions, beaconing every tick; the
batch's tag checked and the aggregate's made, as the coordinator would, a few
microseconds). What it measures is the Python and compiled work of the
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
from cosim.deploy import protocol as P
from cosim.deploy.placement import blocks
from cosim.deploy.sync import ControlReader, WindowPlan, WindowTransport
from cosim.net import auth, wire, zsession
from cosim.sim.kernel import Simulation


class _Coordinator:
    """Stands in for the session and the coordinator: a batch put is answered with the
    window's aggregate on the queue, the others' parts built beforehand."""

    def __init__(self, q: queue.SimpleQueue[zsession.Item], keys: zsession.Keys, a: auth.RunAuth,
                 me: int, others: list[list[bytes]], run: int, spans: list[tuple[int, int]]) -> None:
        self.q, self.keys, self.run, self.spans, self.others = q, keys, run, spans, others
        self.batch_ch = a.channel("batch", keys.win(me), "bench")
        self.sync_ch = a.channel("sync", keys.sync, "bench")

    def declare_publisher(self, *_: Any, **__: Any) -> _Coordinator:
        return self

    def put(self, payload: bytes) -> None:
        batch = self.batch_ch.open(payload)
        if batch is None:
            raise RuntimeError("bench_window: a batch whose tag does not check")
        w = wire.BATCH.unpack_from(batch)[6]
        parts = sorted([*self.others[w], batch], key=lambda b: wire.BATCH.unpack_from(b)[4])
        agg = wire.encode_aggregate(parts, self.run, w, *self.spans[w])
        self.q.put(("sync", self.keys.sync, self.sync_ch.seal(agg), time.perf_counter()))

    def undeclare(self) -> None:
        return None


def make(processes: int, window: int, ticks: int) -> Simulation:
    """The first agent process's simulation, its queue holding every window's aggregate."""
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
    plan = WindowPlan(proc=me, procs=procs, window_ticks=window, total_ticks=total, timeout_s=10.0,
                status_ticks=10**9)
    q: queue.SimpleQueue[zsession.Item] = queue.SimpleQueue()
    pos = np.array(cfg["scenario"]["positions"], dtype=np.float64)
    spans = [P.window_span(w, total, window) for w in range(-(-total // window))]
    others = [[wire.encode_batch(np.array([[i, t, t, t * dt, *pos[i], 0.0, 0.0, *pos[i], i] for t in range(s, e)
                                           for i in ids]).reshape(-1, wire.ROW_WIDTH), run, p, w, s, e)
               for p, ids in procs.items() if p != me] for w, (s, e) in enumerate(spans)]
    a = auth.RunAuth(auth.new_secret(), keys.run_id)
    coord = _Coordinator(q, keys, a, me, others, run, spans)
    ctl = ControlReader(a.channel("ctl", keys.ctl), {})
    return Simulation(cfg, agent_ids=procs[me], transport=lambda medium: WindowTransport(
        medium, coord, keys, plan, q, n, dt, batch_ch=coord.batch_ch, sync_ch=coord.sync_ch, ctl=ctl))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-P", "--processes", type=int, default=10, help="processes of the split (default 10)")
    p.add_argument("--window", type=int, default=1, help="window, ticks of 1 ms (default 1)")
    p.add_argument("--ticks", type=int, default=2000, help="ticks per run (default 2000)")
    p.add_argument("--repeat", type=int, default=3, help="runs (default 3)")
    args = p.parse_args(argv)
    Simulation(config.resolve({}, ["sim.duration=0.003", "sim.sample_interval=0.001"])).run()  # compile
    wire.warm_up()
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
