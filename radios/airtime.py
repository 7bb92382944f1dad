"""Airtime of a frame (s) from its size on the wire and the PHY: presets for 802.11g
OFDM and 802.15.4 O-QPSK.

A frame of ``payload`` bytes is sent as ``payload + mac_overhead`` bytes (the MAC
header, any encapsulation, the frame check sequence) behind a preamble and PHY
header of fixed duration; the PHY adds ``service_bits + tail_bits`` and pads to a
whole number of symbols of ``bits_per_symbol`` bits::

    airtime = preamble + symbol * ceil((service_bits + 8 (payload + mac_overhead) + tail_bits)
                                       / bits_per_symbol)

For 802.11 OFDM this is TXTIME of IEEE Std 802.11-2016, 17.4.3 (Clause 17, OFDM
PHY), with T_PREAMBLE + T_SIGNAL = 20 us, T_SYM = 4 us and N_DBPS = 24 at 6 Mbit/s
(Table 17-4). For 802.15.4 (IEEE Std 802.15.4-2006, 6.3 and 6.5: 2450 MHz O-QPSK,
62.5 ksymbol/s of 4 bits) the synchronisation header (4-byte preamble, 1-byte SFD)
and the 1-byte PHR take 6 bytes, 192 us.

The 88-byte beacon record costs 192 us of airtime on 802.11g at 6 Mbit/s (plus
DIFS and on average 7.5 backoff slots: ~0.29 ms per beacon), and 3.36 ms on
802.15.4 (one beacon per 10 ms WirelessHART slot).

The presets with ns-3's timings for its standards (:data:`ERP_LONG_SLOT`,
:data:`ERP_SHORT_SLOT`, :data:`OFDM_10MHZ`) add the ERP signal extension (6 us of idle
medium after every 2.4 GHz OFDM frame, counted in its airtime as ns-3 does: 198 us) and
the EstimatedAckTxTime of EIFS; they are the PHYs of :data:`radios.mac_params.PROFILES`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from radios import _validate as v

#: size of the beacon record on the wire (bytes): see the README's wire format
BEACON_BYTES = 88


@dataclass(frozen=True)
class Phy:
    """PHY and MAC timing of one radio. Durations in s, rates in bit/s, sizes in bytes."""

    name: str
    rate: float  #: PHY rate of the frame body, bit/s
    preamble: float  #: preamble and PHY header, s
    symbol: float  #: symbol duration, s (the body is padded to whole symbols)
    service_bits: int  #: bits the PHY adds before the body (802.11 OFDM: SERVICE, 16)
    tail_bits: int  #: bits the PHY adds after the body (802.11 OFDM: tail, 6)
    mac_overhead: int  #: bytes the MAC adds to the payload (header, encapsulation, FCS)
    max_frame: int  #: largest MAC frame (payload + mac_overhead), bytes
    slot: float  #: backoff slot, s
    sifs: float  #: short interframe space, s
    cw_min: int  #: smallest contention window: backoff uniform over 0..cw_min slots
    #: idle time after every OFDM frame in the 2.4 GHz band (ERP: 6 us), s, part of its airtime
    signal_extension: float = 0.0
    #: EstimatedAckTxTime of EIFS (IEEE Std 802.11-2016, Table 10-5), s; 0: the MAC has no EIFS
    ack_time: float = 0.0

    def __post_init__(self) -> None:
        v.positive("phy.rate", self.rate)
        v.non_negative("phy.preamble", self.preamble)
        v.positive("phy.symbol", self.symbol)
        _count("phy.service_bits", self.service_bits, 0)
        _count("phy.tail_bits", self.tail_bits, 0)
        _count("phy.mac_overhead", self.mac_overhead, 0)
        _count("phy.max_frame", self.max_frame, 1)
        v.positive("phy.slot", self.slot)
        v.non_negative("phy.sifs", self.sifs)
        _count("phy.cw_min", self.cw_min, 1)
        v.non_negative("phy.signal_extension", self.signal_extension)
        v.non_negative("phy.ack_time", self.ack_time)
        bits = self.rate * self.symbol
        if abs(bits - round(bits)) > 1e-6 * max(1.0, bits) or round(bits) < 1:
            raise ValueError(
                f"phy.rate * phy.symbol must be a whole number of bits per symbol, got "
                f"{self.rate!r} * {self.symbol!r} = {bits!r}"
            )

    @property
    def bits_per_symbol(self) -> int:
        """Data bits per symbol (802.11g at 6 Mbit/s: N_DBPS = 24; 802.15.4: 4)."""
        return round(self.rate * self.symbol)

    @property
    def difs(self) -> float:
        """DIFS = SIFS + 2 slots, s (IEEE Std 802.11-2016, 10.3.2.3.5)."""
        return self.sifs + 2.0 * self.slot

    @property
    def eifs(self) -> float:
        """EIFS = SIFS + EstimatedAckTxTime + DIFS, s (IEEE Std 802.11-2016, 10.3.2.3.7;
        ns-3: ``ChannelAccessManager::GetEifsNoDifs`` + DIFS)."""
        return self.sifs + self.ack_time + self.difs

    def airtime(self, payload: int = BEACON_BYTES) -> float:
        """Duration on the air of a frame carrying ``payload`` bytes, s."""
        _count("payload_bytes", payload, 0)
        size = payload + self.mac_overhead
        if size > self.max_frame:
            raise ValueError(
                f"payload_bytes {payload!r} + MAC overhead {self.mac_overhead} exceeds the "
                f"{self.name} frame limit of {self.max_frame} bytes"
            )
        bits = self.service_bits + 8 * size + self.tail_bits
        body = self.preamble + self.symbol * math.ceil(bits / self.bits_per_symbol)
        return body + self.signal_extension if self.signal_extension else body


def _count(name: str, value: object, least: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if value < least:
        raise ValueError(f"{name} must be >= {least}, got {value!r}")
    return value


#: 802.11g ERP-OFDM at the 6 Mbit/s broadcast rate (IEEE Std 802.11-2016, Table 17-21
#: and Clause 18): slot 9 us (short slot), SIFS 16 us (ERP: 10 us plus the 6 us signal
#: extension after every OFDM frame), CWmin 15, preamble 16 us + SIGNAL 4 us, OFDM
#: symbols of 4 us with the 16 SERVICE bits and 6 tail bits. MAC overhead: a 24-byte
#: data header, the 8-byte LLC/SNAP encapsulation and the 4-byte FCS (36 bytes);
#: largest PSDU 4095 bytes.
DOT11G = Phy(
    name="802.11g", rate=6e6, preamble=20e-6, symbol=4e-6, service_bits=16, tail_bits=6,
    mac_overhead=36, max_frame=4095, slot=9e-6, sifs=16e-6, cw_min=15,
)

#: 802.15.4 2450 MHz O-QPSK at 250 kbit/s (IEEE Std 802.15.4-2006, 6.3, 6.4.1, 6.5, 7.4):
#: symbols of 16 us carrying 4 bits; SHR (4-byte preamble, 1-byte SFD) and PHR (1 byte)
#: = 192 us; aMaxPHYPacketSize 127 bytes; MAC overhead: frame control 2, sequence 1,
#: PAN id 2, short destination and source addresses 2 + 2, FCS 2 (11 bytes). For its
#: CSMA: backoff slot aUnitBackoffPeriod = 20 symbols (320 us), SIFS macSIFSPeriod = 12
#: symbols (192 us), CWmin 2**macMinBE - 1 = 7.
DOT154 = Phy(
    name="802.15.4", rate=250e3, preamble=192e-6, symbol=16e-6, service_bits=0, tail_bits=0,
    mac_overhead=11, max_frame=127, slot=320e-6, sifs=192e-6, cw_min=7,
)

#: The timings ns-3 (3.44) gives its standards, the PHYs of the MAC profiles of
#: :data:`radios.mac_params.PROFILES` (ns-3's src/wifi/model/wifi-phy.cc,
#: ``WifiPhy::Configure80211b/g/p``; non-ht/ofdm-phy.cc, ``OfdmPhy::GetSignalExtension``).
#: 802.11g ERP-OFDM, 6 Mbit/s, as ns-3 configures it (``Configure80211g`` calls
#: ``Configure80211b``): the long slot of 20 us (IEEE Std 802.11-2016, Table 18-5: the slot
#: of a BSS that may hold 802.11b stations, and of every ad hoc network in ns-3), SIFS 10
#: us, the 6 us signal extension after every frame (an 88-byte beacon: 192 + 6 = 198 us),
#: EstimatedAckTxTime 304 us (a DSSS ACK at 1 Mbit/s); CWmin 15.
ERP_LONG_SLOT = Phy(
    name="802.11g-long-slot", rate=6e6, preamble=20e-6, symbol=4e-6, service_bits=16, tail_bits=6,
    mac_overhead=36, max_frame=4095, slot=20e-6, sifs=10e-6, cw_min=15, signal_extension=6e-6, ack_time=304e-6,
)
#: The same with the short slot of 9 us (an ERP-only BSS with ``ShortSlotTimeSupported``).
ERP_SHORT_SLOT = Phy(
    name="802.11g-short-slot", rate=6e6, preamble=20e-6, symbol=4e-6, service_bits=16, tail_bits=6,
    mac_overhead=36, max_frame=4095, slot=9e-6, sifs=10e-6, cw_min=15, signal_extension=6e-6, ack_time=304e-6,
)
#: 802.11p, OFDM in a 10 MHz channel at 6 Mbit/s (QPSK 1/2, N_DBPS 48): symbols of 8 us,
#: preamble 32 us + SIGNAL 8 us, slot 13 us, SIFS 32 us (Table 17-21), EstimatedAckTxTime
#: 88 us (ns-3's ``Configure80211p``), no signal extension (5.9 GHz); CWmin 15. An 88-byte
#: beacon: 216 us.
OFDM_10MHZ = Phy(
    name="802.11p", rate=6e6, preamble=40e-6, symbol=8e-6, service_bits=16, tail_bits=6,
    mac_overhead=36, max_frame=4095, slot=13e-6, sifs=32e-6, cw_min=15, ack_time=88e-6,
)

PHYS: dict[str, Phy] = {p.name: p for p in (DOT11G, DOT154, ERP_LONG_SLOT, ERP_SHORT_SLOT, OFDM_10MHZ)}


def phy(name: str) -> Phy:
    """A PHY preset by name (``802.11g``, ``802.15.4``, and ns-3's ``802.11g-long-slot``,
    ``802.11g-short-slot``, ``802.11p``)."""
    try:
        return PHYS[name]
    except KeyError:
        raise ValueError(f"unknown phy {name!r}; known: {sorted(PHYS)}") from None
