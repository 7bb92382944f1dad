"""ns-3 as the reference of the emulated MAC: n saturated 802.11g stations on a circle.

802.11g ad hoc (``AdhocWifiMac``, non-QoS DCF: CWmin 15, AIFSN 2), ERP-OFDM 6 Mbit/s for
every frame (``ConstantRateWifiManager``, ``NonUnicastMode`` too), YANS PHY and channel
with ns-3's defaults (``YansWifiChannelHelper::Default``: log-distance loss, exponent 3,
46.68 dB at 1 m, constant-speed propagation delay; 16.02 dBm, noise figure 7 dB, the
4 dB ``ThresholdPreambleDetectionModel``, NIST error model). Each of ``n`` stations on a
circle of 5 m radius sends a raw broadcast of 88 bytes (``WifiNetDevice::Send``: LLC/SNAP
added, 124-byte MPDU, 198 us on the air with the 6 us signal extension) every 250 us (4 kHz,
more than the channel carries: the queues stay full), from a start drawn uniformly in
[0, 250 us). Counted over the steady window [warmup, warmup + seconds): transmissions
(``PhyTxBegin``), receptions (``MacRx`` at every other station), and the busy time (the
union of the transmissions' intervals). Also the paper's ten agents (SPEC 1, frozen) at
``--paper-hz`` beacon rates, with their PDR over the pairs within ns-3's preamble
detection range (``DETECT_RANGE_M``, 51.4 m: no frame is received farther).

Figures per n (those of issue 28's table): successful frames/s = receptions / (n - 1) /
seconds; fraction of (transmission, receiver) pairs lost = 1 - receptions / ((n - 1)
transmissions); busy fraction.

Runs with the PyPI ``ns3`` wheel (3.44, cppyy bindings), in a venv of its own::

    python3 -m venv .venv-ns3 && .venv-ns3/bin/pip install ns3
    .venv-ns3/bin/python experiments/mac/ns3_reference.py [--n 2 5 10 20]
        [--paper-hz 100 250 500 1000] [--seconds 10] [--warmup 1] [--seed 1]
        [--out experiments/mac/ns3_reference.json]

It imports nothing of the project (the project's venv has no ns-3): ``validate.py`` reads
the JSON it writes (atomically) or runs it with ``--ns3-python``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

PERIOD_S = 250e-6  #: s between offers at one station (4 kHz)
RADIUS_M = 5.0
PAYLOAD = 88  #: bytes
HERE = Path(__file__).resolve().parent

_CPP = r"""
#include "ns3/core-module.h"
#include "ns3/network-module.h"
#include "ns3/wifi-module.h"
#include <algorithm>
#include <vector>

