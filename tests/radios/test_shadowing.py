"""Log-normal shadowing: the marginal is N(0, sigma^2) dB, the correlation against
the distance travelled is exp(-Δd/d_corr), i→j equals j→i bit for bit, and it moves
the outage curve link by link."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from radios import Radio, RadioParams
from radios._kernels import OUTAGE
from radios.shadowing import ShadowField, Shadowing

SH = Shadowing(sigma_db=6.0, d_corr=20.0)
N_AGENTS = 200  #: 19,900 links, each its own field


def _links(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every link of the team, each at random endpoint positions (m)."""
    a, b = np.triu_indices(N_AGENTS, 1)
    g = np.random.default_rng(seed)
    return a.astype(np.int64), b.astype(np.int64), g.uniform(-500, 500, (a.size, 2)), g.uniform(-500, 500, (a.size, 2))


def test_marginal_is_normal_with_sigma() -> None:
    """Across 19,900 links: KS test against N(0, 6 dB) at the 0.1 % level; mean and
    standard deviation within 5 standard errors (sigma/sqrt(N), sigma/sqrt(2N))."""
    f = ShadowField(SH, 3, N_AGENTS)
    a, b, pa, pb = _links(1)
    s = f.db(a, b, pa, pb)
    n = s.size
    assert stats.kstest(s, "norm", args=(0.0, SH.sigma_db)).pvalue > 1e-3
    assert abs(s.mean()) < 5 * SH.sigma_db / math.sqrt(n)
    assert abs(s.std() - SH.sigma_db) < 5 * SH.sigma_db / math.sqrt(2 * n)


@pytest.mark.parametrize(("moved_lo", "moved_hi"), [(5.0, 0.0), (0.0, 10.0), (20.0, 0.0), (10.0, 10.0),
                                                    (40.0, 0.0), (30.0, 30.0)])
def test_correlation_against_distance_travelled(moved_lo: float, moved_hi: float) -> None:
    """Each endpoint moved (random direction) by the given distance: the correlation
    across links is exp(-(moved_lo + moved_hi)/d_corr), within 5 standard errors of a
    sample correlation, (1 - rho^2)/sqrt(N)."""
    f = ShadowField(SH, 4, N_AGENTS)
    a, b, pa, pb = _links(2)
    g = np.random.default_rng(3)

    def step(d: float) -> np.ndarray:
        th = g.uniform(0, 2 * math.pi, a.size)
        return d * np.stack([np.cos(th), np.sin(th)], axis=1)

    s0 = f.db(a, b, pa, pb)
    s1 = f.db(a, b, pa + step(moved_lo), pb + step(moved_hi))
    rho = float(SH.correlation(moved_lo + moved_hi))
    r = float(np.corrcoef(s0, s1)[0, 1])
    assert abs(r - rho) < 5 * (1 - rho**2) / math.sqrt(a.size) + 1e-3, (r, rho)


def test_reciprocal_and_keyed() -> None:
    """i→j equals j→i exactly; another evaluator (a fresh field, links asked in
    another order) gives the same bits; another seed other values."""
    a, b, pa, pb = _links(5)
    f = ShadowField(SH, 6, N_AGENTS)
    s_ij = f.db(a, b, pa, pb)
    s_ji = f.db(b, a, pb, pa)
    assert np.array_equal(s_ij, s_ji)
    perm = np.random.default_rng(0).permutation(a.size)
    other = ShadowField(SH, 6, N_AGENTS).db(b[perm], a[perm], pb[perm], pa[perm])
    assert np.array_equal(other, s_ij[perm])
    assert not np.allclose(ShadowField(SH, 7, N_AGENTS).db(a, b, pa, pb), s_ij)
    assert np.all(f.db(a[:5], a[:5], pa[:5], pb[:5]) == 0.0)  # a link to itself


def test_shadowing_moves_the_outage_link_by_link() -> None:
    """The outage of a packet uses SNR(r) 10^(S/10): over links at r = 105 m the
    outage rate is E_S[1 - exp(-c r^nu 10^(-S/10))] (not P_out(105) = 0.293), and on
    each link it follows that link's own S. Without shadowing (or S = 0) the fates are
    bit-identical to today's."""
    n = 400
    radio = Radio(RadioParams(), 8, n)
    c, nu = radio.params.channel.outage_coeff, radio.params.channel.nu_p
    r = 105.0
    rx = np.arange(1, n, dtype=np.int64)
    dist = np.full(rx.size, r)
    pos0 = np.zeros((rx.size, 2))
    posr = np.stack([np.full(rx.size, r), np.zeros(rx.size)], axis=1)
    field = ShadowField(SH, 8, n)
    s = field.db(np.zeros(rx.size, dtype=np.int64), rx, pos0, posr)
    seqs = np.arange(200)
    lost = np.zeros(rx.size)
    base = np.zeros(rx.size)
    for q in seqs:
        fate = radio.decide(0, int(q), q * 1e-3, rx, dist, shadow_db=s)
        lost += fate.cause == OUTAGE
        ref = Radio(RadioParams(), 8, n).decide(0, int(q), q * 1e-3, rx, dist)
        zero = Radio(RadioParams(), 8, n).decide(0, int(q), q * 1e-3, rx, dist, shadow_db=np.zeros(rx.size))
        assert np.array_equal(ref.cause, zero.cause) and np.array_equal(ref.arrival, zero.arrival)
        base += ref.cause == OUTAGE
    p_link = -np.expm1(-c * r**nu * 10.0 ** (-s / 10.0))
    # per link: within 5 binomial standard errors of its own shadowed outage
    se = np.sqrt(p_link * (1 - p_link) / seqs.size)
    assert np.all(np.abs(lost / seqs.size - p_link) <= 5 * se + 1e-9)
    # the spread across links is far beyond what the unshadowed links show
    assert np.std(lost / seqs.size) > 3 * np.std(base / seqs.size)
    # and the mean over links is the S-average of the outage
    z = np.linspace(-6, 6, 2001)
    expect = float(np.trapezoid(-np.expm1(-c * r**nu * 10.0 ** (-SH.sigma_db * z / 10.0)) * stats.norm.pdf(z), z))
    assert abs(p_link.mean() - expect) < 5 * p_link.std() / math.sqrt(rx.size)
    assert abs(expect - 0.293) > 0.02  # shadowing does move the mean outage at 105 m
