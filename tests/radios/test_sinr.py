"""Reception by SINR (radios.mac.Sinr, radios.propagation.Propagation): the noise floor, the
interference summed, ns-3's preamble detection and capture rules, and the outage model
left as it was when no Sinr is given."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from radios.mac import COLLIDED, DELIVERED, OUTAGE, Csma, Reception, Sinr, Transmissions, make_mac
from radios.propagation import Propagation

PROP = Propagation()
US = 1e-6
AIRTIME = 198 * US


def test_the_noise_floor_is_k_t_b_plus_the_noise_figure() -> None:
    """ns-3's figure: 1.3803e-23 J/K x 290 K x 20 MHz = -100.97 dBm, + 7 dB = -93.97 dBm."""
    assert PROP.noise_floor_dbm == pytest.approx(-93.966, abs=1e-3)
    assert Propagation(bandwidth_hz=10e6).noise_floor_dbm == pytest.approx(PROP.noise_floor_dbm - 10 * math.log10(2))
    assert Propagation(noise_figure_db=0.0).noise_floor_dbm == pytest.approx(-100.966, abs=1e-3)


def test_log_distance_power_and_the_detection_range() -> None:
    """16.0206 dBm - 46.6777 dB at 1 m (and below it), 30 dB more per decade; -82 dBm at 51.5 m."""
    assert PROP.rx_power_dbm(1.0) == pytest.approx(16.0206 - 46.6777)
    assert PROP.rx_power_dbm(0.2) == PROP.rx_power_dbm(1.0)
    assert PROP.rx_power_dbm(10.0) == pytest.approx(PROP.rx_power_dbm(1.0) - 30.0)
    assert Sinr().detect_range_m == pytest.approx(51.455, abs=1e-3)
    assert PROP.rx_power_dbm(Sinr().detect_range_m) == pytest.approx(-82.0)


def test_bad_parameters_name_themselves() -> None:
    with pytest.raises(ValueError, match=r"propagation\.exponent"):
        Propagation(exponent=0.0)
    with pytest.raises(ValueError, match=r"propagation\.bandwidth_hz"):
        Propagation(bandwidth_hz=-1.0)
    with pytest.raises(ValueError, match=r"sinr\.detect_db"):
        Sinr(detect_db=math.nan)
    with pytest.raises(ValueError, match=r"reception\.sinr"):
        Reception(sinr="yes")  # type: ignore[arg-type]


def _distance(p_dbm: float) -> float:
    """The distance at which the mean received power is ``p_dbm``, m."""
    return PROP.range_m(p_dbm)


def outcome(frames: list[tuple[float, float]], sinr: Sinr | None = None) -> tuple[int, float]:
    """Cause and SINR (dB) at a receiver at the origin of frame 0 of ``frames``, each
    (received power dBm, start us), all overlapping it: the senders on the x axis."""
    n = len(frames) + 1
    mac = make_mac(Csma(reception=Reception(fading=False, sinr=sinr or Sinr())), 1, n)
    xs = [_distance(p) for p, _ in frames]
    starts = [t * US for _, t in frames]
    others = list(range(1, len(frames)))
    i = np.array([1], dtype=np.int64)
    f = np.array([xs[0]])
    tx = Transmissions(sender=i, seq=np.array([0], dtype=np.int64), t_offer=np.array([0.0]), x=f, y=np.zeros(1),
                       start=np.array([starts[0]]), end=np.array([starts[0] + AIRTIME]),
                       dropped=np.zeros(1, dtype=np.bool_), ov_ptr=np.array([0, len(others)], dtype=np.int64),
                       ov_sender=np.array([k + 1 for k in others], dtype=np.int64),
                       ov_seq=np.zeros(len(others), dtype=np.int64),
                       ov_x=np.array([xs[k] for k in others]), ov_y=np.zeros(len(others)),
                       ov_start=np.array([starts[k] for k in others]))
    out = mac.receive(tx, np.array([0]), np.array([0]), np.zeros((1, 2)))
    return int(out.cause[0]), float(out.sir_db[0])


def test_two_interferers_that_each_pass_fail_together() -> None:
    """A frame 6 dB above each of two interferers beginning with it is decoded with either
    alone (SINR about 6 dB >= 4 dB) and lost with both (about 3 dB): summed, not all or nothing."""
    sig, weak = -60.0, -66.0
    assert outcome([(sig, 0.0), (weak, 0.0)])[0] == DELIVERED
    assert outcome([(sig, 0.0), (weak, 100.0)])[0] == DELIVERED
    cause, sinr_db = outcome([(sig, 0.0), (weak, 0.0), (weak, 100.0)])
    assert cause == COLLIDED
    assert sinr_db == pytest.approx(6.0 - 10 * math.log10(2), abs=0.01)


