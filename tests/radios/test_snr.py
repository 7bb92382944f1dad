"""The received SNR comes from the same draw as the loss decision: a packet is lost to
outage iff SNR(r)|h|^2 < 2^delta - 1, with |h|^2 = -ln(1 - u) of its outage draw u."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from radios import CorrelatedFading, Radio, RadioParams, SnrReport, rng
from radios import _kernels as K
from radios.rng import Stream


def _pairs(n: int, k: int, seed: int) -> tuple[np.ndarray, ...]:
    g = np.random.default_rng(seed)
    snd = g.integers(0, n, k)
    rx = (snd + 1 + g.integers(0, n - 1, k)) % n
    return snd, rx, g.integers(0, 2**40, k), g.uniform(5.0, 400.0, k)


def test_same_decision_bit_for_bit() -> None:
    """Over 2,000,000 pairs the existing outage decision (u < 1 - exp(-c r^nu)) and
    |h|^2 < c r^nu with |h|^2 = -ln(1 - u) from the same u agree on every pair; the
    received SNR is below the threshold exactly on the pairs lost (none within 1e-9 dB
    of it)."""
    n = 50
    radio = Radio(RadioParams(), 12, n)
    snd, rx, seq, d = _pairs(n, 2_000_000, 1)
    fate = radio.decide_pairs(snd, seq, np.zeros(snd.size), rx, d)
    lost = fate.cause == K.OUTAGE
    c, nu = radio.params.channel.outage_coeff, radio.params.channel.nu_p
    u = rng.uniform(12, snd, rx, seq, Stream.OUTAGE)
    h2 = -np.log1p(-u)
    assert np.array_equal(lost, h2 < c * d**nu)
    snr = radio.received_snr_db(snd, seq, rx, d)
    thr = 10 * math.log10(2 ** radio.params.channel.delta - 1)
    assert not np.any(np.abs(snr - thr) < 1e-9)
    assert np.array_equal(lost, snr < thr)
    assert 0.2 < lost.mean() < 0.9  # the range of distances spans the outage curve


def test_fading_is_exponential_around_the_mean_snr() -> None:
    """SNR(r)|h|^2 / SNR(r) = |h|^2 ~ Exp(1): mean 1 and P(|h|^2 < 1) = 1 - 1/e, each
    within 5 standard errors over 200,000 pairs; without an outage model the SNR is
    SNR(r) itself."""
    n = 20
    snd, rx, seq, d = _pairs(n, 200_000, 2)
    radio = Radio(RadioParams(), 3, n)
    ch = radio.params.channel
    mean_db = 10 * math.log10(ch.snr0) + 10 * ch.nu_p * np.log10(ch.r0 / d)
    h2 = 10 ** ((radio.received_snr_db(snd, seq, rx, d) - mean_db) / 10)
    assert abs(h2.mean() - 1.0) < 5 / math.sqrt(h2.size)
    p = 1 - math.exp(-1)
    assert abs(np.mean(h2 < 1.0) - p) < 5 * math.sqrt(p * (1 - p) / h2.size)
    flat = Radio(RadioParams(outage="none"), 3, n).received_snr_db(snd, seq, rx, d)
    np.testing.assert_allclose(flat, mean_db, atol=1e-9)


def test_correlated_fading_snr_matches_its_decision() -> None:
    """With Gauss-Markov fading the SNR uses the chain's gain at the packet: lost to
    outage iff below the threshold (asked right after the decision)."""
    n = 4
    radio = Radio(RadioParams(outage="correlated", fading=CorrelatedFading(8.0, 1e-3, model="gauss-markov")), 5, n)
    rx = np.array([1, 2, 3])
    d = np.array([60.0, 105.0, 150.0])
    thr = 10 * math.log10(3.0)
    lost_any = 0
    for q in range(300):
        fate = radio.decide(0, q, q * 1e-3, rx, d)
        snr = radio.received_snr_db(np.zeros(3, dtype=np.int64), np.full(3, q), rx, d)
        assert np.array_equal(fate.cause == K.OUTAGE, snr < thr)
        lost_any += int((fate.cause == K.OUTAGE).sum())
    assert lost_any > 0


def test_reported_in_whole_db_within_range() -> None:
    rep = SnrReport()
    q = rep.quantise(np.array([-3.2, 4.77, 4.4, 15.5, 16.49, 88.0]))
    np.testing.assert_array_equal(q, [0.0, 5.0, 4.0, 16.0, 16.0, 70.0])
    radio = Radio(RadioParams(), 1, 10)
    snd, rx, seq, d = _pairs(10, 10_000, 3)
    fate = radio.decide_pairs(snd, seq, np.zeros(snd.size), rx, d)
    got = rep.quantise(radio.received_snr_db(snd, seq, rx, d))[fate.delivered]
    assert np.all(got == np.round(got)) and got.min() >= 5.0 and got.max() <= 70.0


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(-200.0, 200.0) | st.sampled_from([-0.5, 0.5, 1.5, 2.5, 69.5, 70.5, -math.inf]),
                min_size=1, max_size=50),
       st.sampled_from([0.25, 0.5, 1.0, 2.0]), st.floats(-10.0, 10.0), st.floats(20.0, 80.0))
def test_the_compiled_quantisation_is_the_reports(x: list[float], step: float, lo: float, hi: float) -> None:
    """The medium's one compiled pass quantises as :meth:`SnrReport.quantise` does, ties
    (half steps) to even included."""
    from radios.kernels import quantise_db

    rep = SnrReport(step_db=step, min_db=lo, max_db=hi)
    want = rep.quantise(np.asarray(x))
    got = np.array([quantise_db(v, step, lo, hi) for v in x])
    assert np.array_equal(got, want)
