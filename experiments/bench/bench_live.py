"""What ``cosim run --live`` costs a run: real-time factors with and without it (prints figures).

The paper's scenario (ten agents, dt = 1 ms, 1 kHz beacons), ``--duration`` simulated
seconds (default 10), run as ``cosim run --quiet --no-figures``, alternately without and
with ``--live`` (a viewer subscribed to every channel: :func:`cosim.live.watch` in a thread
of this process, so the viewer's own work is on the machine too), ``--repeats`` pairs.
RTF is simulated time over the wall time of the simulation (``summary.json``'s ``rtf``:
start-up and writing the outputs are not in it). The machine's ``uptime`` is printed before
and after: other work on the machine slows both figures.

    python experiments/bench/bench_live.py                  # 10 s, 3 pairs
    python experiments/bench/bench_live.py --duration 30 --repeats 5
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import subprocess
import sys
import tempfile
import threading
from pathlib import Path


def run(duration: float, out: Path, live: bool) -> tuple[float, int]:
    """One ``cosim run``; its RTF and the messages a viewer received (0 without --live)."""
    argv = [sys.executable, "-m", "cosim", "run", "--set", f"sim.duration={duration}", "--quiet",
            "--no-figures", "--out", str(out)]
    if not live:
        subprocess.run(argv, check=True)
        return float(json.loads((out / "summary.json").read_text())["rtf"]), 0
    from cosim.live import watch

    proc = subprocess.Popen([*argv, "--live", "--live-wait", "120"], stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    url = next(m.group(1) for line in proc.stderr if (m := re.search(r"(ws://127\.0\.0\.1:\d+)", line)))
    got: list[int] = []
    viewer = threading.Thread(target=lambda: got.extend(1 for _ in watch(url, timeout=120)), daemon=True)
    viewer.start()
    if proc.wait() != 0:
        raise SystemExit(f"cosim run --live failed: {proc.stderr.read()}")
    viewer.join(timeout=30)
    proc.stderr.close()
    return float(json.loads((out / "summary.json").read_text())["rtf"]), len(got)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--repeats", type=int, default=3, help="pairs of runs (without, with --live)")
    a = ap.parse_args()
    print("uptime before:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    rtf: dict[bool, list[float]] = {False: [], True: []}
    with tempfile.TemporaryDirectory() as tmp:
        run(min(a.duration, 0.5), Path(tmp) / "warm", False)  # compile caches, page cache
        for k in range(a.repeats):
            for live in (False, True):
                r, n = run(a.duration, Path(tmp) / f"{k}-{live}", live)
                rtf[live].append(r)
                print(f"pair {k}: {'with' if live else 'without'} --live: RTF {r:.3f}"
                      + (f" ({n} messages to the viewer)" if live else ""), flush=True)
    print("uptime after:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    off, on = statistics.median(rtf[False]), statistics.median(rtf[True])
    print(f"median RTF without --live {off:.3f}, with --live {on:.3f}: "
          f"the run is {100 * (off / on - 1):+.1f} % slower with --live (wall time ratio)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