@settings(max_examples=60, deadline=None)
@given(st.floats(-80.0, -40.0), st.lists(st.floats(-95.0, -50.0), min_size=0, max_size=4))
def test_frames_beginning_together_are_decided_by_the_summed_sinr(sig: float, others: list[float]) -> None:
    """All beginning at once and weaker than the frame: delivered iff P / (N + sum P_g) >= 4 dB."""
    others = [p for p in others if p < sig - 1e-6]
    cause, sinr_db = outcome([(sig, 0.0), *((p, 0.0) for p in others)])
    mw = [10 ** (p / 10) for p in others]
    want = sig - 10 * math.log10(10 ** (PROP.noise_floor_dbm / 10) + sum(mw))
    assert sinr_db == pytest.approx(want, abs=1e-9)
    assert (cause == DELIVERED) == (want >= 4.0)


def test_the_stronger_of_two_beginning_together_is_kept() -> None:
    """ns-3 keeps the strongest preamble of its detection window: the weaker is lost however
    strong it is against the noise."""
    assert outcome([(-60.0, 0.0), (-50.0, 0.0)])[0] == COLLIDED
    assert outcome([(-60.0, 0.0), (-50.0, 3.0)])[0] == COLLIDED  # within the 4 us window
    assert outcome([(-50.0, 0.0), (-60.0, 3.0)])[0] == DELIVERED


def test_an_earlier_detected_frame_holds_the_receiver() -> None:
    """A frame 20 dB stronger than one begun 20 us before it is lost (the receiver locked onto
    the first); it is received if the first was never detected (below -82 dBm)."""
    assert outcome([(-50.0, 20.0), (-70.0, 0.0)])[0] == COLLIDED
    assert outcome([(-50.0, 20.0), (-84.0, 0.0)])[0] == DELIVERED
    # and the frame that came first survives the later one only if 4 dB above it
    assert outcome([(-70.0, 0.0), (-50.0, 20.0)])[0] == COLLIDED
    assert outcome([(-50.0, 0.0), (-70.0, 20.0)])[0] == DELIVERED


def test_frame_capture_needs_its_margin_within_its_window() -> None:
    """With ns-3's SimpleFrameCaptureModel (5 dB, 16 us after the detection, which ends 4 us
    into the first frame) a later frame 20 dB stronger takes the receiver over at 10 us, not at
    30 us, and not when it is only 3 dB stronger."""
    cap = Sinr(frame_capture_db=5.0)
    assert outcome([(-50.0, 10.0), (-70.0, 0.0)], cap)[0] == DELIVERED
    assert outcome([(-50.0, 30.0), (-70.0, 0.0)], cap)[0] == COLLIDED
    assert outcome([(-67.0, 10.0), (-70.0, 0.0)], cap)[0] == COLLIDED
    # the first frame is lost to the one that captures it, even where its SINR would decode it
    low = Sinr(decode_db=-10.0)
    assert outcome([(-60.0, 0.0), (-54.0, 10.0)], low)[0] == DELIVERED
    assert outcome([(-60.0, 0.0), (-54.0, 10.0)], Sinr(decode_db=-10.0, frame_capture_db=5.0))[0] == COLLIDED


def test_alone_a_frame_is_received_down_to_the_detection_threshold() -> None:
    """Alone: above -82 dBm and 4 dB over the noise it is delivered, below it is an outage."""
    assert outcome([(-81.0, 0.0)]) == (DELIVERED, pytest.approx(-81.0 - PROP.noise_floor_dbm))
    assert outcome([(-83.0, 0.0)])[0] == OUTAGE
    quiet = Sinr(rssi_min_dbm=-120.0)
    assert outcome([(PROP.noise_floor_dbm + 4.5, 0.0)], quiet)[0] == DELIVERED
    assert outcome([(PROP.noise_floor_dbm + 3.5, 0.0)], quiet)[0] == OUTAGE


def test_without_sinr_the_reception_is_the_outage_model() -> None:
    """Reception() keeps ``sinr`` None: its SIR capture (the paper's model) decides, with no
    noise: a lone frame far beyond the SINR model's range is delivered."""
    assert Reception().sinr is None
    n = 2
    mac = make_mac(Csma(reception=Reception(fading=False)), 1, n)
    mac.offer([0], [0], [0.0], [0.0], [0.0])
    tx = mac.advance(0.01)
    _, _, out = mac.receive_all(tx, np.array([[0.0, 0.0], [500.0, 0.0]]))
    assert out.cause.tolist() == [DELIVERED]
    sinr = make_mac(Csma(reception=Reception(fading=False, sinr=Sinr())), 1, n)
    sinr.offer([0], [0], [0.0], [0.0], [0.0])
    _, _, out = sinr.receive_all(sinr.advance(0.01), np.array([[0.0, 0.0], [500.0, 0.0]]))
    assert out.cause.tolist() == [OUTAGE]


