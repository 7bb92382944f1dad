"""The pure steps: extremum seeker, control law and neighbour rules, without SimPy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cosim.model import control, esc
from cosim.model.neighbours import NeighbourParams, select


def bump(r: float) -> float:
    """A known concave-near-the-top index with its maximum at 70 m."""
    return 100.0 * math.exp(-(((r - 70.0) / 30.0) ** 2))


def seek(r0: float, seconds: float = 30.0, lo: float = 1.0, hi: float = 450.0,
         j=bump) -> tuple[float, float]:
    """Run one link's seeker on J(r_hat + dither); returns (final r_hat, max |xi|)."""
    dt, p = 1e-3, esc.EscParams(omega0=100.0, a=1.0, k=50.0, rhat_min=lo, rhat_max=hi)
    pa = p.array()
    x = np.zeros(esc.NE)
    esc.born_row(x, r0, j(r0))
    xmax = 0.0
    for k in range(int(seconds / dt)):
        s = math.sin(p.omega0 * k * dt)
        r = x[esc.R_HAT] + p.a * s
        esc.step_row(x, j(r), r, s, dt, pa)
        xmax = max(xmax, abs(x[esc.XI]))
    return float(x[esc.R_HAT]), xmax


@pytest.mark.parametrize("r0", [40.0, 100.0])
def test_seeker_climbs_from_either_side(r0: float) -> None:
    r, _ = seek(r0)
    assert abs(r - 70.0) < 0.05


def test_seeker_moves_uphill_early() -> None:
    # after 2 s it has moved towards the maximum, not away
    assert seek(40.0, 2.0)[0] > 41.0
    assert seek(100.0, 2.0)[0] < 99.0


def test_seeker_bounds_hold_and_do_not_wind_up() -> None:
    # a J that keeps increasing: the estimate must stop at the bound and xi stay small
    r, xmax = seek(60.0, 10.0, lo=1.0, hi=80.0, j=lambda r: r)
    assert r == 80.0
    assert xmax < 1.0


def test_control_attracts_beyond_and_repels_inside() -> None:
    p = control.ControlParams(mu=50.0)
    me = np.zeros(2)
    far = control.velocity(me, np.array([[100.0, 0.0]]), np.array([68.0]), p)
    near = control.velocity(me, np.array([[40.0, 0.0]]), np.array([68.0]), p)
    at = control.velocity(me, np.array([[68.0, 0.0]]), np.array([68.0]), p)
    assert far[0] > 0 and abs(far[1]) < 1e-12  # towards the neighbour
    assert near[0] < 0  # away from it
    assert np.allclose(at, 0.0)
    # d_ij = 1 / (1 + |N_i|): u = mu/2 * (1 - 68/100) * 100 for one neighbour
    assert far[0] == pytest.approx(50.0 / 2 * (1 - 68.0 / 100.0) * 100.0)


def test_control_with_no_neighbours_is_zero() -> None:
    u = control.velocity(np.zeros(2), np.zeros((0, 2)), np.zeros(0), control.ControlParams())
    assert np.array_equal(u, np.zeros(2))


LAYOUT = np.array([[10.0, 0.0], [20.0, 0.0], [0.0, 30.0], [200.0, 0.0], [-50.0, -50.0]])
IDS = np.array([1, 2, 3, 4, 5])


def test_range_rule() -> None:
    m = select(0, np.zeros(2), IDS, LAYOUT, NeighbourParams("range", range=150.0))
    assert m.tolist() == [True, True, True, False, True]


def test_knn_rule_breaks_ties_by_id() -> None:
    m = select(0, np.zeros(2), IDS, LAYOUT, NeighbourParams("knn", k=2))
    assert m.tolist() == [True, True, False, False, False]  # 10 m and 20 m away
    tie = np.array([[10.0, 0.0], [0.0, 10.0], [-10.0, 0.0]])
    m = select(0, np.zeros(2), np.array([7, 3, 5]), tie, NeighbourParams("knn", k=2))
    assert m.tolist() == [False, True, True]


def test_gabriel_rule() -> None:
    # agent 2 at (20, 0) is hidden behind agent 1 at (10, 0): 1 lies inside the circle on (0, 2)
    m = select(0, np.zeros(2), IDS, LAYOUT, NeighbourParams("gabriel", range=150.0))
    assert m.tolist() == [True, False, True, False, True]


def test_gabriel_square_has_no_diagonals() -> None:
    sq = np.array([[60.0, 0.0], [0.0, 60.0], [60.0, 60.0]])
    m = select(0, np.zeros(2), np.array([1, 2, 3]), sq, NeighbourParams("gabriel", range=150.0))
    # the diagonal's circle has the other two corners on its boundary, not inside: kept
    assert m.tolist() == [True, True, True]
    # a fifth agent at the centre hides the diagonal; it is on the sides' circles, not inside
    sq2 = np.vstack([sq, [[30.0, 30.0]]])
    m = select(0, np.zeros(2), np.array([1, 2, 3, 4]), sq2, NeighbourParams("gabriel", range=150.0))
    assert m.tolist() == [True, True, False, True]


def test_fixed_rule() -> None:
    p = NeighbourParams("fixed", links=frozenset({(0, 3), (2, 5)}))
    m = select(0, np.zeros(2), IDS, LAYOUT, p)
    assert m.tolist() == [False, False, True, False, False]


def test_offset_on_every_command_is_the_offset_velocity() -> None:
    """Eq. (10) is linear in the commanded spacing: adding b to every link's command adds
    control.offset_velocity(b) to u_i (what the RL environment's rhat_bias action uses)."""
    p = control.ControlParams(mu=50.0)
    me = np.array([3.0, -2.0])
    nbrs = np.array([[70.0, 5.0], [-20.0, 40.0], [10.0, -90.0]])
    r_cmd = np.array([68.0, 55.0, 90.0])
    for b in (-7.5, 0.25, 12.0):
        diff = control.velocity(me, nbrs, r_cmd + b, p) - control.velocity(me, nbrs, r_cmd, p)
        assert np.allclose(control.offset_velocity(me, nbrs, b, p), diff, rtol=1e-9, atol=1e-9)
    assert np.array_equal(control.offset_velocity(me, np.zeros((0, 2)), 5.0, p), np.zeros(2))
    # a positive offset pushes the agent away from a lone neighbour
    assert control.offset_velocity(np.zeros(2), np.array([[50.0, 0.0]]), 5.0, p)[0] < 0


@given(st.integers(1, 20000), st.floats(0.1, 1000.0), st.sampled_from([0.0, 0.3, 0.05, 0.999]))
@settings(max_examples=60, deadline=None)
def test_the_tick_computes_each_links_dither_frequency_as_link_frequencies_does(n: int, omega0: float,
                                                                               spread: float) -> None:
    """A link's dither frequency, computed by the compiled tick as it is born (no n x n table
    kept), is that of :func:`cosim.model.params.link_frequencies`, bit for bit."""
    from cosim.model import tick as K
    from cosim.model.params import link_frequencies

    pa = np.zeros(len(K.Param))
    pa[K.Param.OMEGA0], pa[K.Param.SPREAD], pa[K.Param.N_AGENTS] = omega0, spread, n
    rng = np.random.default_rng(n)
    for me in rng.integers(0, n, size=3).tolist():
        want = link_frequencies(me, n, omega0, spread)
        js = rng.integers(0, n, size=min(n, 50)).tolist()
        got = np.array([K.link_omega(me, j, pa) for j in js])
        assert np.array_equal(got, want[js]), (me, js)
