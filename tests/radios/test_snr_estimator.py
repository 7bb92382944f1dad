"""The received-SNR outage estimator (kind ``snr``): the censored maximum likelihood of
the mean SNR from received packets' reported SNRs and the count of lost ones (SPEC 2.9).

Packets come from the radio itself (``Radio.decide_pairs`` and ``received_snr_db``)
through the draws of ``experiments/snr_estimator/measure.py``."""

from __future__ import annotations

import functools
import math

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

from radios import CorrelatedFading, Radio, RadioParams, SnrReport
from radios import _est_kernel as E
from radios.channel import r_x_from_zeta
from radios.estimators import EstimatorParams, crlb_variance, snr_gain
from tests.radios.experiment_module import load

M = load("experiments/snr_estimator/measure.py", "snr_measure")
INF = math.inf
REPORT = SnrReport()


@functools.cache
def draws(p: float, links: int, n: int, seed: int) -> tuple[npt.NDArray[np.bool_], np.ndarray, np.ndarray]:
    """(received, exact SNR dB, 1 dB report) of ``links`` links of outage ``p``, n each."""
    ok, snr = M.stationary_draws(p, links, n, seed)
    return ok, snr, np.where(ok, REPORT.quantise(np.nan_to_num(snr)), math.nan)


def batch(ep: EstimatorParams, ok: npt.NDArray[np.bool_], snr: np.ndarray | None) -> np.ndarray:
    """The estimate after the last packet of each row (one estimator per row)."""
    return np.asarray(M.run_estimator(ep, ok, snr, np.zeros(ok.shape[1]))[:, -1])


def loglik(x: float, k: float, m: float, r: float, s: float) -> float:
    return k * math.log(x) - x * (r + s) + m * math.log(-math.expm1(-x))


@settings(max_examples=200, deadline=None)
@given(r=st.floats(0.5, 5e4), kfrac=st.floats(0.0, 1.0), m=st.floats(0.01, 5e4),
       smean=st.floats(1e-3, 1e3), start=st.floats(0.0, 800.0))
@example(r=1.0, kfrac=5e-324, m=1.0, smean=1.0, start=710.0)  # e^710 overflows: the slope is 0 beyond the root
@example(r=1.0, kfrac=5e-324, m=1.0, smean=1.0, start=746.0)  # e^-746 is 0: the same from the other side
def test_mle_maximises_the_censored_likelihood(r: float, kfrac: float, m: float, smean: float,
                                               start: float) -> None:
    """For any statistics (r received, k <= r of them with an SNR, excess s, m lost) the
    Newton root has zero score and no point found by a bounded scalar maximiser
    (scipy) over log x has a higher log-likelihood (to 1e-9 relative); Newton started
    anywhere (the previous root, as the estimator does) finds the same root."""
    k = kfrac * r
    s = smean * max(k, 1e-3)
    x = E.censored_mle(k, m, r, s)
    assert 0.0 < x < INF
    score = k / x + m / math.expm1(x) - (r + s)
    assert abs(score) <= 1e-9 * (r + s + k / x + m / math.expm1(x))
    res = minimize_scalar(lambda u: -loglik(math.exp(u), k, m, r, s), bounds=(-40.0, 8.0),
                          method="bounded", options={"xatol": 1e-12})
    best = loglik(x, k, m, r, s)
    assert best >= -res.fun - 1e-9 * abs(res.fun)
    assert E.censored_mle(k, m, r, s, start) == pytest.approx(x, rel=1e-11)


def test_mle_closed_forms_and_edges() -> None:
    """No loss: gamma_bar = the mean of the received SNRs (not the mean excess: without
    losses the threshold carries no information). No SNR known: loss counting. Nothing
    received: P_out = 1. Nothing known: 0. The brief's sum(gamma_i - gamma_th)/k is the
    maximiser of the likelihood conditioned on reception, which drops the losses' term."""
    g_th = 3.0
    snr = np.array([4.0, 10.0, 25.0])
    x = E.censored_mle(3.0, 0.0, 3.0, float(np.sum(snr - g_th)) / g_th)
    assert g_th / x == pytest.approx(snr.mean(), rel=1e-15)
    assert E.censored_mle(0.0, 3.0, 7.0, 0.0) == pytest.approx(math.log1p(3 / 7), rel=1e-15)
    assert -math.expm1(-E.censored_mle(0.0, 3.0, 7.0, 0.0)) == pytest.approx(0.3, rel=1e-14)
    assert E.censored_mle(0.0, 4.0, 0.0, 0.0) == INF
    assert E.censored_mle(0.0, 0.0, 0.0, 0.0) == 0.0
    assert E.censored_mle(0.0, 0.0, 5.0, 0.0) == 0.0
    est = EstimatorParams("snr", tau=INF).make()
    assert est.value == 0.0
    for _ in range(4):
        est.update(0.0, 0.0)
    assert est.value == 1.0 and est.mean_snr == 0.0


