"""What ``--live`` costs a run: RTF and CPU time with and without it (prints figures).

The paper's scenario (ten agents, dt = 1 ms, 1 kHz beacons), ``--duration`` simulated
seconds (default 10), run in this process exactly as ``cosim run --quiet`` runs it,
alternately without and with the live view (:class:`cosim.outputs.live.LiveServer` and
:class:`cosim.outputs.live.RunFeed`, what ``cosim run --live`` uses), ``--repeats`` pairs after a
warm-up. With the live view a viewer in another process (:func:`cosim.outputs.live.watch`)
subscribes to every channel before the run starts, so every sample the throttle lets
through is built, encoded and sent.

Per run: RTF (simulated time over the wall time of ``Simulation.run``), the CPU time of
the simulation's thread, and the CPU time of this whole process (all threads: the
server's included; the viewer's process is not). On a loaded machine wall time varies
between runs far more than the live view costs; the CPU figures do not depend on the
others' load, so the slowdown is also given as the extra process CPU over the run's. The
machine's ``uptime`` is printed before and after.

    python experiments/bench/bench_live.py                  # 10 s, 5 pairs
    python experiments/bench/bench_live.py --duration 30 --repeats 3
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from typing import Any

from cosim import config

VIEWER = "import sys; from cosim.outputs.live import watch; print(sum(1 for _ in watch(sys.argv[1], timeout=60)))"


def one(cfg: dict[str, Any], live: bool) -> dict[str, float]:
    from cosim.sim.kernel import Simulation

    sim = Simulation(cfg)
    server = viewer = feed = None
    if live:
        from cosim.outputs.foxglove import has_fault_events
        from cosim.outputs.live import LiveServer, RunFeed

        server = LiveServer(0, faults=has_fault_events(cfg))
        viewer = subprocess.Popen([sys.executable, "-c", VIEWER, server.url], stdout=subprocess.PIPE, text=True)
        if not server.wait_for_viewer(120, every=True):
            raise SystemExit("the viewer did not subscribe")
        feed = RunFeed(server, sim)
    c0, p0 = time.thread_time(), time.process_time()
    res = sim.run(feed)
    c1, p1 = time.thread_time(), time.process_time()
    out = {"rtf": float(res.summary["rtf"]), "thread_cpu": c1 - c0, "process_cpu": p1 - p0,
           "sim_s": float(res.summary["sim_time_s"])}
    if server is not None and viewer is not None and feed is not None:
        out["published"] = feed.throttle.allowed
        out["publish_s"] = feed.throttle.used
        server.close()
        out["messages"] = float(viewer.communicate(timeout=120)[0].strip() or 0)
    sim.close()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--repeats", type=int, default=5, help="pairs of runs (without, with the live view)")
    a = ap.parse_args()
    print("uptime before:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip(), flush=True)
    cfg = config.resolve({}, [f"sim.duration={a.duration}"])
    one(config.resolve({}, ["sim.duration=0.3"]), True)  # warm-up: compiled kernels, imports, the server
    runs: dict[bool, list[dict[str, float]]] = {False: [], True: []}
    for k in range(a.repeats):
        for live in (False, True):
            r = one(cfg, live)
            runs[live].append(r)
            extra = (f", {r['published']:.0f} samples published ({r['messages']:.0f} messages received), "
                     f"{r['publish_s']:.3f} s publishing" if live else "")
            print(f"pair {k}: {'with' if live else 'without'} --live: RTF {r['rtf']:.3f}, simulation thread "
                  f"{r['thread_cpu']:.2f} s CPU, process {r['process_cpu']:.2f} s CPU{extra}", flush=True)
    print("uptime after:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())

    def med(live: bool, key: str) -> float:
        return statistics.median(r[key] for r in runs[live])

    print(f"median RTF without --live {med(False, 'rtf'):.3f}, with {med(True, 'rtf'):.3f} "
          f"(wall time {100 * (med(False, 'rtf') / med(True, 'rtf') - 1):+.1f} %)")
    print(f"median CPU of the simulation's thread without {med(False, 'thread_cpu'):.2f} s, with "
          f"{med(True, 'thread_cpu'):.2f} s ({100 * (med(True, 'thread_cpu') / med(False, 'thread_cpu') - 1):+.1f} %)")
    print(f"median CPU of the process without {med(False, 'process_cpu'):.2f} s, with "
          f"{med(True, 'process_cpu'):.2f} s ({100 * (med(True, 'process_cpu') / med(False, 'process_cpu') - 1):+.1f} %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
