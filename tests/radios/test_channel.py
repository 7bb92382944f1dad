"""Channel model: the paper's numbers (SPEC 1), r*, r_x from zeta, J scaling, consistency."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from radios import ChannelParams, index, outage, r_star, r_x_from_zeta, shape
from radios.channel import es_bias, index_derivatives, index_kernel

PAPER = ChannelParams(j_scale=1.0)  # as printed: delta=2, nu_p=3, r0=1, P0/sigma^2=1e7, r_x=150, nu_s=4


def dlogj(r: float, p: ChannelParams, h: float = 1e-2) -> float:
    """d/dr log J by the five-point central difference. Near r* its truncation error
    (~h^4) and rounding error (~eps log J / h) are both below 1e-13 1/m, while
    |d log J/dr| at 1e-8 m from r* is ~1e-11 1/m."""

    def lj(x: float) -> float:
        return math.log(float(index(x, p)))

    return (-lj(r + 2 * h) + 8 * lj(r + h) - 8 * lj(r - h) + lj(r - 2 * h)) / (12 * h)


def test_paper_outage_points() -> None:
    """Points A, B, C of Fig. 1 to 3 decimals."""
    got = outage(np.array([68.0, 105.0, 150.0]), PAPER)
    assert np.round(got, 3).tolist() == [0.090, 0.293, 0.637]
    assert np.all(np.abs(got - [0.090, 0.293, 0.637]) < 5e-4)


@pytest.mark.parametrize(("r_min", "expected"), [(50.0, 68.11), (100.0, 105.38)])
def test_paper_r_star(r_min: float, expected: float) -> None:
    p = ChannelParams(r_min=r_min)
    assert round(r_star(p), 2) == expected
    assert p.r_star == r_star(p)  # the cached property is the function


@pytest.mark.parametrize("r_min", [50.0, 100.0])
def test_r_star_is_the_maximum_to_1e_6(r_min: float) -> None:
    """J' changes sign within +-1e-6 m of r*, and J(r* +- 1e-3) < J(r*)."""
    p = ChannelParams(r_min=r_min)
    rs = r_star(p)
    # |d log J/dr| at 1e-6 m off the optimum is |J''/J| * 1e-6 ~ 1e-9 1/m, far above the
    # finite-difference error (< 1e-13), so the sign test resolves r* to 1e-6 m
    assert dlogj(rs - 1e-6, p) > 0.0 > dlogj(rs + 1e-6, p)
    assert abs(dlogj(rs, p)) < 1e-12
    j = float(index(rs, p))
    assert float(index(rs - 1e-3, p)) < j
    assert float(index(rs + 1e-3, p)) < j
    # and an independent dense-grid search agrees to the grid spacing
    grid = np.linspace(1.0, 300.0, 299_001)  # 1 mm spacing
    assert abs(grid[np.argmax(index(grid, p))] - rs) <= 1e-3


@settings(max_examples=60, deadline=None)
@given(
    r_min=st.floats(20.0, 140.0),
    r_x=st.floats(100.0, 250.0),
    nu_s=st.floats(2.0, 6.0),
    nu_p=st.floats(2.0, 4.0),
    delta=st.floats(0.5, 4.0),
)
def test_r_star_is_a_local_maximum(
    r_min: float, r_x: float, nu_s: float, nu_p: float, delta: float
) -> None:
    p = ChannelParams(r_min=r_min, r_x=r_x, nu_s=nu_s, nu_p=nu_p, delta=delta)
    rs = r_star(p)
    j = float(index(rs, p))
    assert j > 0.0
    assert float(index(rs - 1e-3, p)) < j
    assert float(index(rs + 1e-3, p)) < j
    grid = np.linspace(rs / 4, rs * 4, 20_001)
    assert float(np.max(index(grid, p))) <= j * (1 + 1e-12)


def test_r_star_root_path_is_tighter_than_1e_6() -> None:
    """r* comes from the root of d log J/dr (to ~1e-9 m), not from a maximizer of the
    flat J (which is only good to ~sqrt(eps) ~ 3e-7 m): the slope changes sign within
    +-1e-8 m. Regression: the slope used to overflow far out, forcing the fallback."""
    for p in (PAPER, ChannelParams(r_min=100.0)):
        rs = r_star(p)
        assert dlogj(rs - 1e-8, p) > 0.0 > dlogj(rs + 1e-8, p)


def test_r_star_when_far_slope_overflowed() -> None:
    """Regression: with r_min = 20 and nu_s = 2, (r/r_min)^nu_s reached 2500 at the
    bracket's far end, expm1 overflowed, and the fallback maximizer returned 1000 m
    where J = 0."""
    p = ChannelParams(r_min=20.0, r_x=100.0, nu_s=2.0, nu_p=4.0, delta=1.0)
    rs = r_star(p)
    grid = np.linspace(1.0, 300.0, 299_001)
    assert abs(grid[np.argmax(index(grid, p))] - rs) <= 1e-3
    assert float(index(rs, p)) > 0.1