def test_a_long_silence_forgets_the_sums_to_denormals_without_error() -> None:
    """A sender heard once and then silent for 36 s (at 1 kHz, tau = 0.05 s): what was
    received is forgotten to denormals while the losses keep coming, and the score's
    slope underflows at the large root; the estimate is then an outage of 1, not a
    division by zero (found in a co-simulation run)."""
    x = E.censored_mle(1.10746e-318, 50.50166665555486, 1.10746e-318, 3.7191e-319, 679.7722053244208)
    assert x > 700 and -math.expm1(-x) == 1.0
    est = EstimatorParams("snr", tau=0.05).make()
    est.update(1.0, 0.0, 20.0)
    for k in range(1, 40_000):
        est.update(0.0, k * 1e-3)
    assert est.value == 1.0


def test_without_reports_it_is_loss_counting() -> None:
    """The snr kind fed no SNR (NaN) counts losses: the ewma_time value to 1e-12, at any
    forgetting."""
    ok, _, _ = draws(0.3, 4, 3000, 1)
    t = np.cumsum(np.full(3000, 0.01))
    for tau in (0.3, 5.0, INF):
        a = M.run_estimator(EstimatorParams("snr", tau=tau), ok, None, t)
        b = M.run_estimator(EstimatorParams("ewma_time", tau=tau), ok, None, t)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


@pytest.mark.parametrize("p", [0.05, 0.3, 0.6])
def test_variance_several_times_lower_than_loss_counting(p: float) -> None:
    """2,000 batches of 200 packets of one link (the radio's i.i.d. Rayleigh draws, 1 dB
    reports): the variance of loss counting over that of the SNR estimator is the
    Cramér-Rao ratio ``1 + p / ln(1-p)^2`` (20.0, 3.36, 1.71), measured 19.8, 3.43, 1.67
    (95 % bootstrap intervals about +-12 %). The sample variance over 2,000 batches has
    a relative sd of about 3 %, the ratio (positively correlated terms) under 5 %: the
    bounds 0.75x and 1.3x are more than 5 sd away. Both estimators are also within
    4 sd of p on average (each batch estimate's mean)."""
    ok, _, rep = draws(p, 2000, 200, 7)
    count = batch(EstimatorParams("ewma_time", tau=INF), ok, None)
    snr = batch(EstimatorParams("snr", tau=INF), ok, rep)
    gain = count.var() / snr.var()
    assert 0.75 * snr_gain(p) < gain < 1.3 * snr_gain(p)
    assert snr.var() < 1.3 * crlb_variance(p) / 200
    n = count.size
    assert abs(count.mean() - p) < 4 * count.std() / math.sqrt(n)
    # the SNR estimator's small-sample bias at 200 packets is about +0.5 % of p
    assert abs(snr.mean() - p) < 4 * snr.std() / math.sqrt(n) + 0.01 * p


@pytest.mark.parametrize("p", [0.05, 0.3, 0.6])
def test_unbiased_with_1db_reports(p: float) -> None:
    """4,000,000 packets (20 links, 200,000 each, tau = inf), 1 dB reports taken as
    intervals: the mean estimate is within 4 standard errors + 0.05 % of p (the standard
    error from the Cramér-Rao variance over 4 M packets: 0.05 %, 0.04 %, 0.03 % of p).
    The asymptotic bias, computed exactly (measure.asymptotic_bias), is below 1e-6
    relative; treating the reports as exact values would be -0.21, -0.17, -0.09 %."""
    ok, _, rep = draws(p, 20, 200_000, 21)
    est = batch(EstimatorParams("snr", tau=INF), ok, rep)
    se = math.sqrt(crlb_variance(p) / ok.size)
    assert abs(est.mean() - p) < 4 * se + 5e-4 * p
    assert abs(M.asymptotic_bias(p, REPORT, naive=False)) < 1e-6


def test_report_bins_are_intervals_not_values() -> None:
    """2 dB steps at P_out = 0.3 (4 M packets): the bin centres taken as values bias the
    estimate by -0.82 % (exact limit), 20 standard errors; as intervals it is unbiased
    within 4 standard errors + 0.05 %."""
    p = 0.3
    ok, snr, _ = draws(p, 20, 200_000, 21)
    two = SnrReport(step_db=2.0)
    rep = np.where(ok, two.quantise(np.nan_to_num(snr)), math.nan)
    se = math.sqrt(crlb_variance(p) / ok.size)
    interval = batch(EstimatorParams("snr", tau=INF, report=two), ok, rep).mean()
    naive = batch(EstimatorParams("snr", tau=INF, report=None), ok, rep).mean()
    assert abs(interval - p) < 4 * se + 5e-4 * p
    assert naive - p < -0.005 * p
    assert M.asymptotic_bias(p, two, naive=True) == pytest.approx(-0.0082, abs=5e-4)


