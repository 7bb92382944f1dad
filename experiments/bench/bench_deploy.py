"""Deployment benchmark: real-time factors of the paper's scenario over zenoh (prints figures).

The paper's ten agents, 30 s simulated, dt = 1 ms, 1 kHz beacons:

* in process (``inproc``) against the single-process zenoh transport (wall time ratio);
* ``cosim deploy`` on P = 1, 2, 5 and 10 agent processes with a 1 ms window (the
  paper's radio: no latency, so the lookahead is one tick) and a 10 ms window
  (``radio.latency_ms = 10``, which allows it).

RTF is simulated time over the wall time of the run itself (from the
coordinator's go to the last window; start-up, from the coordinator's session to
its go, and gathering are reported apart). CPU is what every process of the run
(all their threads, the coordinator's included) used per simulated second: on a
machine with C cores the RTF cannot exceed C over it, whatever the load; per window
and process it is the ceiling of a machine with a core per process, where a window
costs that CPU and one trip on the wire (``--barrier``: the plain barrier's step at
N = 2, one hop between peers), so that ``RTF <= window / (CPU + wire)`` there. Every
deployed run is also checked to equal the in-process run of its configuration, bit
for bit. ``--barrier`` also runs the plain barrier (``bench_barrier.py``, both
layouts) at every process count, in the same run, for the ratios. The machine's
load average (``uptime``) is printed with each figure: other work on the machine
slows every figure down.

    python experiments/bench/bench_deploy.py --barrier            # everything, 30 s each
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


def _single(cfg: dict[str, Any], kind: str) -> tuple[float, Any]:
    c = copy.deepcopy(cfg)
    c["sim"]["transport"] = kind
    sim = Simulation(c)
    try:
        res = sim.run()
    finally:
        sim.close()
    return sim.wall_s, res


def _barriers(args: argparse.Namespace, procs: list[int], rows: list[dict[str, Any]]) -> float:
    """The plain barrier at every process count (> 1), both layouts; the step time of
    the peer layout at N = 2, s (one trip on the wire and two processes' wake-ups)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bench_barrier

    steps = max(1000, min(5000, round(args.duration * 1000)))
    wire_s = 0.0
    for mode in bench_barrier.MODES:
        for n in sorted({2, *procs} - {1}):
            load = _uptime()
            r = bench_barrier.barrier(n, steps, mode=mode)
            print(f"barrier {mode:<6} N={n:<2}: {r.steps_per_s:7.0f} steps/s  RTF(1 ms) {r.rtf_1ms:6.3f}  "
                  f"load {load}", flush=True)
            rows.append({"what": "barrier", "mode": mode, "processes": n, "rtf": r.rtf_1ms, "load": load})
            if mode == "peer" and n == 2:
                wire_s = r.wall_s / r.steps
    return wire_s


def _deployed(args: argparse.Namespace, n: int, w: int, ref: Any, wire_s: float | None) -> dict[str, Any]:
    """One deployment of ``n`` processes with ``w`` ms windows: its figures, printed and returned."""
    cfg = _cfg(args.duration, w)
    load = _uptime()
    t = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        res = deploy(cfg, n, log_dir=Path(d), lookahead_ms=float(w))
    total = time.perf_counter() - t
    s = res.summary
    dep = s["deploy"]
    sync = dep["sync"].values()
    wait = statistics.mean(v["wait_s"] for v in sync) / s["wall_time_s"]
    cpu = sum(v.get("cpu_s", 0.0) for v in sync) + (dep.get("coordinator_cpu_s") or 0.0)
    per = statistics.mean(v.get("cpu_s", 0.0) / max(v["windows"], 1) for v in sync)  # per window and process
    main = statistics.mean(v.get("main_cpu_s", 0.0) / max(v["windows"], 1) for v in sync)
    same = None if ref is None else testing.compare(ref, res).identical
    ceiling = "" if wire_s is None else f"  core each: RTF <= {w * 1e-3 / (per + wire_s):5.2f}"
    print(f"deploy P={n:<2} window {w:>2} ms: wall {s['wall_time_s']:7.2f} s  RTF {s['rtf']:6.2f}  start-up "
          f"{dep['startup_s']:5.2f} s (total {total:6.1f} s)  waiting {100 * wait:3.0f} %  CPU "
          f"{cpu / args.duration:5.2f} core-s/sim-s, {1e6 * per:5.0f} us per window and process "
          f"({1e6 * main:4.0f} in the simulation's thread){ceiling}  identical {same}  load {load}", flush=True)
    return {"what": "deploy", "processes": n, "window_ms": w, "wall_s": s["wall_time_s"], "rtf": s["rtf"],
            "startup_s": dep["startup_s"], "total_s": total, "wait_fraction": wait,
            "cpu_per_sim_s": cpu / args.duration, "cpu_per_window_process_s": per, "main_cpu_per_window_s": main,
            "identical": same, "load": load}


def _uptime() -> str:
    """The load averages (1, 5, 15 min), as ``uptime`` gives them."""
    return "/".join(f"{x:.1f}" for x in os.getloadavg())


def _uptime_line() -> str:
    """What ``uptime`` says."""
    import shutil
    import subprocess

    if shutil.which("uptime"):
        return subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout.strip()
    return "load average: " + _uptime()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--duration", type=float, default=30.0, help="simulated seconds (default 30)")
    p.add_argument("--processes", default="1,2,5,10", help="agent process counts (default 1,2,5,10)")
    p.add_argument("--windows", default="1,10", help="windows in ms (default 1,10)")
    p.add_argument("--no-single", action="store_true", help="skip inproc against single-process zenoh")
    p.add_argument("--no-check", action="store_true", help="do not compare with the in-process runs")
    p.add_argument("--barrier", action="store_true", help="also the plain barrier at each process count")
    p.add_argument("--json", default=None, help="also write the figures to this JSON file")
    args = p.parse_args(argv)
    procs = [int(x) for x in args.processes.split(",")]
    windows = [int(x) for x in args.windows.split(",")]
    print(f"bench_deploy: {args.duration:g} s simulated, {os.cpu_count()} cores, python {sys.version.split()[0]}",
          flush=True)
    print(f"before: {_uptime_line()}", flush=True)
    rows: list[dict[str, Any]] = []
    ref: dict[int, Any] = {}
    if not args.no_single or not args.no_check:
        for w in windows:
            cfg = _cfg(args.duration, w)
            load = _uptime()
            wall, ref[w] = _single(cfg, "inproc")
            print(f"inproc        window {w:>2} ms: wall {wall:7.2f} s  RTF {args.duration / wall:6.2f}  "
                  f"load {load}", flush=True)
            rows.append({"what": "inproc", "window_ms": w, "wall_s": wall, "rtf": args.duration / wall})
            if not args.no_single and w == windows[0]:
                load = _uptime()
                zwall, zres = _single(cfg, "zenoh")
                same = testing.compare(ref[w], zres).identical
                print(f"zenoh (1 proc) window {w:>2} ms: wall {zwall:7.2f} s  RTF {args.duration / zwall:6.2f}  "
                      f"{zwall / wall:.2f} x inproc  identical {same}  load {load}", flush=True)
                rows.append({"what": "zenoh-single", "window_ms": w, "wall_s": zwall, "rtf": args.duration / zwall,
                             "vs_inproc": zwall / wall, "identical": same})
    wire_s = _barriers(args, procs, rows) if args.barrier else None
    for w in windows:
        for n in procs:
            rows.append(_deployed(args, n, w, ref.get(w), wire_s))
    print(f"after: {_uptime_line()}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
