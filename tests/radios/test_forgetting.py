"""Time-based forgetting (kinds ``ewma_time`` and ``snr``): a time constant tau in
seconds means the same memory at 10 Hz, 100 Hz and 1 kHz."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radios import _est_kernel as E
from radios.estimators import EstimatorParams
from tests.radios.experiment_module import load

M = load("experiments/snr_estimator/measure.py", "snr_measure")
RATES = (10.0, 100.0, 1000.0)
TAU = 1.0


def expected_step(ep: EstimatorParams, hz: float, p0: float, p1: float) -> tuple[np.ndarray, np.ndarray]:
    """(t - t_step, estimate) for the expected input: x = 1 - p, a fraction, which a
    linear estimator turns into its mean response exactly."""
    t = np.arange(int(16 * TAU * hz)) / hz - 6 * TAU
    x = np.where(t < 0, 1 - p0, 1 - p1)
    return t, ep.make().run(x, t)


@pytest.mark.parametrize("hz", RATES)
def test_time_ewma_reaches_63_percent_after_tau_at_every_rate(hz: float) -> None:
    """ewma_time: the mean response to a step of P_out (0.1 -> 0.4) crosses 63 % within
    two beacon intervals of tau (the first sample past tau - T), at 10 Hz, 100 Hz and
    1 kHz; a per-sample EWMA tuned to tau at 100 Hz (alpha = 0.01) crosses at 10 tau at 10 Hz and tau / 10 at 1 kHz."""
    t, v = expected_step(EstimatorParams("ewma_time", tau=TAU), hz, 0.1, 0.4)
    assert abs(M.crossing(t, v, levels=(0.1, 0.4)) - TAU) <= 2.0 / hz
    t = np.arange(int(20 * 100 * TAU)) / hz  # 20 of its time constants, 100 / hz s
    v = EstimatorParams("ewma", alpha=0.01).make().run(np.where(t < 0.5 * t[-1], 0.9, 0.6), t)
    got = M.crossing(t - 0.5 * t[-1], v, levels=(0.1, 0.4))
    assert got == pytest.approx(TAU * 100.0 / hz, rel=0.02, abs=1.0 / hz)


def test_snr_estimator_has_the_same_memory_at_every_rate() -> None:
    """Both kinds, packets from the radio (1 dB reports), P_out stepping 0.1 -> 0.4 and
    0.4 -> 0.1 with tau = 1 s: the time to 63 % of the mean response over 1,600, 400
    and 80 links at 10, 100 and 1,000 Hz. ewma_time: tau (+-10 % + one interval). snr:
    the infinite-rate prediction (its mean SNR is what forgets linearly; P_out =
    1 - exp(-gamma_th/gamma_bar) of a mixture of the two regimes follows a fall of the
    SNR slowly, 2.06 tau, and a rise fast, 0.36 tau), +-10 % + one interval, at every
    rate. These very draws give 2.00, 2.05, 2.07 and 0.40, 0.37, 0.37 (ewma_time 1.00,
    0.99, 1.01 and 0.90, 0.99, 1.00); the Monte Carlo error of a crossing at these link
    counts is about 2 % of tau."""
    for p0, p1 in ((0.1, 0.4), (0.4, 0.1)):
        pred = M.predicted_crossing(p0, p1)
        assert pred == pytest.approx(2.06 if p1 > p0 else 0.36, abs=0.01)
        for hz, links in zip(RATES, (1600, 400, 80), strict=True):
            for kind, want in (("ewma_time", 1.0), ("snr", pred)):
                t, m = M.step_response(kind, p0, p1, hz, links, tau=TAU)
                got = M.crossing(t, m)
                assert abs(got - want * TAU) <= 0.1 * want * TAU + 1.0 / hz, (kind, p0, p1, hz, got)


@pytest.mark.parametrize(("hz", "tau"), [(100.0, 1.0), (1000.0, 0.1), (10.0, 10.0)])
def test_variance_in_steady_state(hz: float, tau: float) -> None:
    """i.i.d. packets from the radio at P_out = 0.3, f tau = 100: the variance of either
    kind is EstimatorParams.variance (counting: (1 - lam)/(1 + lam) p (1 - p); snr:
    the same times the Cramér-Rao bound per packet), within -15 % / +20 % (the 1 dB
    reports and the small-sample term add about 3 %; the estimate has about 60 / 2
    independent values per link over 60 tau, 200 links: sd of the variance ~ 5 %)."""
    p = 0.3
    ok, snr = M.stationary_draws(p, 200, int(70 * tau * hz), 12)
    rep = np.where(ok, M.REPORT.quantise(np.nan_to_num(snr)), math.nan)
    t = np.arange(ok.shape[1]) / hz
    for kind in ("ewma_time", "snr"):
        ep = EstimatorParams(kind, tau=tau)  # type: ignore[arg-type]
        v = M.run_estimator(ep, ok, rep if kind == "snr" else None, t)[:, int(10 * tau * hz):]
        ratio = float(np.mean((v - p) ** 2)) / ep.variance(p, 1.0 / hz)
        assert 0.85 < ratio < 1.2, (kind, ratio)


@pytest.mark.parametrize("hz", (10.0, 1000.0))
def test_lag_of_a_ramp_is_lag_s(hz: float) -> None:
    """A ramp of P_out is followed, in steady state, at the delay lag_s(1/hz) =
    lam/(1 - lam) T = tau - T/2 + T^2/(12 tau) + ..."""
    ep = EstimatorParams("ewma_time", tau=0.5)
    t = np.arange(int(20 * hz)) / hz
    slope = 0.01  # 1/s
    v = ep.make().run(1.0 - (0.1 + slope * t), t)
    lag = (0.1 + slope * t[-1] - v[-1]) / slope
    assert lag == pytest.approx(ep.lag_s(1.0 / hz), rel=1e-6)
    T = 1.0 / hz
    assert ep.lag_s(T) == pytest.approx(0.5 - T / 2 + T * T / (12 * 0.5), rel=1e-4)


def test_simultaneous_and_older_samples() -> None:
    """Samples with the same send time weigh the same; a sample older than the latest is
    added undecayed and does not move the forgetting clock back."""
    tau = 2.0
    est = EstimatorParams("ewma_time", tau=tau).make()
    est.update(1.0, 0.0)
    est.update(0.0, 0.0)
    assert est.value == 0.5
    est = EstimatorParams("ewma_time", tau=tau).make()
    est.update(1.0, 0.0)
    est.update(0.0, 1.0)
    est.update(0.0, 0.5)  # older: a gap filled late
    lam = math.exp(-1.0 / tau)
    assert est.value == pytest.approx(2.0 / (2.0 + lam), rel=1e-15)
    assert est.t_sample == 0.5
    assert float(est._row[E.TCLOCK]) == 1.0
    est.update(1.0, 2.0)  # decayed from 1 s, not from 0.5 s
    assert est.value == pytest.approx(2 * lam / (2 * lam + lam * lam + 1.0), rel=1e-15)


def test_tau_inf_never_forgets() -> None:
    est = EstimatorParams("ewma_time", tau=math.inf).make()
    x = np.array([1.0, 0.0, 0.0, 1.0, 1.0])
    v = est.run(x, np.array([0.0, 10.0, 1e3, 1e5, 1e9]))
    np.testing.assert_allclose(v, np.cumsum(1 - x) / np.arange(1, 6), rtol=1e-15)
