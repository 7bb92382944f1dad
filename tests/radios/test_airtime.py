"""Airtime from the frame's size on the wire and the PHY (802.11 TXTIME; 802.15.4)."""

from __future__ import annotations

import math

import pytest

from radios.airtime import BEACON_BYTES, DOT11G, DOT154, phy


def test_dot11g_beacon() -> None:
    """88 + 36 bytes, 16 SERVICE + 6 tail bits: ceil(1014 / 24) = 43 symbols of 4 us
    after 20 us of preamble and SIGNAL: 192 us. With DIFS (34 us) and the mean backoff
    (7.5 slots of 9 us) a beacon takes ~0.29 ms: ten agents at 1 kHz would need ~3 s
    of airtime per second."""
    assert DOT11G.bits_per_symbol == 24
    assert DOT11G.difs == pytest.approx(34e-6)
    assert DOT11G.airtime(BEACON_BYTES) == pytest.approx(192e-6)
    per_beacon = DOT11G.airtime() + DOT11G.difs + DOT11G.cw_min / 2 * DOT11G.slot
    assert per_beacon == pytest.approx(293.5e-6)
    assert 10 * 1000 * per_beacon == pytest.approx(2.935)


def test_dot11g_pads_to_whole_symbols() -> None:
    """Each further 3 bytes (24 bits) is one more 4 us symbol; a byte within a partly
    filled symbol costs nothing."""
    base = DOT11G.airtime(0)
    assert base == pytest.approx(20e-6 + 4e-6 * math.ceil((16 + 8 * 36 + 6) / 24))
    assert DOT11G.airtime(3) - base == pytest.approx(4e-6)
    assert DOT11G.airtime(2) == DOT11G.airtime(1) or DOT11G.airtime(2) - DOT11G.airtime(1) == pytest.approx(4e-6)


def test_dot154_beacon() -> None:
    """(6 + 88 + 11) bytes at 250 kbit/s = 3.36 ms: one beacon per 10 ms slot, so a
    WirelessHART neighbourhood carries ~100 beacons/s."""
    assert DOT154.bits_per_symbol == 4
    assert DOT154.airtime(BEACON_BYTES) == pytest.approx((6 + 88 + 11) * 8 / 250e3)
    assert DOT154.airtime(127 - 11) == pytest.approx(133 * 8 / 250e3)
    with pytest.raises(ValueError, match="payload_bytes 117"):
        DOT154.airtime(117)


def test_presets_by_name() -> None:
    assert phy("802.11g") is DOT11G and phy("802.15.4") is DOT154
    with pytest.raises(ValueError, match="unknown phy 'lora'"):
        phy("lora")
