"""What ``cosim run --live`` costs a run: real-time factors with and without it (prints figures).

The paper's scenario (ten agents, dt = 1 ms, 1 kHz beacons), ``--duration`` simulated
seconds (default 10), run as ``cosim run --quiet --no-figures``, alternately without and
with ``--live`` (a viewer subscribed to every channel: :func:`cosim.live.watch` in a thread
of this process, so the viewer's own work is on the machine too), ``--repeats`` pairs.
RTF is simulated time over the wall time of the simulation (``summary.json``'s ``rtf``:
start-up and writing the outputs are not in it). On a loaded machine wall time varies more
between runs than the live view costs, so two other figures are printed: the CPU time of
the run's process (all its threads, the server's included; start-up too, the same in both)
and the share of the run's wall time its main thread spent publishing (what ``--live``
prints at the end). The machine's ``uptime`` is printed before and after.

    python experiments/bench/bench_live.py                  # 10 s, 3 pairs
    python experiments/bench/bench_live.py --duration 30 --repeats 5
"""

from __future__ import annotations

import argparse
import json
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
from pathlib import Path


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(duration: float, out: Path, live: bool) -> tuple[float, float, int, str]:
    """One ``cosim run``: its RTF, its process's CPU seconds, the messages a viewer received
    and the live view's closing line (0 and "" without --live)."""
    argv = [sys.executable, "-m", "cosim", "run", "--set", f"sim.duration={duration}", "--quiet",
            "--no-figures", "--out", str(out)]
    cpu0 = _cpu()
    if not live:
        subprocess.run(argv, check=True)
        return float(json.loads((out / "summary.json").read_text())["rtf"]), _cpu() - cpu0, 0, ""
    from cosim.live import watch

    proc = subprocess.Popen([*argv, "--live", "--live-wait", "120"], stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    url = next(m.group(1) for line in proc.stderr if (m := re.search(r"(ws://127\.0\.0\.1:\d+)", line)))
    got: list[int] = []
    viewer = threading.Thread(target=lambda: got.extend(1 for _ in watch(url, timeout=120)), daemon=True)
    viewer.start()
    rest = proc.stderr.read()
    if proc.wait() != 0:
        raise SystemExit(f"cosim run --live failed: {rest}")
    viewer.join(timeout=30)
    proc.stderr.close()
    line = next((x for x in rest.splitlines() if x.startswith("live view:")), "")
    return float(json.loads((out / "summary.json").read_text())["rtf"]), _cpu() - cpu0, len(got), line


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--repeats", type=int, default=3, help="pairs of runs (without, with --live)")
    a = ap.parse_args()
    print("uptime before:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    rtf: dict[bool, list[float]] = {False: [], True: []}
    cpu: dict[bool, list[float]] = {False: [], True: []}
    with tempfile.TemporaryDirectory() as tmp:
        run(min(a.duration, 0.5), Path(tmp) / "warm", False)  # compile caches, page cache
        for k in range(a.repeats):
            for live in (False, True):
                r, c, n, line = run(a.duration, Path(tmp) / f"{k}-{live}", live)
                rtf[live].append(r)
                cpu[live].append(c)
                print(f"pair {k}: {'with' if live else 'without'} --live: RTF {r:.3f}, CPU {c:.2f} s"
                      + (f" ({n} messages to the viewer; {line})" if live else ""), flush=True)
    print("uptime after:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    off, on = statistics.median(rtf[False]), statistics.median(rtf[True])
    c_off, c_on = statistics.median(cpu[False]), statistics.median(cpu[True])
    print(f"median RTF without --live {off:.3f}, with --live {on:.3f}: "
          f"the run is {100 * (off / on - 1):+.1f} % slower with --live (wall time ratio)")
    print(f"median CPU of the run's process without --live {c_off:.2f} s, with --live {c_on:.2f} s "
          f"({100 * (c_on / c_off - 1):+.1f} %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
