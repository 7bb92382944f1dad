"""The ns-3 backend: a :class:`cosim.net.medium.Medium` whose beacons go through ns-3.

Lock step with the kernel's ticks. The transport calls :meth:`Ns3Medium.deliver` at the
start of every tick ``s + 1`` with the beacons sent at tick ``s``: the agents' true
positions at ``s`` go into ns-3 in one C++ call, each beacon is sent as a raw broadcast
(``WifiNetDevice::Send``) at ``s * dt`` plus its keyed send jitter
(``radio.mac.send_jitter_us``), ns-3 runs to ``(s + 1) * dt`` (``Simulator::Stop`` then
``Simulator::Run``), and the frames received in that step come out of a buffer kept in
C++, with their reception times and RSSI. They are the rows of the beacons as received,
visible at tick ``s + 1`` (every reception of the step is at or before its end), in
(sender, seq, receiver) order, with the SNR (RSSI minus ns-3's noise power, dB) in the
SNR column when the medium measures it, and through the same receiver checks as the
emulated radio's: the transport files them in the same ring, for the same inboxes and
estimators. A frame still queued or on the air at the end of a step comes out in a later
one.

The beacon's identity travels in its payload (the send tick and its index among that
tick's beacons, the first 8 bytes), so a reception is matched to its row without a table
in C++. Python callbacks are not used (``Simulator::Schedule`` with a Python function
and ``MakeCallback`` of one do not work through cppyy): the sends, the receive callback
and the buffers are C++ defined with ``cppyy.cppdef``.

One ns-3 simulation per process: a medium builds its own at its first step, which ends
the previous one (``Simulator::Destroy``); a medium whose simulation was ended so refuses
to step on.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.model.beacon import ORIGIN, RX_WIDTH, SNR, Col, rx_width
from cosim.net.medium import Defence, Medium
from cosim.net.ns3 import Ns3Params
from radios import Radio, SnrReport
from radios.kernels import send_jitter_ns

#: what a pair no ns-3 receiver got is counted as (``packets.lost_by_cause``)
NOT_RECEIVED = "ns3_not_received"
_IDX_BITS = 20  #: a beacon's tag: send tick << _IDX_BITS | its index among that tick's beacons

_CPP = r"""
#include "ns3/core-module.h"
#include "ns3/network-module.h"
#include "ns3/wifi-module.h"
#include "ns3/mobility-module.h"
#include "ns3/propagation-module.h"
#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

