"""The agents' bodies in isolation (no SimPy): the double integrator and the unicycle
track a velocity reference as their closed forms say, and never exceed their bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cosim.model.dynamics import (
    DoubleIntegrator,
    Unicycle,
    at_rest,
    damped_gains,
    double_accel,
    unicycle_inputs,
)

DT = 1e-4


def _run(dyn: DoubleIntegrator | Unicycle, u_of_t: object, t_end: float, x0: np.ndarray) -> np.ndarray:
    """Radio position and velocity at every tick, (n + 1, 4)."""
    x = dyn.initial(x0)
    out = [dyn.output(x)]
    for k in range(round(t_end / DT)):
        x = dyn.update(k * DT, x, np.asarray(u_of_t(k * DT)), DT)  # type: ignore[operator]
        out.append(dyn.output(x))
    return np.array(out)


@pytest.mark.parametrize("damping", [0.0, 3.0])
def test_double_integrator_follows_the_critically_damped_response(damping: float) -> None:
    """Unsaturated, from rest, the error to the reference path obeys e'' + k_d e' + k_p e = 0
    (the damping cancelled by the loop) with e(0) = 0, e'(0) = u: critically damped
    (k_d^2 = 4 k_p, w = k_d / 2), e = u t exp(-w t), so x = u t - e and
    v = u - u (1 - w t) exp(-w t)."""
    dyn = DoubleIntegrator(damping=damping, accel_max=1e9, kp=400.0, kd=40.0)
    u = np.array([2.0, -1.0])
    got = _run(dyn, lambda t: u, 0.5, np.array([3.0, 4.0]))
    t = np.arange(got.shape[0]) * DT
    w = 20.0
    e = np.outer(t * np.exp(-w * t), u)
    want_x = np.array([3.0, 4.0]) + np.outer(t, u) - e
    want_v = u - np.outer((1 - w * t) * np.exp(-w * t), u)
    # the command is held over each tick: the error is first order in the tick
    np.testing.assert_allclose(got[:, :2], want_x, atol=2e-4)
    np.testing.assert_allclose(got[:, 2:], want_v, atol=5e-3)
    assert abs(got[-1, 2] - u[0]) < 1e-3  # settled on the reference


def test_double_integrator_at_its_bound_accelerates_at_the_bound() -> None:
    dyn = DoubleIntegrator(damping=0.0, accel_max=5.0, kp=1e4, kd=200.0)
    got = _run(dyn, lambda t: np.array([100.0, 0.0]), 0.2, np.zeros(2))
    t = np.arange(got.shape[0]) * DT
    np.testing.assert_allclose(got[:, 2], 5.0 * t, rtol=1e-9, atol=1e-12)  # a = a_max throughout
    np.testing.assert_allclose(got[:, 0], 2.5 * t * t, rtol=1e-9, atol=1e-12)


finite = st.floats(-1e3, 1e3, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(st.lists(finite, min_size=6, max_size=6), finite, finite, st.floats(0.0, 50.0),
       st.floats(0.1, 100.0), st.floats(1e-4, 0.05))
def test_double_integrator_never_exceeds_its_acceleration(x: list[float], ux: float, uy: float, c: float,
                                                         amax: float, dt: float) -> None:
    dyn = DoubleIntegrator(damping=c, accel_max=amax, kp=2500.0, kd=100.0)
    x0 = np.array(x)
    ax, ay, _ = double_accel(x0, np.array([ux, uy]), dyn.p)
    assert math.hypot(ax, ay) <= amax * (1 + 1e-12)
    x1 = dyn.update(0.0, x0, np.array([ux, uy]), dt)
    # what the plant did: v' = v e^{-c dt} + a g, g = (1 - e^{-c dt}) / c (dt without damping)
    gain = damped_gains(c, dt)[0]
    assert gain == pytest.approx(dt if c * dt < 1e-9 else -math.expm1(-c * dt) / c, rel=1e-9)
    dv = x1[2:4] - x0[2:4] * math.exp(-c * dt)
    assert np.hypot(*dv) <= amax * gain * (1 + 1e-9) + 1e-9


def test_unicycle_goes_straight_at_the_reference() -> None:
    """Unsaturated, the point ahead of the axle moves with the reference: p = p0 + u t."""
    dyn = Unicycle(speed_max=100.0, turn_max=100.0, offset=0.5, heading=1.0)  # heading 57 deg off
    u = np.array([3.0, 0.0])
    got = _run(dyn, lambda t: u, 1.0, np.array([1.0, 2.0]))
    t = np.arange(got.shape[0]) * DT
    np.testing.assert_allclose(got[:, :2], np.array([1.0, 2.0]) + np.outer(t, u), atol=2e-3)
    np.testing.assert_allclose(got[1:, 2:], np.tile(u, (got.shape[0] - 1, 1)), atol=1e-2)


def test_unicycle_follows_a_constant_turn() -> None:
    """A reference of constant speed V turning at W: p = p0 + (V / W) (sin W t, 1 - cos W t)."""
    dyn = Unicycle(speed_max=100.0, turn_max=100.0, offset=0.3, heading=0.0)
    v, w = 4.0, 2.0
    got = _run(dyn, lambda t: v * np.array([math.cos(w * t), math.sin(w * t)]), 2.0, np.zeros(2))
    t = np.arange(got.shape[0]) * DT
    want = np.column_stack([v / w * np.sin(w * t), v / w * (1 - np.cos(w * t))])
    np.testing.assert_allclose(got[:, :2], want, atol=3e-3)
    # the axle turns at W with the point, at the speed sqrt(V^2 - (l W)^2) that leaves the point
    # its lateral l W: on the circle of radius sqrt((V/W)^2 - l^2) about the same centre
    x = dyn.initial(np.zeros(2))
    for k in range(round(2.0 / DT)):
        x = dyn.update(k * DT, x, v * np.array([math.cos(w * k * DT), math.sin(w * k * DT)]), DT)
    assert abs(math.hypot(x[0] - 0.0, x[1] - v / w) - math.sqrt((v / w) ** 2 - 0.3**2)) < 3e-3


@settings(max_examples=300, deadline=None)
@given(finite, finite, st.floats(-10.0, 10.0), finite, finite, st.floats(0.01, 50.0), st.floats(0.01, 20.0),
       st.floats(0.01, 5.0), st.floats(1e-4, 0.05))
def test_unicycle_never_exceeds_its_speed_and_turn_rate(ax: float, ay: float, th: float, ux: float, uy: float,
                                                        vmax: float, wmax: float, ell: float, dt: float) -> None:
    dyn = Unicycle(speed_max=vmax, turn_max=wmax, offset=ell)
    x0 = np.array([ax, ay, th, 0.0, 0.0])
    v, w = unicycle_inputs(x0, np.array([ux, uy]), dyn.p)
    assert abs(v) <= vmax and abs(w) <= wmax
    x1 = dyn.update(0.0, x0, np.array([ux, uy]), dt)
    assert abs(x1[3]) <= vmax and abs(x1[4]) <= wmax
    ulp = 1e-12 * (1.0 + abs(ax) + abs(ay))  # the rounding of the new position
    assert math.hypot(x1[0] - ax, x1[1] - ay) <= vmax * dt * (1 + 1e-9) + ulp  # the axle moved at most v_max dt
    assert abs(x1[2] - th) <= wmax * dt * (1 + 1e-9)


def test_a_restart_stops_the_body_where_it_is() -> None:
    dyn = Unicycle(heading=0.4)
    x = dyn.initial(np.array([5.0, 6.0]))
    for k in range(100):
        x = dyn.update(k * 1e-3, x, np.array([3.0, 1.0]), 1e-3)
    y = at_rest(dyn, x)
    assert dyn.output(y)[:2] == pytest.approx(dyn.output(x)[:2]) and dyn.output(y)[2:] == (0.0, 0.0)
    assert y[2] == x[2]  # the heading kept


@pytest.mark.parametrize("bad", [{"accel_max": 0.0}, {"kp": -1.0}, {"kd": 0.0}, {"damping": -0.1}])
def test_bad_double_parameters_are_refused_by_name(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError, match=f"agent.double.{next(iter(bad))}"):
        DoubleIntegrator(**bad)
