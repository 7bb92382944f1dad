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
        return self.preamble + self.symbol * math.ceil(bits / self.bits_per_symbol)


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

PHYS: dict[str, Phy] = {p.name: p for p in (DOT11G, DOT154)}


def phy(name: str) -> Phy:
    """A PHY preset by name (``802.11g``, ``802.15.4``)."""
    try:
        return PHYS[name]
    except KeyError:
        raise ValueError(f"unknown phy {name!r}; known: {sorted(PHYS)}") from None