namespace cosimns3 {
using namespace ns3;

std::vector<Ptr<NetDevice>> g_dev;
std::vector<Ptr<ConstantPositionMobilityModel>> g_mob;
std::vector<double> g_signal, g_noise;  // of the frame a node's PHY decoded last, dBm
std::vector<int64_t> g_rx_node, g_rx_tag;
std::vector<double> g_rx_t, g_rx_signal, g_rx_noise;
uint32_t g_size = 88;
// transmissions since ResetAir: how many, and the union of their time on the air (ns-3 starts
// them in time order, so the union grows as they start: busy so far plus the current [lo, hi))
uint64_t g_tx = 0;
std::vector<uint64_t> g_tx_by;  // per node
double g_air = 0.0, g_busy = 0.0, g_lo = 0.0, g_hi = 0.0;  // s

void OnTx(uint32_t node, Ptr<const Packet>, double) {
    double t = Simulator::Now().GetSeconds(), e = t + g_air;
    g_tx++;
    g_tx_by[node]++;
    if (t > g_hi) { g_busy += g_hi - g_lo; g_lo = t; g_hi = e; }
    else if (e > g_hi) g_hi = e;
}

void ResetAir() { g_tx = 0; std::fill(g_tx_by.begin(), g_tx_by.end(), 0); g_busy = 0.0; g_lo = g_hi = Simulator::Now().GetSeconds(); }
uint64_t TxCount() { return g_tx; }
uint64_t TxBy(uint32_t node) { return g_tx_by[node]; }
// time some frame was on the air since ResetAir, up to now, s
double BusyTime() { return g_busy + std::min(g_hi, Simulator::Now().GetSeconds()) - g_lo; }
double Airtime() { return g_air; }

void OnSniff(uint32_t node, Ptr<const Packet>, uint16_t, WifiTxVector, MpduInfo, SignalNoiseDbm sn, uint16_t) {
    g_signal[node] = sn.signal;
    g_noise[node] = sn.noise;
}

bool OnRx(uint32_t node, Ptr<NetDevice>, Ptr<const Packet> p, uint16_t, const Address&) {
    int64_t tag = -1;
    if (p->GetSize() >= sizeof(tag)) p->CopyData(reinterpret_cast<uint8_t*>(&tag), sizeof(tag));
    g_rx_node.push_back(node);
    g_rx_tag.push_back(tag);
    g_rx_t.push_back(Simulator::Now().GetSeconds());
    g_rx_signal.push_back(g_signal[node]);
    g_rx_noise.push_back(g_noise[node]);
    return true;
}

void DoSend(uint32_t node, int64_t tag) {
    std::vector<uint8_t> buf(std::max<size_t>(g_size, sizeof(tag)), 0);
    std::memcpy(buf.data(), &tag, sizeof(tag));
    Ptr<NetDevice> d = g_dev[node];
    d->Send(Create<Packet>(buf.data(), g_size), d->GetBroadcast(), 0x88B5);
}

void Build(uint32_t n, uint64_t run, double exponent, double ref_loss, double ref_dist, double tx_dbm,
           double nf_db, const char* rate, uint32_t size, double max_delay_s) {
    Simulator::Destroy();
    g_dev.clear(); g_mob.clear();
    g_signal.assign(n, NAN); g_noise.assign(n, NAN);
    g_rx_node.clear(); g_rx_tag.clear(); g_rx_t.clear(); g_rx_signal.clear(); g_rx_noise.clear();
    g_size = size;
    g_tx_by.assign(n, 0);
    RngSeedManager::SetSeed(1);
    RngSeedManager::SetRun(run);
    Config::SetDefault("ns3::WifiMacQueue::MaxDelay", TimeValue(Seconds(max_delay_s)));
    NodeContainer nodes;
    nodes.Create(n);
    WifiHelper wifi;
    wifi.SetStandard(WIFI_STANDARD_80211g);
    wifi.SetRemoteStationManager("ns3::ConstantRateWifiManager", "DataMode", StringValue(rate),
                                 "ControlMode", StringValue(rate), "NonUnicastMode", StringValue(rate));
    YansWifiChannelHelper ch;
    ch.SetPropagationDelay("ns3::ConstantSpeedPropagationDelayModel");
    ch.AddPropagationLoss("ns3::LogDistancePropagationLossModel", "Exponent", DoubleValue(exponent),
                          "ReferenceDistance", DoubleValue(ref_dist), "ReferenceLoss", DoubleValue(ref_loss));
    YansWifiPhyHelper phy;
    phy.SetChannel(ch.Create());
    phy.Set("TxPowerStart", DoubleValue(tx_dbm));
    phy.Set("TxPowerEnd", DoubleValue(tx_dbm));
    phy.Set("RxNoiseFigure", DoubleValue(nf_db));
    WifiMacHelper mac;
    mac.SetType("ns3::AdhocWifiMac", "QosSupported", BooleanValue(false));
    NetDeviceContainer devices = wifi.Install(phy, mac, nodes);
    wifi.AssignStreams(devices, 0);
    MobilityHelper mobility;
    mobility.SetMobilityModel("ns3::ConstantPositionMobilityModel");
    mobility.Install(nodes);
    WifiTxVector v;
    v.SetMode(WifiMode(rate));
    v.SetPreambleType(WIFI_PREAMBLE_LONG);
    v.SetChannelWidth(20);
    Ptr<WifiNetDevice> w0 = DynamicCast<WifiNetDevice>(devices.Get(0));
    g_air = WifiPhy::CalculateTxDuration(size + 36, v, w0->GetPhy()->GetPhyBand()).GetSeconds();  // + LLC, MAC, FCS
    ResetAir();
    for (uint32_t i = 0; i < n; ++i) {
        Ptr<WifiNetDevice> w = DynamicCast<WifiNetDevice>(devices.Get(i));
        w->GetPhy()->TraceConnectWithoutContext("PhyTxBegin", MakeBoundCallback(&OnTx, i));
        g_dev.push_back(w);
        g_mob.push_back(nodes.Get(i)->GetObject<ConstantPositionMobilityModel>());
        w->GetPhy()->TraceConnectWithoutContext("MonitorSnifferRx", MakeBoundCallback(&OnSniff, i));
        w->SetReceiveCallback(MakeBoundCallback(&OnRx, i));
    }
}

// positions of nodes 0..n-1, xyz (n, 3), m
void Place(uint32_t n, const double* xyz) {
    for (uint32_t i = 0; i < n; ++i) g_mob[i]->SetPosition(Vector(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]));
}

