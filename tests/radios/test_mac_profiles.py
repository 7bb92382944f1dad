"""The CSMA profiles named after the standard (issue 28): ns-3's timings, the standard's
backoff freezing, EIFS."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from radios import _mac_kernel as MK
from radios.airtime import DOT11G, ERP_LONG_SLOT, ERP_SHORT_SLOT, OFDM_10MHZ
from radios.mac import Csma, Transmissions, make_mac
from radios.mac_params import PROFILES, profile
from tests.radios import test_mac_csma as C


def test_phy_timings_are_ns3s() -> None:
    """ns-3 3.44: 802.11g = Configure80211b (SIFS 10, slot 20, ACK 304 us) + ERP-OFDM with
    the 6 us signal extension (a 124-byte MPDU: 198 us, as ns-3 measures it in
    ns3_reference.json); 802.11p at 10 MHz: SIFS 32, slot 13, ACK 88 us."""
    assert ERP_LONG_SLOT.airtime(88) == pytest.approx(198e-6, abs=1e-12)
    assert ERP_LONG_SLOT.difs == pytest.approx(50e-6) and ERP_LONG_SLOT.eifs == pytest.approx(364e-6)
    assert ERP_SHORT_SLOT.difs == pytest.approx(28e-6) and ERP_SHORT_SLOT.airtime(88) == pytest.approx(198e-6)
    assert OFDM_10MHZ.airtime(88) == pytest.approx(216e-6) and OFDM_10MHZ.difs == pytest.approx(58e-6)
    assert OFDM_10MHZ.eifs == pytest.approx(178e-6)
    # today's preset is unchanged
    assert DOT11G.airtime(88) == 20e-6 + 4e-6 * 43 and DOT11G.difs == pytest.approx(34e-6)


def test_the_bianchi_profile_is_todays_model_and_the_others_turn_the_options_on() -> None:
    assert PROFILES["bianchi"] == Csma()
    for name in ("802.11g-adhoc", "802.11g", "802.11p"):
        assert PROFILES[name].freeze == "standard" and PROFILES[name].eifs and PROFILES[name].idle_access
    assert profile("802.11g-adhoc", queue_len=3).queue_len == 3
    with pytest.raises(ValueError, match="unknown csma profile 'wifi'"):
        profile("wifi")
    with pytest.raises(ValueError, match=r"csma\.freeze"):
        Csma(freeze="never")
    with pytest.raises(ValueError, match=r"csma\.eifs needs a phy with an ack_time"):
        Csma(eifs=True)


def _two_stations(params: Csma, seed: int) -> Transmissions:
    mac = make_mac(params, seed, 2)
    mac.offer([0, 1], [0, 0], [0.0, 0.0], [0.0, 1.0], [0.0, 0.0])
    return mac.advance(0.01)


def _seed_with(pred: object, cw: int, senders: int = 2) -> tuple[int, list[int]]:
    """The first seed whose backoffs of seq 0 of each sender satisfy ``pred``."""
    for seed in range(1000):
        b = [int(MK.backoff(seed, i, 0, cw)) for i in range(senders)]
        if pred(b):  # type: ignore[operator]
            return seed, b
    raise AssertionError("no seed found")


@pytest.mark.parametrize("freeze", ["bianchi", "standard"])
def test_a_frozen_counter_resumes_as_the_freezing_rule_says(freeze: str) -> None:
    """Two stations offered at 0 with backoffs a < b - 1: A sends at DIFS + a slot; B, frozen
    with b - a slots left, sends at A's end + DIFS + (b - a) slot (standard) or one slot
    sooner (Bianchi's virtual slot)."""
    p = profile("802.11g-adhoc", freeze=freeze, sensing_range=math.inf, idle_access=False)
    seed, (a, b) = _seed_with(lambda b: b[0] + 2 <= b[1], p.window)
    tx = _two_stations(p, seed)
    slot, difs, air = p.phy.slot, p.phy.difs, p.airtime
    first = dict(zip(tx.sender.tolist(), tx.start.tolist(), strict=True))
    assert first[0] == pytest.approx(difs + a * slot, abs=1e-9)
    left = b - a - (1 if freeze == "bianchi" else 0)
    assert first[1] == pytest.approx(first[0] + air + difs + left * slot, abs=1e-9)


def _hidden(eifs: bool, seed: int) -> Transmissions:
    """A at 0 m and B at 200 m hide from each other (sensing 150 m); C at 100 m senses both.
    C's frame is offered first, A's 10 us later, B's 100 us after A's."""
    p = profile("802.11g-adhoc", eifs=eifs, sensing_range=150.0, idle_access=False)
    mac = make_mac(p, seed, 3)
    mac.offer([2, 0, 1], [0, 0, 0], [0.0, 10e-6, 110e-6], [100.0, 0.0, 200.0], [0.0, 0.0, 0.0])
    return mac.advance(0.02)


def test_eifs_after_a_frame_overlapped_by_a_later_one() -> None:
    """C locks onto A's frame, B's (hidden from A) begins during it: C has received A in
    error and waits EIFS, not DIFS, after the medium clears; A and B are unchanged."""
    p = PROFILES["802.11g-adhoc"]
    cw = p.window
    slot, difs, air = p.phy.slot, p.phy.difs, p.airtime

    def ok(b: list[int]) -> bool:
        a_start = 10e-6 + difs + b[0] * slot
        b_start = 110e-6 + difs + b[1] * slot
        c_tx = difs + b[2] * slot
        return c_tx >= a_start + slot and a_start < b_start < a_start + air

    seed, (_, _, bc) = _seed_with(ok, cw, senders=3)
    with_eifs, without = _hidden(True, seed), _hidden(False, seed)
    s1 = dict(zip(with_eifs.sender.tolist(), with_eifs.start.tolist(), strict=True))
    s0 = dict(zip(without.sender.tolist(), without.start.tolist(), strict=True))
    assert s1[0] == s0[0] and s1[1] == s0[1]
    b_end = s0[1] + air
    left = bc - math.floor((s0[0] - difs) / slot + 1e-9)  # whole slots counted from DIFS to A's start
    assert s0[2] == pytest.approx(b_end + difs + left * slot, abs=1e-9)
    assert s1[2] == pytest.approx(b_end + p.phy.eifs + left * slot, abs=1e-9)


def test_eifs_off_by_default_and_frames_starting_together_leave_no_error() -> None:
    """Two frames beginning at the same instant at a third station: no EIFS (capture decides)."""
    p = profile("802.11g-adhoc", sensing_range=math.inf, idle_access=False)
    seed, _ = _seed_with(lambda b: b[0] == b[1] and b[2] >= b[0] + 2, p.window, senders=3)
    tx_on = make_mac(p, seed, 3)
    tx_off = make_mac(profile("802.11g-adhoc", sensing_range=math.inf, eifs=False, idle_access=False), seed, 3)
    for m in (tx_on, tx_off):
        m.offer([0, 1, 2], [0, 0, 0], [0.0, 0.0, 0.0], [0.0, 1.0, 2.0], [0.0, 0.0, 0.0])
    on, off = tx_on.advance(0.01), tx_off.advance(0.01)
    assert np.array_equal(on.start, off.start)


def _starts(p: Csma, seed: int, offers: list[tuple[int, int, float]], n: int = 2) -> dict[tuple[int, int], float]:
    """Start (s) of each frame (sender, seq) of ``offers`` (sender, seq, time in s, in time
    order), station i at (i m, 0), each offered after the MAC has advanced to its time."""
    mac = make_mac(p, seed, n)
    parts = []
    for snd, seq, t in offers:
        parts.append(mac.advance(t))
        mac.offer([snd], [seq], [t], [float(snd)], [0.0])
    parts.append(mac.advance(1.0))
    tx = Transmissions.concat(parts)
    return {(int(tx.sender[k]), int(tx.seq[k])): float(tx.start[k]) for k in range(len(tx))}


def test_idle_access_sends_without_backoff_on_an_idle_medium() -> None:
    p_on = profile("802.11g-adhoc", sensing_range=math.inf)
    p_off = profile("802.11g-adhoc", sensing_range=math.inf, idle_access=False)
    difs, slot, air = p_on.phy.difs, p_on.phy.slot, p_on.airtime
    seed, (b0,) = _seed_with(lambda b: b[0] >= 1, p_on.window, senders=1)
    assert _starts(p_on, seed, [(0, 0, 0.0)])[(0, 0)] == pytest.approx(difs, abs=1e-9)
    assert _starts(p_off, seed, [(0, 0, 0.0)])[(0, 0)] == pytest.approx(difs + b0 * slot, abs=1e-9)
    # after its transmission a backoff counts down with no frame: a frame offered while it
    # counts takes it over; one offered after it is over goes after DIFS, with no backoff
    for seed in range(200):
        post = int(MK.post_backoff(seed, 0, 0, p_on.window))
        if post >= 2:
            break
    end = difs + air
    during = _starts(p_on, seed, [(0, 0, 0.0), (0, 1, end + 1e-6)])
    assert during[(0, 1)] == pytest.approx(end + difs + post * slot, abs=1e-9)
    late = end + difs + post * slot + 1e-3
    after = _starts(p_on, seed, [(0, 0, 0.0), (0, 1, late)])
    assert after[(0, 1)] == pytest.approx(late + difs, abs=1e-9)


def test_idle_access_on_a_busy_medium_draws_a_backoff() -> None:
    """B's frame, offered while A transmits, waits for the end, DIFS and its own backoff
    (both first send a frame at 0, so that each station's position is known)."""
    p = profile("802.11g-adhoc", sensing_range=math.inf)
    difs, slot, air = p.phy.difs, p.phy.slot, p.airtime
    for seed in range(200):
        b1 = int(MK.backoff(seed, 1, 1, p.window))
        if b1 >= 1:
            break
    t = 1e-3
    got = _starts(p, seed, [(0, 0, 0.0), (1, 0, 0.0), (0, 1, t), (1, 1, t + difs + 10e-6)])
    assert got[(0, 0)] == got[(1, 0)] == pytest.approx(difs, abs=1e-9)  # both at once: they collide
    assert got[(0, 1)] == pytest.approx(t + difs, abs=1e-9)
    assert got[(1, 1)] == pytest.approx(t + difs + air + difs + b1 * slot, abs=1e-9)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), n=st.integers(2, 7),
       cuts=st.lists(st.floats(0.0, 0.25, allow_nan=False), max_size=12),
       early=st.booleans())
def test_chunk_invariance_with_every_option(seed: int, n: int, cuts: list[float], early: bool) -> None:
    """The contract holds with the standard's freezing, EIFS and idle access on (some
    stations hidden from others: EIFS changes the starts in 5 of the first 20 seeds of six
    stations): the same transmissions however the horizon is chunked and the frames offered."""
    p = profile("802.11g-adhoc", sensing_range=200.0, queue_len=3)
    snd, seq, t, pos = C._team(seed, n, 300)
    ref = C._run(make_mac(p, seed, n), snd, seq, t, pos, [], True)
    got = C._run(make_mac(p, seed, n), snd, seq, t, pos, sorted(set(np.round(cuts, 4))), early)
    C._same(ref, got)
    assert len(ref) == len(snd)
