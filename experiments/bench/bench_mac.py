"""Benchmark of the MAC models and shadowing: (packet, receiver) decisions per second.

The paper's ten agents (all within sensing and interference range, 300 m) each
offer beacons at ``--hz`` (200 Hz: about what 802.11g carries for ten agents); the
MAC is advanced one window at a time and every finalised frame is decided at the
nine other agents (``Mac.receive``). Counted: (frame, receiver) pairs per second of
wall time on one core, offer, advance and reception included. Two windows: 100 ms
(the compiled loops' throughput, which the targets are about) and 1 ms (a tick, the
window of a CSMA deployment: there the fixed cost of each ``advance`` dominates, and
is printed per call). CSMA is the 802.11g DCF; TDMA is the same superframe model on
the 802.11g PHY with 0.5 ms slots (one per agent: 200 slots/s each), since 802.15.4's
10 ms slots carry only 10 beacons/s per agent and the cost per pair does not depend
on the slot length. Shadowing: ``ShadowField.db`` of each pair plus
``Radio.decide_pairs`` with it. The ideal MAC's figure is that of ``bench_radio.py``
(the radio is unchanged when no MAC is used).

    python experiments/bench/bench_mac.py [--seconds 1.0] [--repeat 5] [--hz 200] [--cpu 0]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from collections.abc import Callable

import numpy as np

from radios import DOT11G, Radio, RadioParams
from radios.mac import Csma, Tdma, make_mac
from radios.shadowing import ShadowField, Shadowing

#: the paper's initial positions (SPEC 1), m
POSITIONS = np.array(
    [(0, 0), (25, 25), (50, 0), (25, -25), (25, 0), (150, 0), (225, 0), (188, 63),
     (188, -63), (188, 0)],
    dtype=np.float64,
)
N = len(POSITIONS)
TARGETS = {"csma": 3e5, "tdma": 1e6, "shadowing": 1e6}


def mac_workload(kind: str, hz: float, window: float) -> Callable[[float], int]:
    """A function running ``sim_s`` more simulated seconds; returns pairs decided."""
    params = Csma() if kind == "csma" else Tdma(phy=DOT11G, slot_s=0.5e-3, tx_offset_s=0.0)
    mac = make_mac(params, 1, N)
    state = {"t": 0.0, "seq": 0, "calls": 0}
    period = 1.0 / hz

    def run(sim_s: float) -> int:
        pairs = 0
        t_end = state["t"] + sim_s
        while state["t"] < t_end - 1e-12:
            t0 = state["t"]
            t1 = t0 + window
            k0 = math.ceil(t0 / period - 1e-9)
            k1 = math.ceil(t1 / period - 1e-9)
            if k1 > k0:
                ks = np.arange(k0, k1)
                snd = np.tile(np.arange(N), ks.size)
                mac.offer(snd, np.repeat(ks, N), np.repeat(ks * period, N), POSITIONS[snd, 0],
                          POSITIONS[snd, 1])
            tx = mac.advance(t1)
            state["calls"] += 1
            if len(tx):
                f = np.repeat(np.arange(len(tx)), N - 1)
                r = (np.tile(np.arange(1, N), len(tx)) + tx.sender[f]) % N
                mac.receive(tx, f, r, POSITIONS[r])
                pairs += f.size
            state["t"] = t1
        return pairs

    return run


def shadow_workload(hz: float, rounds: int = 10) -> Callable[[float], int]:
    """Shadowing and the radio's decision of ``rounds`` beacons of every agent per call
    (a window's beacons at once, as the medium decides them)."""
    field = ShadowField(Shadowing(), 1, N)
    radio = Radio(RadioParams(), 1, N)
    state = {"seq": 0}
    snd1 = np.repeat(np.arange(N), N - 1)
    rx1 = (np.tile(np.arange(1, N), N) + snd1) % N
    snd, rx = np.tile(snd1, rounds), np.tile(rx1, rounds)
    d = np.linalg.norm(POSITIONS[snd] - POSITIONS[rx], axis=1)
    step = np.repeat(np.arange(rounds), snd1.size)

    def run(sim_s: float) -> int:
        pairs = 0
        for _ in range(max(1, round(sim_s * hz / rounds))):
            q = state["seq"] + step
            drift = 1e-3 * q[:, None]  # agents move: the field is evaluated anew each time
            s = field.db(snd, rx, POSITIONS[snd] + drift, POSITIONS[rx] + drift)
            radio.decide_pairs(snd, q, q / hz, rx, d, shadow_db=s)
            state["seq"] += rounds
            pairs += snd.size
        return pairs

    return run


def time_case(run: Callable[[float], int], seconds: float, repeat: int) -> list[float]:
    run(0.05)  # compile / load the numba cache
    t0 = time.perf_counter()
    run(0.05)
    per_sim_s = (time.perf_counter() - t0) / 0.05
    sim = max(0.01, seconds / per_sim_s)
    rates = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        pairs = run(sim)
        rates.append(pairs / (time.perf_counter() - t0))
    return rates


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=1.0, help="wall time of one timed run, s")
    ap.add_argument("--repeat", type=int, default=5, help="timed runs per case")
    ap.add_argument("--hz", type=float, default=200.0, help="beacons per second per agent")
    ap.add_argument("--cpu", type=int, default=None, help="pin the process to this CPU")
    args = ap.parse_args(argv)
    if args.cpu is not None:
        os.sched_setaffinity(0, {args.cpu})
    print(f"{N} agents in range, beacons at {args.hz:g} Hz each; "
          f"best and median of {args.repeat} runs of ~{args.seconds:g} s")
    print(f"{'case':26s} {'best (pairs/s)':>15s} {'median':>12s} {'target':>10s}")
    ok = True
    cases: dict[str, tuple[Callable[[float], int], float | None]] = {
        "csma, 100 ms windows": (mac_workload("csma", args.hz, 0.1), TARGETS["csma"]),
        "tdma, 100 ms windows": (mac_workload("tdma", args.hz, 0.1), TARGETS["tdma"]),
        "shadowing + decide_pairs": (shadow_workload(args.hz), TARGETS["shadowing"]),
        "csma, 1 ms windows": (mac_workload("csma", args.hz, 1e-3), None),
        "tdma, 1 ms windows": (mac_workload("tdma", args.hz, 1e-3), None),
    }
    for name, (run, target) in cases.items():
        rates = time_case(run, args.seconds, args.repeat)
        best, med = max(rates), statistics.median(rates)
        verdict = ""
        if target is not None:
            verdict = f"{target:10,.0f} {'met' if best >= target else 'NOT met'}"
            ok &= best >= target
        else:  # per advance call: the window's pairs at the best rate
            pairs_per_call = args.hz * N * (N - 1) * 1e-3
            verdict = f"{'':10s} {1e6 * pairs_per_call / best:.1f} us per 1 ms window"
        print(f"{name:26s} {best:15,.0f} {med:12,.0f} {verdict}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
