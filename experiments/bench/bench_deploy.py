"""Deployment benchmark: real-time factors of the paper's scenario over zenoh (prints figures).

The paper's ten agents, 30 s simulated, dt = 1 ms, 1 kHz beacons:

* in process (``inproc``) against the single-process zenoh transport (wall time ratio);
* ``cosim deploy`` on P = 1, 2, 5 and 10 agent processes with a 1 ms window (the
  paper's radio: no latency, so the lookahead is one tick) and a 10 ms window
  (``radio.latency_ms = 10``, which allows it).

RTF is simulated time over the wall time of the run itself (from the
coordinator's go to the last window; start-up, warm-up and gathering are
reported apart). CPU is what every process of the run (all their threads, the
coordinator's included) used per simulated second: on a machine with C cores
the RTF cannot exceed C over it, whatever the load. Every deployed run is also checked to equal the in-process run
of its configuration, bit for bit. The machine's load average is printed with
each figure: other work on the machine slows every figure down.

    python experiments/bench/bench_deploy.py                      # everything, 30 s each
    python experiments/bench/bench_deploy.py --duration 5 --processes 2,10 --windows 1
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from cosim import config, testing
from cosim.deploy.launch import deploy
from cosim.sim.kernel import Simulation


def _cfg(duration: float, window_ms: int) -> dict[str, Any]:
    sets = [f"sim.duration={duration}"]
    if window_ms > 1:
        sets.append(f"radio.latency_ms={window_ms}")
    return config.resolve({}, sets)


def _load() -> str:
    return "/".join(f"{x:.1f}" for x in os.getloadavg())


def _single(cfg: dict[str, Any], kind: str) -> tuple[float, Any]:
    c = copy.deepcopy(cfg)
    c["sim"]["transport"] = kind
    sim = Simulation(c)
    try:
        res = sim.run()
    finally:
        sim.close()
    return sim.wall_s, res


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--duration", type=float, default=30.0, help="simulated seconds (default 30)")
    p.add_argument("--processes", default="1,2,5,10", help="agent process counts (default 1,2,5,10)")
    p.add_argument("--windows", default="1,10", help="windows in ms (default 1,10)")
    p.add_argument("--no-single", action="store_true", help="skip inproc against single-process zenoh")
    p.add_argument("--no-check", action="store_true", help="do not compare with the in-process runs")
    p.add_argument("--json", default=None, help="also write the figures to this JSON file")
    args = p.parse_args(argv)
    procs = [int(x) for x in args.processes.split(",")]
    windows = [int(x) for x in args.windows.split(",")]
    print(f"bench_deploy: {args.duration:g} s simulated, {os.cpu_count()} cores, python {sys.version.split()[0]}",
          flush=True)
    rows: list[dict[str, Any]] = []
    ref: dict[int, Any] = {}
    if not args.no_single or not args.no_check:
        for w in windows:
            cfg = _cfg(args.duration, w)
            load = _load()
            wall, ref[w] = _single(cfg, "inproc")
            print(f"inproc        window {w:>2} ms: wall {wall:7.2f} s  RTF {args.duration / wall:6.2f}  "
                  f"load {load}", flush=True)
            rows.append({"what": "inproc", "window_ms": w, "wall_s": wall, "rtf": args.duration / wall})
            if not args.no_single and w == windows[0]:
                load = _load()
                zwall, zres = _single(cfg, "zenoh")
                same = testing.compare(ref[w], zres).identical
                print(f"zenoh (1 proc) window {w:>2} ms: wall {zwall:7.2f} s  RTF {args.duration / zwall:6.2f}  "
                      f"{zwall / wall:.2f} x inproc  identical {same}  load {load}", flush=True)
                rows.append({"what": "zenoh-single", "window_ms": w, "wall_s": zwall, "rtf": args.duration / zwall,
                             "vs_inproc": zwall / wall, "identical": same})
    for w in windows:
        for n in procs:
            cfg = _cfg(args.duration, w)
            load = _load()
            t = time.perf_counter()
            with tempfile.TemporaryDirectory() as d:
                res = deploy(cfg, n, log_dir=Path(d), lookahead_ms=float(w))
            total = time.perf_counter() - t
            s = res.summary
            sync = s["deploy"]["sync"].values()
            wait = statistics.mean(v["wait_s"] for v in sync) / s["wall_time_s"]
            decide = statistics.mean(v["decide_s"] for v in sync) / s["wall_time_s"]
            same = None if args.no_check else testing.compare(ref[w], res).identical
            cpu = sum(v.get("cpu_s", 0.0) for v in sync) + (s["deploy"].get("coordinator_cpu_s") or 0.0)
            print(f"deploy P={n:<2}   window {w:>2} ms: wall {s['wall_time_s']:7.2f} s  RTF {s['rtf']:6.2f}  "
                  f"(total {total:6.1f} s with start-up)  waiting {100 * wait:4.0f} %  deciding {100 * decide:4.0f} %"
                  f"  CPU {cpu / args.duration:5.2f} core-s per simulated s  identical {same}  load {load}",
                  flush=True)
            rows.append({"what": "deploy", "processes": n, "window_ms": w, "wall_s": s["wall_time_s"],
                         "rtf": s["rtf"], "total_s": total, "wait_fraction": wait, "decide_fraction": decide,
                         "cpu_per_sim_s": cpu / args.duration, "identical": same, "load": load})
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
