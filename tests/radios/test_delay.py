"""Delay models: bounds, moments, the compiled kernel against DelayModel.sample, presets."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from radios import DelayModel, Radio, RadioParams, preset, rng
from radios import _kernels as K
from radios.delay import PRESETS
from radios.rng import Stream

MODELS: dict[str, DelayModel] = {
    "constant": DelayModel("constant", latency=0.005),
    "uniform": DelayModel("uniform", latency=0.002, jitter=0.010),
    "uniform-no-jitter": DelayModel("uniform", latency=0.004, jitter=0.0),
    "normal": DelayModel("normal", latency=0.001, jitter=0.020, jitter_mean=0.005,
                         jitter_std=0.004),
    # truncated 6.25 sd above the mean: exercises the inverse normal CDF's far tail
    "normal-tight": DelayModel("normal", latency=0.0, jitter=0.010, jitter_mean=0.005,
                               jitter_std=0.0008),
    "exponential": DelayModel("exponential", latency=0.001, jitter=0.030, jitter_mean=0.008),
    # truncated below its mean
    "exponential-short": DelayModel("exponential", latency=0.003, jitter=0.004,
                                    jitter_mean=0.010),
    **{f"preset:{k}": m for k, m in PRESETS.items()},
}
IDS = list(MODELS)
U_EDGES = np.array([2.0**-53, 2.0**-52, 1e-12, 0.5, 1 - 1e-12, 1 - 2.0**-52, 1 - 2.0**-53])


@pytest.mark.parametrize("name", IDS)
def test_samples_within_bounds(name: str) -> None:
    m = MODELS[name]
    u = np.concatenate([U_EDGES, rng.uniform(1, 0, 1, np.arange(100_000), Stream.DELAY)])
    x = m.sample(u)
    assert x.shape == u.shape
    assert np.all(x >= m.min) and np.all(x <= m.max)
    # the bounds are tight: the extreme uniforms reach them
    assert x[0] == pytest.approx(m.min, abs=1e-9)
    assert x[len(U_EDGES) - 1] == pytest.approx(m.max, abs=1e-9)
    assert np.all(np.diff(m.sample(np.linspace(1e-9, 1 - 1e-9, 1001))) >= 0)  # an inverse CDF


@pytest.mark.parametrize("name", IDS)
def test_kernel_delays_within_bounds(name: str) -> None:
    m = MODELS[name]
    radio = Radio(RadioParams(outage="none", delay=m, fifo=False), seed=3, n_agents=10)
    rx = np.arange(1, 10, dtype=np.int64)
    d = np.full(rx.size, 50.0)
    delays = np.concatenate([radio.decide(0, s, 0.0, rx, d).arrival for s in range(3000)])
    assert np.all(delays >= m.min) and np.all(delays <= m.max)


def _exact(m: DelayModel, g: object, epsrel: float = 1e-8) -> float:
    """E[g(delay)] = integral over u of g(Q(u)) for the inverse CDF Q, by quadrature."""
    val, _ = quad(lambda u: g(float(m.sample(u))), 0.0, 1.0, limit=200,  # type: ignore[operator]
                  epsabs=0.0, epsrel=epsrel)
    return float(val)


@pytest.mark.parametrize("name", IDS)
def test_moments_are_those_of_the_inverse_cdf(name: str) -> None:
    """moments() (closed forms) against quadrature of sample() (independent)."""
    m = MODELS[name]
    mean, var = m.moments()
    q_mean = _exact(m, lambda x: x)
    q_var = _exact(m, lambda x: (x - q_mean) ** 2)
    assert mean == pytest.approx(q_mean, rel=1e-7, abs=1e-15)
    assert var == pytest.approx(q_var, rel=1e-6, abs=1e-15)
    assert m.min <= mean <= m.max


@pytest.mark.parametrize("name", IDS)
def test_empirical_moments_match(name: str) -> None:
    """1e6 draws through the counter-based generator. The sample mean's sd is
    sqrt(var/n); the sample variance's sd is sqrt((mu4 - var^2)/n) with the fourth
    central moment mu4 by quadrature. Tolerances: 6 sd."""
    m = MODELS[name]
    n = 1_000_000
    x = m.sample(rng.uniform(2, 0, 1, np.arange(n), Stream.DELAY))
    mean, var = m.moments()
    mu4 = _exact(m, lambda y: (y - mean) ** 4, epsrel=1e-6)  # only sets a tolerance
    assert abs(x.mean() - mean) <= 6 * math.sqrt(var / n) + 1e-15
    assert abs(x.var() - var) <= 6 * math.sqrt(max(mu4 - var * var, 0.0) / n) + 1e-15


@pytest.mark.parametrize("name", IDS)
def test_kernel_equals_sample_for_the_same_uniforms(name: str) -> None:
    """Radio.decide's arrival - t_send (FIFO off) is DelayModel.sample of
    rng.uniform(seed, sender, receiver, seq, Stream.DELAY), to 1e-12 s."""
    m = MODELS[name]
    seed, sender, n = 4242, 2, 10
    radio = Radio(RadioParams(outage="none", delay=m, fifo=False), seed=seed, n_agents=n)
    rx = np.array([r for r in range(n) if r != sender], dtype=np.int64)
    d = np.full(rx.size, 70.0)
    seqs = np.arange(3000)
    t = seqs * 1e-3
    got = np.stack([radio.decide(sender, int(s), t[s], rx, d).arrival for s in seqs])
    want = m.sample(rng.uniform(seed, sender, rx[None, :], seqs[:, None], Stream.DELAY))
    np.testing.assert_allclose(got - t[:, None], want, rtol=0, atol=1e-12)


def test_kernel_delay_function_directly() -> None:
    """delay_from_u with kernel_params equals sample() over a dense grid, tails included."""
    u = np.concatenate([U_EDGES, np.linspace(1e-6, 1 - 1e-6, 5001)])
    for m in MODELS.values():
        got = np.array([K.delay_from_u(float(x), m.code, m.kernel_params) for x in u])
        np.testing.assert_allclose(got, m.sample(u), rtol=0, atol=1e-12)


def test_preset_wirelesshart() -> None:
    """Two-hop WirelessHART, 'up to 60 ms'."""
    m = preset("wirelesshart")
    assert m.max == pytest.approx(0.060, abs=1e-15)
    assert 0.0 < m.min < m.max
    assert m.moments()[0] < 0.060


def test_preset_wifi_adhoc() -> None:
    """802.11 ad hoc single hop: 'latency up to 10 ms and jitter up to 13 ms'."""
    m = preset("wifi-adhoc")
    assert m.latency == pytest.approx(0.010)
    assert 0.0 < m.jitter <= 0.013
    assert m.max == pytest.approx(0.023)
    assert m.kind != "constant"


def test_preset_ideal_and_default() -> None:
    assert preset("ideal").min == preset("ideal").max == 0.0
    assert DelayModel().max == 0.0
    assert RadioParams().delay == DelayModel()


def test_unknown_preset_raises_naming_it() -> None:
    with pytest.raises(ValueError, match=r"unknown delay preset 'wifi-6e'.*wifi-adhoc"):
        preset("wifi-6e")
