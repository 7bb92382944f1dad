"""Benchmark of the MAC: whole ``cosim`` runs over 802.11g CSMA against ns-3 at the same
loads (issue 26), and the MAC models' own throughput. Prints figures; not a test.

    python experiments/bench/bench_mac.py [--seconds 1.0] [--repeat 5] [--cpu 0] [--only NAME ...]
    python experiments/bench/bench_mac.py --kernels [--seconds 1.0] [--repeat 5] [--hz 200] [--cpu 0]

**Runs** (the default). Each load is a whole run (``Simulation.run``: the agents' control
and seeking, the transport, the medium and its MAC; building the run and compiling are
not timed), with the MAC and the same run without one (``radio.mac.kind = "none"``), A B A
B ... ``--repeat`` times each after a warm-up of both, on one core (``--cpu``, default the
first the process may use). Per run: the CPU time (``time.process_time``, the figure that
other processes on the machine disturb least) and the wall time; the real-time factor is
simulated / time, the median of the runs. The loads are those of ns-3's figures (ns-3.37,
Debian's build, raw broadcast of 88-byte payloads at 6 Mbit/s, radio only: no control;
measured on the machine of issue 26's figures, taken as given here):

* ``circle n``: n agents on a circle of 5 m radius, each offered a beacon at 4 kHz
  (``sim.dt = 0.25 ms``: more than 802.11g carries, the queues stay full), ``radio.mac.kind
  = "csma"``, J from the model;
* ``paper hz``: the paper's ten agents, ``radio.mac.preset = "wifi-adhoc"``, beacons at
  ``hz``, J from packets.

Printed per load: ns-3's RTF and the target (twice it), cosim's RTF with the MAC (CPU and
wall), without it, the ratio of the two run times (MAC / no MAC; target <= 1.3) and the
load average beside them.

**Kernels** (``--kernels``): the MAC models alone, (packet, receiver) decisions per second.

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

"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from collections.abc import Callable

import numpy as np

from cosim import config
from cosim.sim.kernel import Simulation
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

#: ns-3's real-time factor at each load (issue 26; radio only); cosim's target is twice it
NS3 = {"circle 2": 19.1, "circle 5": 6.04, "circle 10": 2.69, "circle 20": 1.17,
       "paper 100": 28.9, "paper 250": 12.2, "paper 500": 6.10, "paper 1000": 3.41}
#: the MAC may cost at most this much more than the same run without one
MAC_OVER_NONE = 1.3


def load_config(name: str, seconds: float, mac: bool) -> dict:
    """The configuration of load ``name`` (a key of :data:`NS3`) over ``seconds`` simulated,
    with its MAC or without one."""
    kind, value = name.split()
    if kind == "circle":
        n = int(value)
        ring = [[5.0 * math.cos(2 * math.pi * i / n), 5.0 * math.sin(2 * math.pi * i / n)] for i in range(n)]
        table = {"scenario": {"name": "custom", "positions": ring}}
        sets = ["sim.dt=0.00025", "radio.beacon_hz=4000", *(['radio.mac.kind="csma"'] if mac else [])]
    else:
        table = {}
        sets = [f"radio.beacon_hz={value}", 'esc.j_source="packets"',
                *(['radio.mac.preset="wifi-adhoc"'] if mac else [])]
    return config.resolve(table, [*sets, f"sim.duration={seconds}"])


def timed_run(cfg: dict) -> tuple[float, float]:
    """CPU and wall time (s) of one run (built first, not timed)."""
    sim = Simulation(cfg)
    c0, w0 = time.process_time(), time.perf_counter()
    sim.run()
    return time.process_time() - c0, time.perf_counter() - w0


def run_loads(names: list[str], seconds: float, repeat: int) -> bool:
    """Print the table of the loads ``names``; whether every target was met."""
    print(f"whole runs, {seconds:g} s simulated each, median of {repeat} alternated runs (MAC, none, MAC, ...), "
          f"one core; RTF = simulated / time")
    print(f"{'load':11s} {'ns-3':>6s} {'target':>7s} {'cosim cpu':>10s} {'wall':>6s} {'no MAC':>7s} "
          f"{'MAC/none':>9s} {'load avg':>9s}  verdict")
    ok = True
    for name in names:
        cfgs = {mac: load_config(name, seconds, mac) for mac in (True, False)}
        for mac in (True, False):  # load the compiled kernels, fill the caches
            timed_run(load_config(name, min(seconds, 0.05), mac))
        times: dict[bool, list[tuple[float, float]]] = {True: [], False: []}
        loads = []
        for _ in range(repeat):
            for mac in (True, False):
                times[mac].append(timed_run(cfgs[mac]))
            loads.append(os.getloadavg()[0])
        cpu = {m: statistics.median(c for c, _ in times[m]) for m in times}
        wall = {m: statistics.median(w for _, w in times[m]) for m in times}
        rtf, target = seconds / cpu[True], 2 * NS3[name]
        ratio = statistics.median(a[0] / b[0] for a, b in zip(times[True], times[False], strict=True))
        met = [rtf >= target, ratio <= MAC_OVER_NONE]
        ok &= all(met)
        verdict = ", ".join(f"{what} {'met' if m else 'NOT met'}" for what, m in zip(("2x ns-3", "MAC cost"), met,
                                                                                     strict=True))
        print(f"{name:11s} {NS3[name]:6.2f} {target:7.2f} {rtf:10.2f} {seconds / wall[True]:6.2f} "
              f"{seconds / cpu[False]:7.2f} {ratio:9.2f} {statistics.median(loads):9.2f}  {verdict}")
    return ok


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


def run_kernels(hz: float, seconds: float, repeat: int) -> bool:
    """Print the MAC models' own throughput; whether every target was met."""
    print(f"{N} agents in range, beacons at {hz:g} Hz each; best and median of {repeat} runs of ~{seconds:g} s")
    print(f"{'case':26s} {'best (pairs/s)':>15s} {'median':>12s} {'target':>10s}")
    ok = True
    cases: dict[str, tuple[Callable[[float], int], float | None]] = {
        "csma, 100 ms windows": (mac_workload("csma", hz, 0.1), TARGETS["csma"]),
        "tdma, 100 ms windows": (mac_workload("tdma", hz, 0.1), TARGETS["tdma"]),
        "shadowing + decide_pairs": (shadow_workload(hz), TARGETS["shadowing"]),
        "csma, 1 ms windows": (mac_workload("csma", hz, 1e-3), None),
        "tdma, 1 ms windows": (mac_workload("tdma", hz, 1e-3), None),
    }
    for name, (run, target) in cases.items():
        rates = time_case(run, seconds, repeat)
        best, med = max(rates), statistics.median(rates)
        verdict = ""
        if target is not None:
            verdict = f"{target:10,.0f} {'met' if best >= target else 'NOT met'}"
            ok &= best >= target
        else:  # per advance call: the window's pairs at the best rate
            pairs_per_call = hz * N * (N - 1) * 1e-3
            verdict = f"{'':10s} {1e6 * pairs_per_call / best:.1f} us per 1 ms window"
        print(f"{name:26s} {best:15,.0f} {med:12,.0f} {verdict}")
    return ok


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=1.0,
                    help="simulated seconds of each run (with --kernels: wall time of each timed run), s")
    ap.add_argument("--repeat", type=int, default=5, help="timed runs per case")
    ap.add_argument("--cpu", type=int, default=None, help="pin the process to this CPU (default: the first allowed)")
    ap.add_argument("--only", nargs="+", default=None, metavar="NAME",
                    help=f"these loads only, e.g. 'circle 2' 'paper 1000' (of: {', '.join(NS3)})")
    ap.add_argument("--kernels", action="store_true", help="the MAC models alone (pairs per second)")
    ap.add_argument("--hz", type=float, default=200.0, help="--kernels: beacons per second per agent")
    args = ap.parse_args(argv)
    if args.only is not None and not set(args.only) <= set(NS3):
        ap.error(f"--only: unknown load {sorted(set(args.only) - set(NS3))[0]!r}; known: {', '.join(NS3)}")
    os.sched_setaffinity(0, {args.cpu if args.cpu is not None else min(os.sched_getaffinity(0))})
    if args.kernels:
        return 0 if run_kernels(args.hz, args.seconds, args.repeat) else 1
    return 0 if run_loads(args.only or list(NS3), args.seconds, args.repeat) else 1


if __name__ == "__main__":
    raise SystemExit(main())
