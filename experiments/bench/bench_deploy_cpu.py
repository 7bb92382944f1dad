"""Where a deployment's CPU goes: per agent process per tick, and the coordinator per window (prints figures).

Runs ``cosim deploy`` of the paper's scenario (``radio.latency_ms = W`` for a W ms
window) and prints, per agent process, its CPU time (all threads, the simulation's
thread alone, and each other thread by name: zenoh's) per tick, and the coordinator's
CPU time per window;
then the totals per simulated second. Wall-clock figures depend on the machine's
load (printed); CPU figures much less.

    python experiments/bench/bench_deploy_cpu.py -P 10 --window 1 --duration 2
    python experiments/bench/bench_deploy_cpu.py -P 2 --window 10 --duration 4 --check
    python experiments/bench/bench_deploy_cpu.py -P 10 --profile p0.prof   # cProfile (CPU time) of process 0
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

from cosim import config, testing
from cosim.deploy import launch
from cosim.sim.kernel import Simulation


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-P", "--processes", type=int, default=10, help="agent processes (default 10)")
    p.add_argument("--window", type=int, default=1, help="window, ms (default 1)")
    p.add_argument("--duration", type=float, default=2.0, help="simulated seconds (default 2)")
    p.add_argument("--profile", default=None, help="cProfile output file for agent process 0")
    p.add_argument("--check", action="store_true", help="also compare with the in-process run")
    args = p.parse_args(argv)
    sets = [f"sim.duration={args.duration}"]
    if args.window > 1:
        sets.append(f"radio.latency_ms={args.window}")
    cfg = config.resolve({}, sets)
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as d:
        if args.profile:  # every agent process profiles itself (CPU time, all threads) into d
            os.environ["COSIM_AGENT_PROFILE"], os.environ["COSIM_AGENT_PROFILE_CPU"] = d, "1"
        res = launch.deploy(cfg, args.processes, log_dir=Path(d), lookahead_ms=float(args.window))
        if args.profile:
            shutil.copyfile(Path(d) / "agent-0.prof", args.profile)
    s = res.summary
    dep = s["deploy"]
    ticks = round(args.duration / float(cfg["sim"]["dt"]))
    total = 0.0
    for k, v in sorted(dep["sync"].items(), key=lambda kv: int(kv[0])):
        total += v["cpu_s"]
        print(f"process {k:>2}: CPU {1e6 * v['cpu_s'] / ticks:6.0f} us/tick (simulation thread "
              f"{1e6 * v['main_cpu_s'] / ticks:5.0f})  waiting {v['wait_s']:.2f} s  deciding {v['decide_s']:.2f} s")
        others = {k.split(":", 1)[1]: x for k, x in v.items() if k.startswith("thread_cpu_s:") and x > 0}
        if others:  # the other threads (zenoh's), by name; Linux counts them in 10 ms
            print("            other threads: " + "  ".join(f"{name} {1e6 * x / ticks:.0f}"
                                                        for name, x in sorted(others.items())) + " us/tick")
    cc = dep.get("coordinator_cpu_s") or 0.0
    wins = max(int(dep["windows"]), 1)
    print(f"coordinator: CPU {1e6 * cc / wins:6.0f} us/window ({dep['windows']} windows)")
    print(f"P={args.processes} window {args.window} ms: RTF {s['rtf']:.2f}  agent processes "
          f"{1e6 * total / args.processes / ticks:.0f} us/tick each  all {(total + cc) / args.duration:.2f} "
          f"core-s per simulated s  load {load0:.1f} -> {os.getloadavg()[0]:.1f}", flush=True)
    if args.check:
        sim = Simulation(config.resolve({}, sets))
        try:
            ref = sim.run()
        finally:
            sim.close()
        print("identical to inproc:", testing.compare(ref, res).identical)
    return 0


if __name__ == "__main__":
    sys.exit(main())
