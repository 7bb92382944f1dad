"""ns-3 as the radio: ``radio.backend = "ns3"`` (cosim/docs/radio.md, "ns-3 as the radio").

This module imports nothing of ns-3: it holds the backend's parameters
(:class:`Ns3Params`) and tells whether the PyPI ``ns3`` wheel is installed
(:func:`available`), so that a configuration can be refused before the run. The
backend itself (:class:`cosim.net.ns3.backend.Ns3Medium`) imports the wheel when
a run is built.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass, field

from radios.propagation import Propagation

#: how to get the wheel
EXTRA = 'pip install -e ".[ns3]"'
#: the ns-3 release the backend is written against (the PyPI wheel, cppyy bindings)
NS3_VERSION = "3.44"


@dataclass(frozen=True)
class Ns3Params:
    """What the ns-3 backend builds: 802.11g ad hoc (``AdhocWifiMac``, non-QoS DCF),
    ERP-OFDM 6 Mbit/s for every frame, the YANS PHY and channel, log-distance path loss
    and constant-speed propagation delay. The defaults are ns-3's own
    (``YansWifiChannelHelper::Default``, ``YansWifiPhy``). The propagation is the emulated
    radio's SINR model's (:class:`radios.propagation.Propagation`, the keys
    ``radio.propagation.*``), so that one configuration drives both radios; ns-3's
    802.11g channel is 20 MHz wide."""

    propagation: Propagation = field(default_factory=Propagation)  #: path loss, transmit power and noise figure
    rate: str = "ErpOfdmRate6Mbps"  #: the WifiMode of data, control and broadcast frames
    payload_bytes: int = 88  #: a beacon's size handed to ``WifiNetDevice::Send``, bytes (LLC/SNAP added)
    queue_max_delay_s: float = 0.5  #: ns-3's ``WifiMacQueue`` MaxDelay: an older frame is dropped, s

    def loss_db(self, distance_m: float) -> float:
        """Path loss at ``distance_m`` (m), dB."""
        return self.propagation.tx_power_dbm - self.propagation.rx_power_dbm(distance_m)


def available() -> bool:
    """Whether the PyPI ``ns3`` wheel is installed (without importing it: that takes seconds)."""
    return importlib.util.find_spec("ns") is not None and importlib.util.find_spec("cppyy") is not None
