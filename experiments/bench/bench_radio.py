"""Benchmark of the radio's per-packet decisions (loss and delay together).

Each call is one broadcast of the paper's ten-agent scenario: ``Radio.decide`` for
one sender and its nine receivers at their true distances, senders in turn, each
with its own increasing sequence number (beacons at 100 Hz). Reported: (packet,
receiver) decisions per second on one core (single thread; ``--cpu`` pins it).
Every compiled case (the loss models with memory included: Gilbert-Elliott bursts,
Clarke fading, blackouts) must reach :data:`TARGET`; the Gauss-Markov chain, kept in
numpy to compare with, is shown for reference.

    python experiments/bench/bench_radio.py [--seconds 1.0] [--repeat 5] [--cpu 0]

The same workloads are timed by ``tests/radios/test_bench_radio.py`` under
pytest-benchmark (``pytest -m bench tests/radios/test_bench_radio.py``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from dataclasses import dataclass, field

import numpy as np

from radios import Blackout, CorrelatedFading, Fate, GilbertElliott, Radio, RadioParams, preset

#: the paper's initial positions (SPEC 1), m
POSITIONS = np.array(
    [(0, 0), (25, 25), (50, 0), (25, -25), (25, 0), (150, 0), (225, 0), (188, 63),
     (188, -63), (188, 0)],
    dtype=np.float64,
)

BURSTS = GilbertElliott.with_mean_loss(0.05, 4.0)  #: 5 % loss in bursts of 4 packets
CLARKE = CorrelatedFading(8.0, 1e-2, model="clarke")  #: 8 Hz Doppler (1 m/s at 2.4 GHz)

CASES: dict[str, RadioParams] = {
    "rayleigh + constant delay (default)": RadioParams(),
    "rayleigh + wifi-adhoc delay": RadioParams(delay=preset("wifi-adhoc")),
    "rayleigh + gilbert-elliott bursts": RadioParams(burst=BURSTS),
    "clarke fading (8 Hz)": RadioParams(outage="correlated", fading=CLARKE),
    "clarke fading + bursts + blackout": RadioParams(
        outage="correlated", fading=CLARKE, burst=BURSTS, blackouts=(Blackout(1e9, 2e9, agent=0),),
    ),
    "gauss-markov fading (numpy, reference)": RadioParams(
        outage="correlated", fading=CorrelatedFading(8.0, 1e-2, model="gauss-markov")
    ),
}
DEFAULT_CASE = "rayleigh + constant delay (default)"
#: cases kept to compare with, not held to the target (not compiled)
REFERENCE = frozenset({"gauss-markov fading (numpy, reference)"})
TARGET = 1e6  #: decisions/s every compiled case must reach


@dataclass
class Workload:
    """Broadcasts of the ten agents in turn; sequence numbers continue across calls."""

    params: RadioParams
    seed: int = 1
    beacon_hz: float = 100.0
    k: int = 0  #: broadcasts decided so far
    radio: Radio = field(init=False)
    receivers: list[np.ndarray] = field(init=False)
    distances: list[np.ndarray] = field(init=False)

    def __post_init__(self) -> None:
        n = len(POSITIONS)
        self.radio = Radio(self.params, self.seed, n)
        d = np.linalg.norm(POSITIONS[:, None, :] - POSITIONS[None, :, :], axis=-1)
        ids = np.arange(n, dtype=np.int64)
        self.receivers = [ids[ids != s] for s in range(n)]
        self.distances = [np.ascontiguousarray(d[s, ids != s]) for s in range(n)]

    @property
    def fanout(self) -> int:
        return len(POSITIONS) - 1

    def run(self, calls: int) -> Fate | None:
        """Decide ``calls`` broadcasts; returns the last fate."""
        n = len(POSITIONS)
        decide, rx, dist = self.radio.decide, self.receivers, self.distances
        dt = 1.0 / self.beacon_hz
        fate = None
        k0 = self.k
        for k in range(k0, k0 + calls):
            s, seq = k % n, k // n
            fate = decide(s, seq, seq * dt + s * 1e-4, rx[s], dist[s])
        self.k = k0 + calls
        return fate

    def delivered_ratio(self, calls: int) -> float:
        """Fraction delivered over ``calls`` further broadcasts (a sanity check)."""
        n = len(POSITIONS)
        got = total = 0
        k0 = self.k
        for k in range(k0, k0 + calls):
            s, seq = k % n, k // n
            fate = self.radio.decide(s, seq, seq / self.beacon_hz + s * 1e-4,
                                     self.receivers[s], self.distances[s])
            got += int(np.count_nonzero(fate.delivered))
            total += fate.cause.size
        self.k = k0 + calls
        return got / total


def time_case(params: RadioParams, seconds: float, repeat: int) -> list[float]:
    """Decisions per second of ``repeat`` timed runs of about ``seconds`` each."""
    w = Workload(params)
    w.run(200)  # compile / load the numba cache, fill the per-link state
    t0 = time.perf_counter()
    w.run(200)
    per_call = (time.perf_counter() - t0) / 200
    calls = max(100, int(seconds / per_call))
    rates = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        w.run(calls)
        rates.append(calls * w.fanout / (time.perf_counter() - t0))
    return rates


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=1.0, help="length of one timed run, s")
    ap.add_argument("--repeat", type=int, default=5, help="timed runs per case")
    ap.add_argument("--cpu", type=int, default=None, help="pin the process to this CPU")
    args = ap.parse_args(argv)
    if args.cpu is not None:
        os.sched_setaffinity(0, {args.cpu})
    print(f"Radio.decide, one broadcast to {len(POSITIONS) - 1} receivers per call, "
          f"best and median of {args.repeat} runs of ~{args.seconds:g} s")
    print(f"{'case':40s} {'best (dec/s)':>14s} {'median (dec/s)':>15s} {'us/call':>9s}")
    ok = True
    for name, params in CASES.items():
        rates = time_case(params, args.seconds, args.repeat)
        best, med = max(rates), statistics.median(rates)
        fanout = len(POSITIONS) - 1
        print(f"{name:40s} {best:14,.0f} {med:15,.0f} {1e6 * fanout / best:9.2f}")
        if best < TARGET and name not in REFERENCE:
            ok = False
    print(f"target for every compiled case: >= {TARGET:,.0f} decisions/s: {'met' if ok else 'NOT met'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
