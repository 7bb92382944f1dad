"""An agent's body: how the velocity command of its formation controller moves it.

Every dynamics has one small interface (:class:`Dynamics`, the discrete-time form of
python-control's ``update(t, x, u, params)``): a state vector ``x`` (float64), built by
:meth:`~Dynamics.initial` from the agent's start position; ``update(t, x, u, dt)``, the
state one control tick ``dt`` (s) later when the velocity command ``u`` (m/s, held over
the tick) acts from time ``t`` (s); ``output(x)``, the position (m) its radio and its
beacons report and its velocity (m/s). Parameters are frozen at construction.

* ``single`` (the paper's, the default): ``x' = u``. It is not a class here: the agents'
  compiled tick integrates it inline, exactly as it always has (:mod:`cosim.sim.agent`).
* ``double`` (:class:`DoubleIntegrator`): ``x'' = a - c x'`` (damping ``c``, 1/s) with
  ``|a| <= a_max``; ``u`` is a velocity reference tracked by a PD loop on the error to the
  reference path, ``e = integral (u - v) dt``: ``a = k_p e + k_d (u - v) + c v``
  (the damping cancelled by its measured velocity), so that unsaturated
  ``e'' + k_d e' + k_p e = 0``; while ``a`` is saturated ``e`` stops integrating
  (conditional anti-windup).
* ``3d`` (:class:`Body3D`), a body in space (``scenario.dimensions = 3``): the double
  integrator of ``double`` in three axes, ``x'' = f - g e_z - c x'``, under gravity ``g``
  (m/s^2, along -z) and a bounded thrust ``|f| <= f_max`` (m/s^2, thrust per unit mass):
  the same PD loop, ``f = g e_z + a`` with ``a = k_p e + k_d (u - v) + c v``. Beyond the
  bound the vertical channel comes first, as a drone's altitude hold: ``a_z`` is cut to
  ``+-(f_max - g)`` (the same either way, so that a cut never biases the altitude) and
  the horizontal ``(a_x, a_y)`` to the thrust left, ``sqrt(f_max^2 - f_z^2)``, along its
  direction; ``e`` stops integrating meanwhile, as in ``double``. Its
  state is ``(px, py, pz, vx, vy, vz, ex, ey, ez)``, its ``output`` six numbers
  ``(px, py, pz, vx, vy, vz)``.
* ``unicycle`` (:class:`Unicycle`): ``x' = v cos th, y' = v sin th, th' = w`` with
  ``|v| <= v_max``, ``|w| <= w_max``; the radio sits at the point ``l`` ahead of the axle,
  ``p = (x, y) + l (cos th, sin th)``, and ``u`` is tracked by feedback linearisation of
  that point, ``(v, l w) = R(-th) u``: unsaturated, ``p' = u`` exactly (held over a tick,
  to first order in the tick).

Between ticks the command is held and the plant integrated exactly (the damped double
integrator and the unicycle's arc have closed forms), so the error of a run is that of
the sampled controller alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from cosim.jit import jit

Array = npt.NDArray[np.float64]


@runtime_checkable
class Dynamics(Protocol):
    """What the agent asks of its body (see the module's docstring)."""

    def initial(self, position: Array) -> Array:
        """The state at rest with the radio at ``position`` (2,), m."""
        ...

    def update(self, t: float, x: Array, u: Array, dt: float) -> Array:
        """The state ``dt`` (s) after ``t`` (s) with velocity command ``u`` (2,), m/s."""
        ...

    def output(self, x: Array) -> tuple[float, ...]:
        """Position (m) and velocity (m/s) of the radio: ``(px, py, vx, vy)``, or in space
        ``(px, py, pz, vx, vy, vz)``."""
        ...


# -- double integrator ---------------------------------------------------------------
@jit
def double_accel(x: np.ndarray, u: np.ndarray, p: np.ndarray) -> tuple[float, float, bool]:
    """The PD loop's acceleration (m/s^2) in state ``x = (px, py, vx, vy, ex, ey)`` for the
    reference ``u``, and whether it was cut to ``a_max``; ``p = (c, a_max, k_p, k_d)``."""
    c, amax, kp, kd = p[0], p[1], p[2], p[3]
    ax = kp * x[4] + kd * (u[0] - x[2]) + c * x[2]
    ay = kp * x[5] + kd * (u[1] - x[3]) + c * x[3]
    n = math.sqrt(ax * ax + ay * ay)
    if n > amax:
        return ax * amax / n, ay * amax / n, True
    return ax, ay, False


@jit
def damped_gains(c: float, dt: float) -> tuple[float, float]:
    """``(g, h)`` of the damped plant over ``dt`` (s) with a held acceleration ``a``:
    ``v' = v exp(-c dt) + a g`` and ``x' = x + v g + a h``; ``g = (1 - exp(-c dt)) / c``
    (s), ``h = (dt - g) / c`` (s^2), their series for small ``c dt`` (``dt``, ``dt^2 / 2``
    at ``c = 0``)."""
    cd = c * dt
    if cd < 1e-6:
        return dt * (1.0 - 0.5 * cd), 0.5 * dt * dt * (1.0 - cd / 3.0)
    g = -math.expm1(-cd) / c
    return g, (dt - g) / c


@jit
def double_update(x: np.ndarray, u: np.ndarray, dt: float, p: np.ndarray) -> np.ndarray:
    """One tick of :class:`DoubleIntegrator`: the acceleration held over ``dt`` (s), the
    damped plant integrated exactly."""
    ax, ay, cut = double_accel(x, u, p)
    g, h = damped_gains(p[0], dt)
    e = math.exp(-p[0] * dt)
    out = np.empty(6)
    for k in range(2):
        a = ax if k == 0 else ay
        v = x[2 + k]
        out[2 + k] = v * e + a * g
        out[k] = x[k] + v * g + a * h
        out[4 + k] = x[4 + k] if cut else x[4 + k] + u[k] * dt - (out[k] - x[k])
    return out


@dataclass(frozen=True)
class DoubleIntegrator:
    """Double integrator with damping and an acceleration bound, its velocity reference
    tracked by a PD loop (the module's docstring). Defaults: a critically damped loop
    at 50 rad/s, faster than the formation's (about ``2 mu / (1 + |N_i|)``)."""

    damping: float = 1.0  #: c, 1/s
    accel_max: float = 100.0  #: a_max, m/s^2
    kp: float = 2500.0  #: k_p, 1/s^2
    kd: float = 100.0  #: k_d, 1/s

    def __post_init__(self) -> None:
        for name in ("accel_max", "kp", "kd"):
            if not getattr(self, name) > 0:
                raise ValueError(f"agent.double.{name} must be > 0, got {getattr(self, name)!r}")
        if not self.damping >= 0:
            raise ValueError(f"agent.double.damping must be >= 0, got {self.damping!r}")

    @property
    def p(self) -> Array:
        return np.array([self.damping, self.accel_max, self.kp, self.kd])

    def initial(self, position: Array) -> Array:
        return np.array([float(position[0]), float(position[1]), 0.0, 0.0, 0.0, 0.0])

    def update(self, t: float, x: Array, u: Array, dt: float) -> Array:
        return np.asarray(double_update(x, u, dt, self.p))

    def output(self, x: Array) -> tuple[float, float, float, float]:
        return float(x[0]), float(x[1]), float(x[2]), float(x[3])


# -- a body in space -----------------------------------------------------------------
@jit
def thrust_3d(x: np.ndarray, u: np.ndarray, p: np.ndarray) -> tuple[float, float, float, bool]:
    """The PD loop's thrust per unit mass (m/s^2) in state ``x = (p, v, e)`` (each (3,))
    for the velocity reference ``u`` (3,), gravity cancelled, and whether it was cut to
    ``f_max`` (the vertical channel first: the module's docstring);
    ``p = (c, f_max, k_p, k_d, g)``, ``g < f_max``."""
    c, fmax, kp, kd, grav = p[0], p[1], p[2], p[3], p[4]
    ax = kp * x[6] + kd * (u[0] - x[3]) + c * x[3]
    ay = kp * x[7] + kd * (u[1] - x[4]) + c * x[4]
    az = kp * x[8] + kd * (u[2] - x[5]) + c * x[5]
    fz = az + grav
    if math.sqrt(ax * ax + ay * ay + fz * fz) <= fmax:
        return ax, ay, fz, False
    climb = fmax - grav
    fz = grav + min(max(az, -climb), climb)
    left = math.sqrt(max(fmax * fmax - fz * fz, 0.0))
    h = math.sqrt(ax * ax + ay * ay)
    if h > left:
        return ax * left / h, ay * left / h, fz, True
    return ax, ay, fz, True


@jit
def body_3d_update(x: np.ndarray, u: np.ndarray, dt: float, p: np.ndarray) -> np.ndarray:
    """One tick of :class:`Body3D`: the thrust held over ``dt`` (s), the damped plant under
    gravity integrated exactly (:func:`damped_gains`)."""
    fx, fy, fz, cut = thrust_3d(x, u, p)
    g, h = damped_gains(p[0], dt)
    e = math.exp(-p[0] * dt)
    out = np.empty(9)
    for k in range(3):
        a = fx if k == 0 else (fy if k == 1 else fz - p[4])
        v = x[3 + k]
        out[3 + k] = v * e + a * g
        out[k] = x[k] + v * g + a * h
        out[6 + k] = x[6 + k] if cut else x[6 + k] + u[k] * dt - (out[k] - x[k])
    return out


@dataclass(frozen=True)
class Body3D:
    """A body in space (a drone): the double integrator of :class:`DoubleIntegrator` in three
    axes under gravity, its thrust bounded (the module's docstring). Defaults: the PD loop
    of ``double``, a thrust of at most 2 g (a hover at half throttle). Unsaturated, without
    gravity, it is ``double`` in each axis (the same operations)."""

    damping: float = 1.0  #: c, 1/s
    thrust_max: float = 19.62  #: f_max, largest |thrust| per unit mass, m/s^2 (> gravity, or it cannot hover)
    gravity: float = 9.81  #: g, m/s^2 (along -z; 0: a body in free space)
    kp: float = 2500.0  #: k_p, 1/s^2
    kd: float = 100.0  #: k_d, 1/s

    def __post_init__(self) -> None:
        for name in ("thrust_max", "kp", "kd"):
            if not getattr(self, name) > 0:
                raise ValueError(f"agent.3d.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("damping", "gravity"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"agent.3d.{name} must be >= 0, got {getattr(self, name)!r}")
        if not self.thrust_max > self.gravity:
            raise ValueError(f"agent.3d.thrust_max must be > agent.3d.gravity ({self.gravity!r} m/s^2) "
                             f"for the body to hover, got {self.thrust_max!r}")

    @property
    def p(self) -> Array:
        return np.array([self.damping, self.thrust_max, self.kp, self.kd, self.gravity])

    def initial(self, position: Array) -> Array:
        """At rest (hovering) at ``position`` (3,), m."""
        if len(position) != 3:
            raise ValueError(f"agent.dynamics '3d' needs positions in space (x, y, z), got {list(position)!r}")
        x = np.zeros(9)
        x[:3] = [float(c) for c in position]
        return x

    def update(self, t: float, x: Array, u: Array, dt: float) -> Array:
        return np.asarray(body_3d_update(x, u, dt, self.p))

    def output(self, x: Array) -> tuple[float, ...]:
        return tuple(float(c) for c in x[:6])


# -- unicycle ------------------------------------------------------------------------
@jit
def unicycle_inputs(x: np.ndarray, u: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    """Speed (m/s) and turn rate (rad/s) that move the offset point with ``u``, cut to
    their bounds; ``x = (ax, ay, th, v, w)``, ``p = (l, v_max, w_max)``."""
    c, s = math.cos(x[2]), math.sin(x[2])
    v = c * u[0] + s * u[1]
    w = (-s * u[0] + c * u[1]) / p[0]
    return min(max(v, -p[1]), p[1]), min(max(w, -p[2]), p[2])


@jit
def unicycle_update(x: np.ndarray, u: np.ndarray, dt: float, p: np.ndarray) -> np.ndarray:
    """One tick of :class:`Unicycle`: the inputs held over ``dt`` (s), the arc exact."""
    v, w = unicycle_inputs(x, u, p)
    th = x[2]
    out = np.empty(5)
    if abs(w * dt) > 1e-9:
        out[0] = x[0] + v / w * (math.sin(th + w * dt) - math.sin(th))
        out[1] = x[1] - v / w * (math.cos(th + w * dt) - math.cos(th))
    else:
        out[0] = x[0] + v * dt * math.cos(th + 0.5 * w * dt)
        out[1] = x[1] + v * dt * math.sin(th + 0.5 * w * dt)
    out[2] = th + w * dt
    out[3] = v
    out[4] = w
    return out


@dataclass(frozen=True)
class Unicycle:
    """Unicycle with speed and turn-rate bounds, driven through the point ``offset``
    ahead of its axle, where its radio is (the module's docstring)."""

    speed_max: float = 30.0  #: v_max, m/s
    turn_max: float = 2 * math.pi  #: w_max, rad/s
    offset: float = 1.0  #: l, m
    heading: float = 0.0  #: heading at the start, rad

    def __post_init__(self) -> None:
        for name in ("speed_max", "turn_max", "offset"):
            if not getattr(self, name) > 0:
                raise ValueError(f"agent.unicycle.{name} must be > 0, got {getattr(self, name)!r}")
        if not math.isfinite(self.heading):
            raise ValueError(f"agent.unicycle.heading must be finite, got {self.heading!r}")

    @property
    def p(self) -> Array:
        return np.array([self.offset, self.speed_max, self.turn_max])

    def initial(self, position: Array) -> Array:
        th = self.heading
        return np.array([float(position[0]) - self.offset * math.cos(th),
                         float(position[1]) - self.offset * math.sin(th), th, 0.0, 0.0])

    def update(self, t: float, x: Array, u: Array, dt: float) -> Array:
        return np.asarray(unicycle_update(x, u, dt, self.p))

    def output(self, x: Array) -> tuple[float, float, float, float]:
        c, s, ell, v, w = math.cos(x[2]), math.sin(x[2]), self.offset, float(x[3]), float(x[4])
        return float(x[0]) + ell * c, float(x[1]) + ell * s, v * c - ell * w * s, v * s + ell * w * c


def at_rest(dyn: Dynamics, x: Array) -> Array:
    """``x`` stopped where it is (an agent's restart after a crash): the state
    :meth:`~Dynamics.initial` gives at its radio's position, the unicycle's heading kept."""
    out = dyn.output(x)
    position = np.array(out[:len(out) // 2])  # (px, py) or, in space, (px, py, pz)
    if isinstance(dyn, Unicycle):
        return Unicycle(dyn.speed_max, dyn.turn_max, dyn.offset, float(x[2])).initial(position)
    return dyn.initial(position)