def test_clipped_reports_are_right_censored() -> None:
    """A radio that reports at most 20 dB, on a link of mean SNR 17.7 dB (P_out = 0.05):
    23 % of the reports (every SNR from 19.5 dB up) are clipped. As censored observations the estimate is unbiased
    (within 4 se + 0.5 %, 1,000,000 packets); at face value it is +21 % off."""
    p = 0.05
    ok, snr, _ = draws(p, 10, 100_000, 4)
    clip = SnrReport(max_db=20.0)
    rep = np.where(ok, clip.quantise(np.nan_to_num(snr)), math.nan)
    assert 0.21 < np.mean(rep[ok] == 20.0) < 0.25  # exp(-(10^1.95 - 3) / 58.5) = 0.229
    se = math.sqrt(crlb_variance(p) / ok.size)
    good = batch(EstimatorParams("snr", tau=INF, report=clip), ok, rep).mean()
    bad = batch(EstimatorParams("snr", tau=INF, report=SnrReport(max_db=100.0)), ok, rep).mean()
    assert abs(good - p) < 4 * se + 5e-3 * p
    assert bad > 1.15 * p


def test_unreported_received_packets_count_as_received() -> None:
    """Received packets without a report (NaN) count for the binomial part only: dropping
    the reports of half the received packets keeps the estimate unbiased (1 M packets)
    and between the two extremes in variance."""
    p = 0.3
    ok, _, rep = draws(p, 2000, 500, 8)
    half = rep.copy()
    half[:, ::2] = math.nan
    full = batch(EstimatorParams("snr", tau=INF), ok, rep)
    some = batch(EstimatorParams("snr", tau=INF), ok, half)
    none = batch(EstimatorParams("snr", tau=INF), ok, None)
    assert abs(some.mean() - p) < 4 * some.std() / math.sqrt(some.size) + 0.01 * p
    assert full.var() < some.var() < none.var()


def test_report_below_threshold_and_bin_edges() -> None:
    """A received packet reported below the threshold (the radio's threshold is not the
    estimator's) is taken at the threshold; bins at the range's ends are open."""
    ep = EstimatorParams("snr", report=SnrReport(step_db=1.0, min_db=0.0, max_db=70.0)).array()
    assert E.report_bin_db(10.0, ep) == (9.5, 10.5)
    assert E.report_bin_db(0.0, ep) == (-INF, 0.5)
    assert E.report_bin_db(70.0, ep) == (69.5, INF)
    est = EstimatorParams("snr", tau=INF).make()
    est.update(1.0, 0.0, 2.0)  # 2 dB < 4.77 dB
    est.update(0.0, 0.0)
    assert est.mean_snr == pytest.approx(3.0 / E.censored_mle(1.0, 1.0, 1.0, 0.0))


def test_fading_draws_are_the_radios() -> None:
    """The experiment's correlated-fading packets (the radio's Gauss-Markov chain, read
    directly for speed) are the radio's: same losses and SNRs as ``Radio.decide`` and
    ``received_snr_db`` with ``CorrelatedFading(8, 1 ms, "gauss-markov")``, packet by packet."""
    p, links, n = 0.3, 3, 400
    ok, snr = M.fading_draws(p, links, n, 1e-3, 5)
    radio = Radio(RadioParams(outage="correlated", fading=CorrelatedFading(8.0, 1e-3, model="gauss-markov")), 5,
                  links + 1)
    rx = np.arange(1, links + 1)
    d = np.full(links, r_x_from_zeta(p, radio.params.channel))
    for k in range(n):
        fate = radio.decide(0, k, k * 1e-3, rx, d)
        assert np.array_equal(fate.delivered, ok[:, k])
        got = radio.received_snr_db(np.zeros(links, dtype=np.int64), np.full(links, k), rx, d)
        np.testing.assert_allclose(snr[ok[:, k], k], got[ok[:, k]], rtol=0, atol=1e-9)
    assert 0.1 < 1 - ok.mean() < 0.6


def test_other_losses_are_read_as_fades_only_in_part() -> None:
    """With independent extra loss (radio.extra_loss = 0.05) on a link of fading outage
    0.1, loss counting estimates the loss rate 1 - 0.9 * 0.95 = 0.145; the SNR estimator,
    whose received SNRs still say 0.1, lands between: its limit from the expected
    statistics is 0.1047. Both within 5 standard errors (2,000,000 packets)."""
    p, extra = 0.1, 0.05
    ok, snr = M.stationary_draws(p, 10, 200_000, 3, RadioParams(extra_loss=extra))
    rep = np.where(ok, REPORT.quantise(np.nan_to_num(snr)), math.nan)
    q = (1 - p) * (1 - extra)
    x = E.censored_mle(q, 1 - q, q, q / -math.log1p(-p))
    limit = -math.expm1(-x)
    assert limit == pytest.approx(0.1047, abs=1e-4)
    count = batch(EstimatorParams("ewma_time", tau=INF), ok, None).mean()
    snr_est = batch(EstimatorParams("snr", tau=INF), ok, rep).mean()
    n = ok.size
    assert abs(count - (1 - q)) < 5 * math.sqrt(q * (1 - q) / n)
    assert abs(snr_est - limit) < 5 * math.sqrt(crlb_variance(p) / n) + 5e-4 * p