def test_the_csma_mac_records_when_each_overlap_began() -> None:
    """Transmissions.ov_start: the start of each overlapping transmission (s), which the
    first-preamble rule needs: two stations out of sensing range sending 50 us apart."""
    mac = make_mac(Csma(sensing_range=10.0, reception=Reception(fading=False, sinr=Sinr())), 1, 2)
    mac.offer([0, 1], [0, 0], [0.0, 50 * US], [0.0, 100.0], [0.0, 0.0])
    tx = mac.advance(0.01)
    by = {int(s): k for k, s in enumerate(tx.sender)}
    k0, k1 = by[0], by[1]
    assert tx.ov_start[tx.ov_ptr[k0]:tx.ov_ptr[k0 + 1]].tolist() == pytest.approx([tx.start[k1]])
    assert tx.ov_start[tx.ov_ptr[k1]:tx.ov_ptr[k1 + 1]].tolist() == pytest.approx([tx.start[k0]])


def test_a_lone_frame_by_sinr_is_the_papers_outage_decision() -> None:
    """The paper's outage as one setting of the SINR model: with the channel's SNR at the
    reference distance (70 dB) as P_ref / N, its path-loss exponent, the decoding and
    detection thresholds at 2^delta - 1 (4.77 dB), no RSSI floor and the same fades, a
    frame alone is lost as ``outage`` exactly when the radio decides outage: on 20,000
    pairs at 1 to 300 m."""
    from radios.channel import ChannelParams
    from radios.radio import Radio, RadioParams

    ch = ChannelParams()
    rng = np.random.default_rng(5)
    k, n = 20_000, 40
    snd = rng.integers(0, n, k)
    rec = (snd + rng.integers(1, n, k)) % n
    seq = np.arange(k, dtype=np.int64)
    d = rng.uniform(1.0, 300.0, k)
    fate = Radio(RadioParams(channel=ch), 7, n).decide_pairs(snd, seq, np.zeros(k), rec, d)
    noise = PROP.noise_floor_dbm
    th = 10 * math.log10(2**ch.delta - 1)
    model = Sinr(propagation=Propagation(tx_power_dbm=noise + 10 * math.log10(ch.snr0), ref_loss_db=0.0,
                                         exponent=ch.nu_p, ref_distance_m=ch.r0),
                 detect_db=th, decode_db=th, rssi_min_dbm=-900.0)
    mac = make_mac(Csma(reception=Reception(fading=True, sinr=model)), 7, n)
    z = np.zeros(k)
    tx = Transmissions(sender=snd, seq=seq, t_offer=z, x=z, y=z, start=z, end=z + AIRTIME,
                       dropped=np.zeros(k, dtype=np.bool_), ov_ptr=np.zeros(k + 1, dtype=np.int64),
                       ov_sender=seq[:0], ov_seq=seq[:0], ov_x=z[:0], ov_y=z[:0], ov_start=z[:0])
    out = mac.receive(tx, np.arange(k), rec, np.stack([d, z], axis=1))
    lost = out.cause == OUTAGE
    assert np.array_equal(lost, fate.cause == 1)  # radios._kernels.OUTAGE
    assert 0.1 < lost.mean() < 0.9
    assert set(out.cause.tolist()) <= {DELIVERED, OUTAGE}


def test_a_lone_frame_by_sinr_has_its_links_shadowing() -> None:
    """With shadowing the received power is the path loss plus the link's shadowing (dB, the
    MAC's field): lone frames at 1 to 120 m are received exactly where that power reaches
    -82 dBm and the SNR 4 dB, on 2,000 pairs."""
    from radios.shadowing import Shadowing

    rng = np.random.default_rng(9)
    k, n = 2_000, 30
    snd = rng.integers(0, n, k)
    rec = (snd + rng.integers(1, n, k)) % n
    seq = np.arange(k, dtype=np.int64)
    d = rng.uniform(1.0, 120.0, k)
    mac = make_mac(Csma(reception=Reception(fading=False, shadowing=Shadowing(sigma_db=8.0), sinr=Sinr())), 3, n)
    z = np.zeros(k)
    tx = Transmissions(sender=snd, seq=seq, t_offer=z, x=z, y=z, start=z, end=z + AIRTIME,
                       dropped=np.zeros(k, dtype=np.bool_), ov_ptr=np.zeros(k + 1, dtype=np.int64),
                       ov_sender=seq[:0], ov_seq=seq[:0], ov_x=z[:0], ov_y=z[:0], ov_start=z[:0])
    rx = np.stack([d, z], axis=1)
    out = mac.receive(tx, np.arange(k), rec, rx)
    field = mac.shadow_field
    assert field is not None
    s_db = field.db(snd, rec, np.zeros((k, 2)), rx)
    p_dbm = np.array([PROP.rx_power_dbm(x) for x in d]) + s_db
    want = (p_dbm >= -82.0) & (p_dbm - PROP.noise_floor_dbm >= 4.0)
    clear = np.abs(p_dbm + 82.0) > 1e-6  # not on the boundary to rounding
    assert np.array_equal((out.cause == DELIVERED)[clear], want[clear])
    assert 0.1 < want.mean() < 0.9 and np.std(s_db) > 4.0