namespace cosimref {
using namespace ns3;

double g_t0 = 0.0, g_t1 = 0.0;  // the counting window, s
uint64_t g_rx = 0;
std::vector<double> g_tx;  // start of every transmission in the window, s
std::vector<uint64_t> g_tx_by;  // transmissions in the window per station

void OnTx(uint32_t node, Ptr<const Packet>, double) {
    double t = Simulator::Now().GetSeconds();
    if (t >= g_t0 && t < g_t1) { g_tx.push_back(t); g_tx_by[node]++; }
}

void OnRx(Ptr<const Packet>) {
    double t = Simulator::Now().GetSeconds();
    if (t >= g_t0 && t < g_t1) g_rx++;
}

void Beacon(Ptr<NetDevice> dev, uint32_t size, Time period) {
    dev->Send(Create<Packet>(size), dev->GetBroadcast(), 0x88B5);
    Simulator::Schedule(period, &Beacon, dev, size, period);
}

void StartBeacons(Ptr<NetDevice> dev, uint32_t size, double period_s, double offset_s) {
    Simulator::Schedule(Seconds(offset_s), &Beacon, dev, size, Seconds(period_s));
}

void Hook(Ptr<NetDevice> dev, uint32_t node) {
    Ptr<WifiNetDevice> w = DynamicCast<WifiNetDevice>(dev);
    if (g_tx_by.size() <= node) g_tx_by.resize(node + 1, 0);
    w->GetPhy()->TraceConnectWithoutContext("PhyTxBegin", MakeBoundCallback(&OnTx, node));
    w->GetMac()->TraceConnectWithoutContext("MacRx", MakeCallback(&OnRx));
}

// duration of the frames on the air, s
double Airtime(Ptr<NetDevice> dev, uint32_t mpdu) {
    Ptr<WifiNetDevice> w = DynamicCast<WifiNetDevice>(dev);
    WifiTxVector v;
    v.SetMode(WifiMode("ErpOfdmRate6Mbps"));
    v.SetPreambleType(WIFI_PREAMBLE_LONG);
    v.SetChannelWidth(20);
    return WifiPhy::CalculateTxDuration(mpdu, v, w->GetPhy()->GetPhyBand()).GetSeconds();
}

// the union of [start, start + airtime) of every transmission in the window, s
double Busy(double airtime) {
    std::sort(g_tx.begin(), g_tx.end());
    double busy = 0.0, lo = -1.0, hi = -1.0;
    for (double t : g_tx) {
        double e = std::min(t + airtime, g_t1);
        if (t > hi) { if (hi > lo) busy += hi - lo; lo = t; hi = e; }
        else if (e > hi) hi = e;
    }
    if (hi > lo) busy += hi - lo;
    return busy;
}

void Reset(double t0, double t1) {
    g_t0 = t0; g_t1 = t1; g_rx = 0; g_tx.clear(); std::fill(g_tx_by.begin(), g_tx_by.end(), 0);
}
uint64_t Tx() { return g_tx.size(); }
uint64_t TxBy(uint32_t node) { return g_tx_by[node]; }
uint64_t Rx() { return g_rx; }
}
"""


#: the paper's initial positions (SPEC 1), m
PAPER = [(0, 0), (25, 25), (50, 0), (25, -25), (25, 0), (150, 0), (225, 0), (188, 63), (188, -63), (188, 0)]
#: where ns-3's defaults stop a preamble being detected: 16.02 dBm - 46.68 dB - 30 log10(d)
#: = -82 dBm (ThresholdPreambleDetectionModel's MinimumRssi), m
DETECT_RANGE_M = 10.0 ** ((16.0206 - 46.6777 + 82.0) / 30.0)


def circle(n: int) -> list[tuple[float, float]]:
    """``n`` positions on the circle of RADIUS_M, m."""
    return [(RADIUS_M * math.cos(2.0 * math.pi * i / n), RADIUS_M * math.sin(2.0 * math.pi * i / n))
            for i in range(n)]


def run(ns, n: int, seconds: float, warmup: float, seed: int, positions: list[tuple[float, float]] | None = None,
        period: float = PERIOD_S) -> dict[str, object]:
    """``n`` stations (``ns``: the bindings' namespace) at ``positions`` (default: the
    circle), each sending every ``period`` s from a uniform offset; the figures of the
    window of ``seconds`` s after ``warmup`` s, the positions and offsets used."""
    import random

    pos = positions if positions is not None else circle(n)
    cr = ns.cppyy.gbl.cosimref
    ns.RngSeedManager.SetSeed(1)
    ns.RngSeedManager.SetRun(seed)
    nodes = ns.NodeContainer()
    nodes.Create(n)
    wifi = ns.WifiHelper()
    wifi.SetStandard(ns.WIFI_STANDARD_80211g)
    wifi.SetRemoteStationManager("ns3::ConstantRateWifiManager",
                                 "DataMode", ns.StringValue("ErpOfdmRate6Mbps"),
                                 "ControlMode", ns.StringValue("ErpOfdmRate6Mbps"),
                                 "NonUnicastMode", ns.StringValue("ErpOfdmRate6Mbps"))
    phy = ns.YansWifiPhyHelper()
    phy.SetChannel(ns.YansWifiChannelHelper.Default().Create())
    mac = ns.WifiMacHelper()
    mac.SetType("ns3::AdhocWifiMac", "QosSupported", ns.BooleanValue(False))
    devices = wifi.Install(phy, mac, nodes)
    wifi.AssignStreams(devices, 0)
    mobility = ns.MobilityHelper()
    alloc = ns.ListPositionAllocator()
    for x, y in pos:
        alloc.Add(ns.Vector(float(x), float(y), 0.0))
    mobility.SetPositionAllocator(alloc)
    mobility.SetMobilityModel("ns3::ConstantPositionMobilityModel")
    mobility.Install(nodes)
    rng = random.Random(seed)
    offsets = [rng.uniform(0.0, period) for _ in range(n)]
    for i in range(n):
        dev = devices.Get(i)
        cr.Hook(dev, i)
        cr.StartBeacons(dev, PAYLOAD, period, offsets[i])
    airtime = float(cr.Airtime(devices.Get(0), PAYLOAD + 36))
    cr.Reset(warmup, warmup + seconds)
    ns.Simulator.Stop(ns.Seconds(warmup + seconds))
    wall = time.perf_counter()
    ns.Simulator.Run()
    wall = time.perf_counter() - wall
    tx, rx = int(cr.Tx()), int(cr.Rx())
    tx_by = [int(cr.TxBy(i)) for i in range(n)]
    busy = float(cr.Busy(airtime))
    ns.Simulator.Destroy()
    # pairs that can be received: every other station within DETECT_RANGE_M of the sender
    near = [sum(1 for j in range(n) if j != i and math.dist(pos[i], pos[j]) <= DETECT_RANGE_M) for i in range(n)]
    pairs = sum(t * k for t, k in zip(tx_by, near, strict=True))
    return {"n": n, "transmissions": tx, "receptions": rx, "frames_per_s": rx / (n - 1) / seconds,
            "pairs_lost": 1.0 - rx / ((n - 1) * tx) if tx else math.nan, "busy": busy / seconds,
            "pdr_in_range": rx / pairs if pairs else math.nan, "period_s": period,
            "positions": [list(map(float, p)) for p in pos], "offsets_s": offsets,
            "airtime_s": airtime, "wall_s": wall}


def write_json(path: Path, doc: object) -> None:
    """Write ``doc`` to ``path`` atomically (a temporary file renamed over it)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[2, 5, 10, 20])
    ap.add_argument("--paper-hz", type=float, nargs="*", default=[100.0, 250.0, 500.0, 1000.0],
                    help="also the paper's ten agents (SPEC 1, frozen) at these beacon rates, Hz")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--warmup", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, default=HERE / "ns3_reference.json")
    a = ap.parse_args(argv)
    if any(k < 2 for k in a.n):
        print(f"--n: every n must be >= 2, got {a.n}", file=sys.stderr)
        return 2
    if any(not h > 0 for h in a.paper_hz):
        print(f"--paper-hz: every rate must be > 0 Hz, got {a.paper_hz}", file=sys.stderr)
        return 2
    if not a.seconds > 0 or not a.warmup >= 0:
        print(f"--seconds must be > 0 and --warmup >= 0, got {a.seconds}, {a.warmup}", file=sys.stderr)
        return 2
    try:
        from ns import ns  # the PyPI ns3 wheel
    except ImportError:
        print("ns3_reference: no ns-3 here: run it with the python of a venv with `pip install ns3`",
              file=sys.stderr)
        return 2
    ns.cppyy.cppdef(_CPP)
    rows = []
    for n in a.n:
        r = run(ns, n, a.seconds, a.warmup, a.seed)
        rows.append(r)
        print(f"n = {n:2d}: {r['frames_per_s']:7.1f} frames/s, pairs lost {r['pairs_lost']:.3f}, busy "
              f"{r['busy']:.3f}, {r['transmissions']} transmissions ({r['wall_s']:.1f} s)", flush=True)
    paper = []
    for hz in a.paper_hz:
        r = run(ns, len(PAPER), a.seconds, a.warmup, a.seed, positions=PAPER, period=1.0 / hz)
        r["hz"] = hz
        paper.append(r)
        print(f"paper {hz:6.0f} Hz: {r['frames_per_s']:7.1f} frames/s, PDR within {DETECT_RANGE_M:.1f} m "
              f"{r['pdr_in_range']:.3f}, busy {r['busy']:.3f} ({r['wall_s']:.1f} s)", flush=True)
    doc = {"ns3": str(ns.Version.LongVersion()) if hasattr(ns, "Version") else "3.44 (PyPI ns3)",
           "seconds": a.seconds, "warmup": a.warmup, "seed": a.seed, "period_s": PERIOD_S,
           "radius_m": RADIUS_M, "payload_bytes": PAYLOAD, "detect_range_m": DETECT_RANGE_M, "rows": rows,
           "paper": paper}
    write_json(a.out, doc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
