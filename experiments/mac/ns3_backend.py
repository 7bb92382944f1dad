"""``ns3_reference.py``'s scenarios through the project's own ns-3 backend (``radio.backend = "ns3"``).

The same scenarios as ``ns3_reference.py`` (the saturated 5 m circle at 4 kHz per station;
the paper's ten agents, frozen, at ``--paper-hz``), driven through
:class:`cosim.net.ns3.backend.Ns3Medium` in lock step instead of a standalone ns-3
program: one tick per offer period, each station's beacon handed to ns-3 at its own fixed
offset after the tick (drawn as ``ns3_reference.py`` draws them), the receptions taken
from the backend at every step. Writes the same JSON, so ``validate.py --ns3-json`` reads
either, and ``validate.py --ns3-backend`` runs this in process.

    python experiments/mac/ns3_backend.py [--n 2 5 10 20] [--paper-hz 100 250 500 1000]
        [--seconds 10] [--warmup 1] [--seed 1] [--out experiments/mac/ns3_backend.json]

Needs the ns3 extra (``pip install -e ".[ns3]"``).
"""

from __future__ import annotations

import argparse
import math
import random
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from ns3_reference import DETECT_RANGE_M, PAPER, PAYLOAD, PERIOD_S, RADIUS_M, circle, write_json  # noqa: E402


def _medium(n: int, period: float, offsets: list[float], seed: int) -> Any:
    """An :class:`~cosim.net.ns3.backend.Ns3Medium` of ``n`` agents, one tick per ``period`` (s),
    agent ``i``'s beacons handed to ns-3 ``offsets[i]`` s after their tick."""
    from cosim.net.ns3 import Ns3Params
    from cosim.net.ns3.backend import Ns3Medium
    from radios import Radio, RadioParams

    off_ns = np.array([round(o * 1e9) for o in offsets], dtype=np.int64)

    class Offsets(Ns3Medium):
        def send_times_ns(self, rows: npt.NDArray[np.float64], sender: npt.NDArray[np.int64], start: int
                          ) -> npt.NDArray[np.int64]:
            return start * self._dt_ns + off_ns[sender]

    return Offsets(Radio(RadioParams(), seed, n), period, Ns3Params(payload_bytes=PAYLOAD))


def run(n: int, seconds: float, warmup: float, seed: int, positions: list[tuple[float, float]] | None = None,
        period: float = PERIOD_S) -> dict[str, object]:
    """``ns3_reference.run``'s figures of the same scenario, through the backend."""
    from cosim.model.beacon import WIDTH, Col

    pos = np.array(positions if positions is not None else circle(n), dtype=float)
    rng = random.Random(seed)
    offsets = [rng.uniform(0.0, period) for _ in range(n)]
    medium = _medium(n, period, offsets, seed)
    first, last = round(warmup / period), round((warmup + seconds) / period)
    rows = np.zeros((n, WIDTH))
    rows[:, Col.SENDER] = rows[:, Col.ORIGIN] = np.arange(n)
    rows[:, [Col.X, Col.Y]] = rows[:, [Col.TX, Col.TY]] = pos
    cand = np.arange(n)
    rx = 0
    wall = time.perf_counter()
    for s in range(last):
        if s == first:
            medium.reset_air()
        rows[:, [Col.SEQ, Col.TICK]] = s
        rows[:, Col.T_SEND] = s * period
        medium.deliver(rows, cand, pos, span=(s, s + 1))
        if s >= first:
            rx += int(np.count_nonzero(medium.last_times >= first * period))
    wall = time.perf_counter() - wall
    tx, busy = medium.air()
    tx_by = medium.transmissions_by_agent()
    medium.close()
    near = [sum(1 for j in range(n) if j != i and math.dist(pos[i], pos[j]) <= DETECT_RANGE_M) for i in range(n)]
    pairs = sum(t * k for t, k in zip(tx_by, near, strict=True))
    return {"n": n, "transmissions": tx, "receptions": rx, "frames_per_s": rx / (n - 1) / seconds,
            "pairs_lost": 1.0 - rx / ((n - 1) * tx) if tx else math.nan, "busy": busy / seconds,
            "pdr_in_range": rx / pairs if pairs else math.nan, "period_s": period,
            "positions": pos.tolist(), "offsets_s": offsets, "airtime_s": medium.airtime_s(), "wall_s": wall}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[2, 5, 10, 20])
    ap.add_argument("--paper-hz", type=float, nargs="*", default=[100.0, 250.0, 500.0, 1000.0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--warmup", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, default=HERE / "ns3_backend.json")
    a = ap.parse_args(argv)
    if any(k < 2 for k in a.n) or any(not h > 0 for h in a.paper_hz):
        print(f"--n: every n must be >= 2 and --paper-hz every rate > 0 Hz, got {a.n}, {a.paper_hz}", file=sys.stderr)
        return 2
    if not a.seconds > 0 or not a.warmup >= 0:
        print(f"--seconds must be > 0 and --warmup >= 0, got {a.seconds}, {a.warmup}", file=sys.stderr)
        return 2
    from cosim.net import ns3

    if not ns3.available():
        print(f"ns3_backend: no ns3 wheel here: {ns3.EXTRA}", file=sys.stderr)
        return 2
    write_json(a.out, figures(a.n, a.paper_hz, a.seconds, a.warmup, a.seed))
    return 0


def figures(ns: list[int], paper_hz: list[float], seconds: float, warmup: float, seed: int) -> dict[str, Any]:
    """The JSON document of ``ns3_reference.py``, through the backend (printing a line per row)."""
    rows = []
    for n in ns:
        r = run(n, seconds, warmup, seed)
        rows.append(r)
        print(f"backend n = {n:2d}: {r['frames_per_s']:7.1f} frames/s, pairs lost {r['pairs_lost']:.3f}, busy "
              f"{r['busy']:.3f}, {r['transmissions']} transmissions ({r['wall_s']:.1f} s)", flush=True)
    paper = []
    for hz in paper_hz:
        r = run(len(PAPER), seconds, warmup, seed, positions=PAPER, period=1.0 / hz)
        r["hz"] = hz
        paper.append(r)
        print(f"backend paper {hz:6.0f} Hz: {r['frames_per_s']:7.1f} frames/s, PDR within {DETECT_RANGE_M:.1f} m "
              f"{r['pdr_in_range']:.3f}, busy {r['busy']:.3f} ({r['wall_s']:.1f} s)", flush=True)
    return {"ns3": "3.44 (PyPI ns3) through cosim.net.ns3", "seconds": seconds, "warmup": warmup, "seed": seed,
            "period_s": PERIOD_S, "radius_m": RADIUS_M, "payload_bytes": PAYLOAD, "detect_range_m": DETECT_RANGE_M,
            "rows": rows, "paper": paper}


if __name__ == "__main__":
    sys.exit(main())