// m beacons: node[k] sends tag[k] at at_ns[k] (>= now), ns
void Send(uint32_t m, const int64_t* node, const int64_t* tag, const int64_t* at_ns) {
    int64_t now = Simulator::Now().GetNanoSeconds();
    for (uint32_t k = 0; k < m; ++k)
        Simulator::Schedule(NanoSeconds(std::max<int64_t>(at_ns[k] - now, 0)), &DoSend,
                            static_cast<uint32_t>(node[k]), tag[k]);
}

// run to t_ns; returns how many receptions are buffered
int64_t RunUntil(int64_t t_ns) {
    Simulator::Stop(NanoSeconds(t_ns) - Simulator::Now());
    Simulator::Run();
    return static_cast<int64_t>(g_rx_node.size());
}

int64_t Now() { return Simulator::Now().GetNanoSeconds(); }

// the buffered receptions into arrays of at least RunUntil's count; emptied
void Drain(int64_t* node, int64_t* tag, double* t, double* signal, double* noise) {
    size_t q = g_rx_node.size();
    std::copy(g_rx_node.begin(), g_rx_node.end(), node);
    std::copy(g_rx_tag.begin(), g_rx_tag.end(), tag);
    std::copy(g_rx_t.begin(), g_rx_t.end(), t);
    std::copy(g_rx_signal.begin(), g_rx_signal.end(), signal);
    std::copy(g_rx_noise.begin(), g_rx_noise.end(), noise);
    (void)q;
    g_rx_node.clear(); g_rx_tag.clear(); g_rx_t.clear(); g_rx_signal.clear(); g_rx_noise.clear();
}