def test_r_x_from_zeta_paper() -> None:
    """'An outage of no worse than 60 % yields r_x <= 150' (point C)."""
    assert r_x_from_zeta(float(outage(150.0, PAPER)), PAPER) == pytest.approx(150.0, rel=1e-12)
    assert r_x_from_zeta(0.6, PAPER) < 150.0
    assert r_x_from_zeta(0.6, PAPER) == pytest.approx(145.09, abs=0.01)


@settings(max_examples=100, deadline=None)
@given(
    zeta=st.floats(1e-9, 1 - 1e-9),
    nu_p=st.floats(1.5, 5.0),
    snr0=st.floats(1e3, 1e12),
    r0=st.floats(0.1, 10.0),
)
def test_r_x_from_zeta_inverts_outage(zeta: float, nu_p: float, snr0: float, r0: float) -> None:
    p = ChannelParams(nu_p=nu_p, snr0=snr0, r0=r0)
    rx = r_x_from_zeta(zeta, p)
    assert float(outage(rx, p)) == pytest.approx(zeta, rel=1e-9)
    # and outage is increasing, so every shorter link does better
    assert float(outage(rx * 0.99, p)) < zeta < float(outage(rx * 1.01, p))


@settings(max_examples=50, deadline=None)
@given(r=st.floats(1.0, 400.0))
def test_outage_then_r_x_from_zeta_is_identity(r: float) -> None:
    z = float(outage(r, PAPER))
    if 0.0 < z < 1.0:
        assert r_x_from_zeta(z, PAPER) == pytest.approx(r, rel=1e-9)


@pytest.mark.parametrize("scale", [0.5, 100.0, 1e4])
def test_j_scale_scales_j_not_r_star(scale: float) -> None:
    r = np.linspace(1.0, 300.0, 1001)
    base = ChannelParams(j_scale=1.0)
    scaled = ChannelParams(j_scale=scale)
    np.testing.assert_allclose(index(r, scaled), scale * index(r, base), rtol=1e-14, atol=0)
    assert r_star(scaled) == pytest.approx(r_star(base), abs=1e-9)
    np.testing.assert_array_equal(shape(r, scaled), shape(r, base))
    np.testing.assert_array_equal(outage(r, scaled), outage(r, base))


@pytest.mark.parametrize("p", [PAPER, ChannelParams(nu_p=2.5, delta=1.0, r_x=200.0, nu_s=3.0)])
def test_index_kernel_is_index_without_its_checks(p: ChannelParams) -> None:
    """The loop direct.py calls fills its buffer with the same bits as :func:`index`."""
    r = np.geomspace(1e-3, 500.0, 777)
    out = np.full_like(r, np.nan)
    index_kernel(p)(r, out)
    np.testing.assert_array_equal(out, index(r, p))


@pytest.mark.parametrize("p", [PAPER, ChannelParams(r_min=100.0, j_scale=100.0),
                               ChannelParams(nu_p=2.5, delta=1.0, r_x=200.0, nu_s=3.0)])
def test_shape_outage_index_consistency(p: ChannelParams) -> None:
    r = np.geomspace(1e-2, 500.0, 5001)
    po, g, j = outage(r, p), shape(r, p), index(r, p)
    # 1 - P_out cancels where P_out -> 1, so compare there on J's own scale
    np.testing.assert_allclose(j, p.j_scale * g * (1.0 - po), rtol=1e-9, atol=1e-15 * p.j_scale)
    np.testing.assert_allclose(j, p.j_scale * g * np.exp(-p.outage_coeff * r**p.nu_p),
                               rtol=1e-12, atol=0)
    assert np.all((po >= 0) & (po <= 1)) and np.all((g >= 0) & (g <= 1))
    assert np.all(np.diff(po) >= 0)  # more distance, more outage
    # closed form of corrected eq. (6)
    c = (2**p.delta - 1) / p.snr0
    np.testing.assert_allclose(po, 1 - np.exp(-c * (r / p.r0) ** p.nu_p), rtol=1e-9, atol=1e-15)
    assert p.outage_coeff * r[-1] ** p.nu_p == pytest.approx(c * (r[-1] / p.r0) ** p.nu_p)
    # the J shape factors vanish at both ends, as the design wants
    assert j[0] < 1e-10 * p.j_scale and j[-1] < 1e-6 * p.j_scale


def test_outage_limits_and_cutoff() -> None:
    assert float(outage(1e-3, PAPER)) < 1e-15
    # the radio's default cutoff (450 m) is where delivery is essentially impossible
    assert 1.0 - float(outage(450.0, PAPER)) < 2e-12
    assert float(outage(68.0, PAPER)) < float(outage(68.0, ChannelParams(delta=3.0)))


def test_index_derivatives_at_r_star() -> None:
    d1, d2, d3 = index_derivatives(PAPER.r_star, PAPER)
    assert abs(d1) < 1e-8
    assert d2 < 0.0  # a maximum
    # es_bias is the averaging formula of SPEC 2.6 and scales with a_eff^2
    b1, b2 = es_bias(PAPER, 0.5), es_bias(PAPER, 1.0)
    assert b1 == pytest.approx(-d3 * 0.25 / (8 * d2))
    assert b2 == pytest.approx(4 * b1)