void End() { Simulator::Destroy(); g_dev.clear(); g_mob.clear(); }
}
"""

_LIB: Any = None
_OWNER: Ns3Medium | None = None  #: the medium whose simulation ns-3 holds (one per process)


def _lib() -> Any:
    """The C++ helpers (``cppyy.gbl.cosimns3``), compiled once per process (the wheel's
    import takes seconds)."""
    global _LIB
    if _LIB is None:
        import cppyy
        from ns import ns  # noqa: F401  (the PyPI ns3 wheel: loads the ns-3 libraries and headers)

        cppyy.cppdef(_CPP)
        _LIB = cppyy.gbl.cosimns3
    return _LIB


class Ns3Medium(Medium):
    """The medium of ``radio.backend = "ns3"``: ns-3 decides every (beacon, receiver) pair.

    ``radio``: the run's emulated radio, used only for its seed, team size and cutoff (its
    draws are not made); ``params``: what ns-3 builds; ``jitter_s``: the largest send
    jitter after a beacon's tick (``radio.mac.send_jitter_us``), s; ``snr``: how receivers
    report the SNR (None: not measured, the column is NaN)."""

    lock_step = True  #: the transport calls :meth:`deliver` at every tick, with beacons or not

    def __init__(self, radio: Radio, dt: float, params: Ns3Params | None = None, jitter_s: float = 0.0,
                 defence: Defence | None = None, snr: SnrReport | None = None) -> None:
        self.ns3 = params or Ns3Params()
        super().__init__(radio, dt, defence or Defence(max_delay=self.ns3.queue_max_delay_s), snr=snr)
        self.counters.lost[NOT_RECEIVED] = 0
        self._dt_ns = round(dt * 1e9)
        self._jitter_ns = round(jitter_s * 1e9)
        self._sent: dict[int, npt.NDArray[np.float64]] = {}  #: send tick -> its beacons' rows
        self._keep = math.ceil(self.ns3.queue_max_delay_s / dt) + 2  #: ticks a row is kept for, ticks
        self._n = radio.n_agents
        self.frames = 0  #: beacons handed to ns-3
        self.receptions = 0  #: frames ns-3's receivers passed up
        self._ns: Any = None  #: the C++ helpers once this medium's ns-3 simulation is built
        self._xyz = np.zeros((self._n, 3))

    def _build(self) -> Any:
        """Build this medium's ns-3 simulation (at its first step, so that a medium made and not
        run, as the kernel's warm-up makes, takes nothing from another); the C++ helpers."""
        global _OWNER
        p = self.ns3
        ns = _lib()
        g = p.propagation
        ns.Build(self._n, int(self.radio.seed), g.exponent, g.ref_loss_db, g.ref_distance_m,
                 g.tx_power_dbm, g.noise_figure_db, p.rate, p.payload_bytes, p.queue_max_delay_s)
        _OWNER = self
        self._ns = ns
        return ns

    def deliver(self, rows: npt.NDArray[np.float64], candidates: npt.NDArray[np.int64],
                positions: npt.NDArray[np.float64], at: npt.NDArray[np.int64] | None = None,
                span: tuple[int, int] | None = None
                ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """One lock step (see the module): ``rows`` sent at tick ``span[0]`` by agents at
        ``positions`` (of ``candidates``, (k, 2) or (k, 3), m), ns-3 run to ``span[1] * dt``;
        (receiver, visible tick, row as received) of every frame received in the step."""
        if span is None:
            raise ValueError("the ns-3 medium needs the span of ticks it is called for")
        start, end = span
        if candidates.size != self._n:
            raise ValueError("the ns-3 backend hosts the whole team in one process")
        ns = self._ns if self._ns is not None else self._build()
        if _OWNER is not self:
            raise RuntimeError("another ns-3 medium was built in this process during this one's run: one ns-3 "
                               "simulation per process")
        self._xyz[:, :positions.shape[-1]] = positions.reshape(self._n, -1)
        ns.Place(self._n, self._xyz)
        if rows.shape[0]:
            self._send(ns, rows, start)
        q = int(ns.RunUntil(end * self._dt_ns))
        rec, ticks, prow = self._received(ns, q, end)
        for old in [k for k in self._sent if k < end - self._keep]:
            del self._sent[old]
        return rec, ticks, prow

    def _send(self, ns: Any, rows: npt.NDArray[np.float64], start: int) -> None:
        """Hand ns-3 the beacons ``rows`` of tick ``start``, each at the tick plus its send
        jitter, from the agent that really sent it; count their pairs as not received until
        they are."""
        m = rows.shape[0]
        if m >= 1 << _IDX_BITS:
            raise ValueError(f"{m} beacons in one tick: the ns-3 backend takes fewer than {1 << _IDX_BITS}")
        sender = rows[:, ORIGIN].astype(np.int64)
        tag = (np.int64(start) << _IDX_BITS) | np.arange(m, dtype=np.int64)
        self._sent[start] = rows.copy()
        ns.Send(m, sender, tag, self.send_times_ns(rows, sender, start))
        self.frames += m
        pairs = m * (self._n - 1)
        self.counters.sent += pairs
        self.counters.lost[NOT_RECEIVED] += pairs

    def send_times_ns(self, rows: npt.NDArray[np.float64], sender: npt.NDArray[np.int64], start: int
                      ) -> npt.NDArray[np.int64]:
        """When ns-3 is handed each of ``rows`` (sent at tick ``start`` by ``sender``), ns: at the
        tick plus its keyed send jitter (:func:`radios.kernels.send_jitter_ns`, as the emulated MAC's)."""
        at_ns = np.full(rows.shape[0], start * self._dt_ns, dtype=np.int64)
        if self._jitter_ns:
            seed = int(self.radio.seed)
            at_ns += np.array([send_jitter_ns(seed, s, q, self._jitter_ns) for s, q in
                               zip(sender.tolist(), rows[:, Col.SEQ].astype(np.int64).tolist(), strict=True)],
                              dtype=np.int64)
        return at_ns

    def _received(self, ns: Any, q: int, end: int
                  ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """The ``q`` receptions ns-3 buffered in the step to tick ``end``: (receiver, visible
        tick ``end``, row as received), in (sender, seq, receiver) order, through the
        receivers' checks."""
        if q == 0:
            self.last_times = np.zeros(0)
            z = self._zeros(0)
            return z, z, np.empty((0, RX_WIDTH))
        rec, tag = np.empty(q, dtype=np.int64), np.empty(q, dtype=np.int64)
        t, signal, noise = np.empty(q), np.empty(q), np.empty(q)
        ns.Drain(rec, tag, t, signal, noise)
        self.last_times = t  #: reception times of the last step, s
        self.receptions += q
        self.counters.lost[NOT_RECEIVED] -= q
        tick, idx = tag >> _IDX_BITS, tag & ((1 << _IDX_BITS) - 1)
        prow = np.empty((q, rx_width(self._sent[int(tick[0])].shape[1])))
        for k in np.unique(tick).tolist():
            sel = tick == k
            sent = self._sent[k]
            prow[sel, :sent.shape[1]] = sent[idx[sel]]
        prow[:, SNR] = np.nan if self.snr is None else self.snr.quantise(signal - noise)
        order = np.lexsort((rec, prow[:, Col.SEQ], prow[:, Col.SENDER]))
        rec, prow = rec[order], prow[order]
        ticks = np.full(q, end, dtype=np.int64)
        ok = self._check(rec, ticks, prow)
        if ok is not None:
            rec, ticks, prow = rec[ok], ticks[ok], prow[ok]
        return rec, ticks, prow

    def air(self) -> tuple[int, float]:
        """Since the last :meth:`reset_air` (or the start): the transmissions ns-3 started and
        the time some frame was on the air (the union of their airtimes), s."""
        ns = self._ns if self._ns is not None else self._build()
        return int(ns.TxCount()), float(ns.BusyTime())

    def transmissions_by_agent(self) -> list[int]:
        """The transmissions each agent started since the last :meth:`reset_air`."""
        ns = self._ns if self._ns is not None else self._build()
        return [int(ns.TxBy(i)) for i in range(self._n)]

    def airtime_s(self) -> float:
        """A beacon's time on the air (``radio.mac.payload_bytes`` + LLC/SNAP, MAC header, FCS), s."""
        return float((self._ns if self._ns is not None else self._build()).Airtime())

    def reset_air(self) -> None:
        """Start counting :meth:`air` afresh, from now."""
        (self._ns if self._ns is not None else self._build()).ResetAir()

    def lookahead_ticks(self) -> int:
        """One tick: ns-3 runs in lock step with the kernel."""
        return 1

    def summary(self) -> dict[str, Any] | None:
        """The ``medium`` section: what ns-3 was handed and passed up, the pairs it decided
        and those no receiver got (``outage_faced`` is their share)."""
        tx, busy = self.air() if self._ns is not None else (0, 0.0)
        return {"mac": "ns3", "shadowing_db": 0.0, "ns3_frames": self.frames, "ns3_receptions": self.receptions,
                "ns3_transmissions": tx, "ns3_busy_s": busy,
                "pairs_decided": self.counters.sent, "pairs_outage": self.counters.lost[NOT_RECEIVED]}

    def close(self) -> None:
        """End this medium's ns-3 simulation (``Simulator::Destroy``), if ns-3 still holds it."""
        global _OWNER
        if _OWNER is self:
            self._ns.End()
            _OWNER = None
