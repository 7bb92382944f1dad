"""Per-link extremum seekers, as pure step functions.

The state of one link is a small row of floats (:data:`FIELDS`); one step
advances it by ``dt`` given the measured index ``J`` and the measured spacing
``r`` (m). The demodulating dither is ``sin(w t - phi)``, where ``w`` is the
link's dither frequency (rad/s) and ``phi`` the lag of the true spacing behind
the commanded one (0 in the paper). Variants (``variant``):

``classic`` (eq. 11 of the paper)::

    r_hat' = k xi,   xi' = w_l ((J - eta) a sin(w t - phi) - xi),   eta' = w_h (J - eta)

so that on average ``xi ~ (a^2 / 2) J'(r_hat)``.

``newton`` (Newton-based extremum seeking, Ghaffari, Krstic and Nesic 2012): the
same demodulation estimates the gradient ``G ~ J'`` (multiplier ``(2/a) sin``) and
the Hessian ``H ~ J''`` (multiplier ``(16/a^2)(sin^2 - 1/2)``), and
``r_hat' = -k_newton G / min(H, -h_min)``: near the optimum the estimate error
decays at the rate ``k_newton`` (1/s) whatever the curvature of J.

``regress`` (the measured spacing as the excitation): the gradient is the
least-squares slope of J on the spacing, both washed out by the ``w_h`` filter,
``G = cov(J, r) / var(r)`` over the ``w_l`` filter, and
``r_hat' = k (a^2 / 2) G`` (the same gain units as ``classic``). The true
spacing's own motion is the excitation, so the inner loop's attenuation and lag
of the dither do not bias the slope.

``normalised`` (the regress slope, its gain normalised by J's curvature scale):
``r_hat' = k r_lp^2 G / level`` with ``G`` as in ``regress``, ``level`` J low-passed
at ``w_l / 10`` (slow enough that a fade of a second hardly moves it) and ``r_lp``
the low-passed spacing, i.e. ``r_hat`` climbs ``ln J`` against
``ln r`` at the rate ``k`` (1/s): near the optimum the estimate error decays at
``k kappa``, ``kappa = r*^2 |J''(r*)| / J(r*)`` the curvature of ``ln J`` in ``ln r``,
which the step measures on line through ``level`` and ``r_lp`` instead of assuming
a J'' (6.2 for the default channel, 13.1 with r_min = 100 m, 11.5 with snr0 = 1e6,
where J'' itself is 0.41 and 1.5 times the default's). The rate is the same for J
in percent or as printed, and does not fall in J's flat tails, where
``d ln J / d ln r`` tends to the shape exponent (``nu_s = 4`` below r_min).

Every variant keeps ``r_hat`` within ``[rhat_min, rhat_max]`` (no integration
beyond a bound) and limits ``|r_hat'|`` to ``rate_max`` (m/s). With ``k_decay > 0`` (s) the gains fall
as ``1 / (1 + age / k_decay)`` (a stochastic-approximation step size): fast while
far from the optimum, quiet once there, which is what noisy J from packets needs
(the estimate's variance grows with the gain). The clock ``age`` (s) is the link's
life with ``decay_clock = "life"``; with ``"settled"`` it runs only while the link
is near its optimum, in the manner of Kesten's rule (the step shrinks only when
successive gradients disagree): ``settle`` low-passes the sign of the gradient
estimate at ``w_l`` and ``age' = 1 - |settle|``. A link born far from its optimum,
whose gradient keeps one sign, keeps its full gain until it gets there. With
``track > 0`` (1/s), tracking anti-windup pulls ``r_hat`` back towards the
measured spacing (low-passed by the ``w_h`` filter, so not towards the dither)
when they differ by more than ``band`` (m). Where the geometry cannot give a link
the spacing it asks for, its estimate settles instead of winding up; and when J
is measured at the true spacing, a uniform offset of every ``r_hat`` from the
spacings it produces is invisible in J (in a chain, interior agents balance
differences ``r - r_hat``, not the spacings), so a small ``track`` with ``band = 0``
is what ties the estimates to the spacings.

The step knows nothing of the network or of SimPy. :func:`step_row` is the
compiled form the agents use; :func:`step` the array form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import numpy.typing as npt

from cosim.jit import jit

Array = npt.NDArray[np.float64]

class Variant(IntEnum):
    """Codes of the seeker variants (``P_VARIANT``). Every branch on a variant names its
    members: a code that none names is rejected by :func:`step_row` (ValueError), never
    taken for another variant."""

    CLASSIC = 0
    NEWTON = 1
    REGRESS = 2
    NORMALISED = 3
    USER = 4  #: a user's seeker (cosim.model.components), stepped outside the compiled tick

    @property
    def demodulated(self) -> bool:
        """Its gradient estimate is the demodulated ``XI`` (classic, newton), rather than
        the regression slope's ``COV`` (regress, normalised)."""
        return self in _DEMODULATED


_DEMODULATED = frozenset((Variant.CLASSIC, Variant.NEWTON))
#: the built-in variants by name (``esc.variant``); a user's seeker runs as ``Variant.USER``
VARIANTS = {v.name.lower(): int(v) for v in Variant if v is not Variant.USER}
CLASSIC, NEWTON, REGRESS, NORMALISED, USER = (int(v) for v in Variant)
DECAY_CLOCKS = {"life": 0, "settled": 1}


class Field(IntEnum):
    """Columns of a link's state row."""

    R_HAT = 0  #: estimate of the optimal spacing r*, m
    XI = 1  #: demodulated gradient (classic, newton), low-passed
    ETA = 2  #: washout filter of J (its running mean)
    HESS = 3  #: demodulated Hessian (newton)
    R_LP = 4  #: measured spacing, low-passed by the washout filter, m
    COV = 5  #: cov(J, r) of the washed-out signals (regress, normalised)
    VAR = 6  #: var(r) of the washed-out spacing (regress, normalised), m^2
    AGE = 7  #: the decay clock, s
    SETTLE = 8  #: low-passed sign of the gradient estimate (decay_clock = "settled")
    LEVEL = 9  #: J's level, low-passed at w_l / 10 (normalised: what the step divides by)


FIELDS = tuple(f.name.lower() for f in Field)
R_HAT, XI, ETA, HESS, R_LP, COV, VAR, AGE, SETTLE, LEVEL = (int(f) for f in Field)
NE = len(Field)
# parameter vector of step_row
(P_VARIANT, P_A, P_K, P_WL, P_WH, P_LO, P_HI, P_KN, P_HMIN, P_RATE, P_TRACK, P_BAND,
 P_VMIN, P_DECAY, P_CLOCK, P_BLO, P_BHI) = range(17)
NP = 17


@dataclass(frozen=True)
class EscParams:
    omega0: float = 400.0  #: dither frequency, rad/s
    a: float = 0.5  #: dither amplitude, m
    k: float = 55.0  #: integrator gain of classic and regress, m / (s J); of normalised, 1/s
    omega_l: float = 4.0  #: gradient low-pass corner, rad/s
    omega_h: float = 25.0  #: mean (washout) filter corner, rad/s
    rhat_min: float = 1.0  #: m
    rhat_max: float = 450.0  #: m
    variant: str = "classic"
    phase: float = 0.0  #: demodulation lag phi, rad; < 0: from the inner loop (see cosim.sim.agent)
    freq_spread: float = 0.0  #: per-link dither frequencies spread over omega0 (1 +- spread)
    k_newton: float = 1.0  #: Newton rate, 1/s
    h_min: float = 1e-3  #: smallest |Hessian| the Newton step divides by, J / m^2
    rate_max: float = 50.0  #: largest |r_hat'|, m/s
    track: float = 0.0  #: tracking anti-windup gain, 1/s (0 = off)
    band: float = 5.0  #: tracking dead band, m
    k_decay: float = 0.0  #: gains fall as 1 / (1 + age / k_decay), s (0 = constant)
    decay_clock: str = "life"  #: what ``age`` counts: the link's life, or its time near the optimum
    birth_min: float = 0.0  #: a link born closer starts with r_hat = birth_min, m (see born_at)
    birth_max: float = math.inf  #: a link born farther starts with r_hat = birth_max, m
    resume: float = 0.0  #: a link born again within this of its death resumes its estimate, s (see resumed_at)
    inherit: bool = False  #: a link born new starts with r_hat at the median of its agent's sought links' (cosim.model.tick.inherited)

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS and not is_user_name(self.variant):
            raise ValueError(f"esc.variant must be one of {sorted(VARIANTS)}, 'package.module:attribute' or an "
                             f"entry point's name, got {self.variant!r}")
        if self.decay_clock not in DECAY_CLOCKS:
            raise ValueError(f"esc.decay_clock must be one of {sorted(DECAY_CLOCKS)}, got {self.decay_clock!r}")

    @property
    def code(self) -> Variant:
        """The variant's code; :attr:`Variant.USER` for a user's seeker."""
        return Variant(VARIANTS[self.variant]) if self.variant in VARIANTS else Variant.USER

    def dither(self, t: float) -> float:
        """a sin(omega0 t), m, at time ``t`` (s)."""
        return self.a * math.sin(self.omega0 * t)

    def array(self) -> Array:
        """The parameter vector of :func:`step_row`."""
        p = np.zeros(NP)
        p[[P_VARIANT, P_A, P_K, P_WL, P_WH, P_LO, P_HI, P_KN, P_HMIN, P_RATE, P_TRACK, P_BAND,
           P_VMIN, P_DECAY, P_CLOCK, P_BLO, P_BHI]] = (self.code, self.a, self.k, self.omega_l, self.omega_h,
                                         self.rhat_min, self.rhat_max, self.k_newton, self.h_min,
                                         self.rate_max, self.track, self.band,
                                         1e-6 * max(self.a, 1e-3) ** 2, self.k_decay,
                                         DECAY_CLOCKS[self.decay_clock], self.birth_min,
                                         min(self.birth_max, 1e300))
        return p


def is_user_name(name: str) -> bool:
    """Whether ``name`` can name user code: ``"package.module:attribute"`` or an entry
    point's name (no space, no colon), loaded and checked by :mod:`cosim.model.components`."""
    if ":" in name:
        return all(name.partition(":")[::2])
    return bool(name) and not any(c.isspace() for c in name)


@jit
def auto_phase(w: float, bandwidth: float, omega_h: float) -> float:
    """Demodulation lag (rad) for a dither of ``w`` rad/s: the inner loop's lag
    ``atan(w / bandwidth)`` (see :func:`cosim.model.control.bandwidth`) less the washout
    filter's lead ``atan(omega_h / w)``."""
    return math.atan2(w, bandwidth) - math.atan2(omega_h, w)


@jit
def born_row(x: np.ndarray, r: float, j: float) -> None:
    """State of a link born now at measured spacing ``r`` (m) with index ``j`` (SPEC 2.3)."""
    x[R_HAT] = r
    x[XI] = 0.0
    x[ETA] = j
    x[HESS] = 0.0
    x[R_LP] = r
    x[COV] = 0.0
    x[VAR] = 0.0
    x[AGE] = 0.0
    x[SETTLE] = 0.0
    x[LEVEL] = j


@jit
def born_at(x: np.ndarray, r: float, j: float, p: np.ndarray) -> None:
    """:func:`born_row` with the estimate clamped into ``[birth_min, birth_max]``: a
    link born far outside the region where J has a usable slope (J is flat far below
    r_min and far beyond r_x) starts from the clamp, and the formation moves the
    spacing there; the spacing filter still starts at the measured ``r`` (m)."""
    born_row(x, min(max(r, p[P_BLO]), p[P_BHI]), j)
    x[R_LP] = r


@jit
def resumed_at(x: np.ndarray, r: float, j: float) -> None:
    """A link born again soon after it died (a Gabriel witness that came and went, a
    fade): it keeps its estimate ``r_hat`` and its decay clock, its filters start afresh
    at the measured spacing ``r`` (m) and index ``j``, as at a birth."""
    r_hat, age, settle = x[R_HAT], x[AGE], x[SETTLE]
    born_row(x, r_hat, j)
    x[R_LP] = r
    x[AGE] = age
    x[SETTLE] = settle


@jit
def step_row(x: np.ndarray, j: float, r: float, s: float, dt: float, p: np.ndarray, a: float = -1.0) -> None:
    """Advance one link's state ``x`` in place by ``dt`` (s).

    ``j``: measured index; ``r``: measured spacing (m); ``s``: the demodulating
    ``sin(w t - phi)`` (dimensionless); ``a``: the link's own dither amplitude (m,
    :attr:`cosim.model.layout.Slot.A`; < 0: ``p[P_A]``)."""
    variant = int(p[P_VARIANT])
    if variant == USER:
        return  # a user's seeker: stepped by cosim.sim.agent, outside the compiled tick
    demodulated = variant == CLASSIC or variant == NEWTON
    if not (demodulated or variant == REGRESS or variant == NORMALISED):
        raise ValueError("esc step_row: unknown seeker variant code")
    if a < 0.0:
        a = p[P_A]
    wl = p[P_WL]
    wh = p[P_WH]
    hp = j - x[ETA]
    x[ETA] += dt * wh * hp
    hr = r - x[R_LP]
    x[R_LP] += dt * wh * hr
    gain = 1.0 if p[P_DECAY] <= 0.0 else 1.0 / (1.0 + x[AGE] / p[P_DECAY])
    if p[P_CLOCK] > 0.0:
        g = x[XI] if demodulated else x[COV]
        sg = 1.0 if g > 0.0 else (-1.0 if g < 0.0 else 0.0)
        x[SETTLE] += dt * wl * (sg - x[SETTLE])
        x[AGE] += dt * (1.0 - abs(x[SETTLE]))
    else:
        x[AGE] += dt
    if variant == CLASSIC:
        rate = p[P_K] * x[XI]
        x[XI] += dt * wl * (hp * a * s - x[XI])
    elif variant == NEWTON:
        h = x[HESS]
        if h > -p[P_HMIN]:
            h = -p[P_HMIN]
        rate = -p[P_KN] * x[XI] / h
        x[XI] += dt * wl * (hp * (2.0 / a) * s - x[XI])
        x[HESS] += dt * wl * (hp * (16.0 / (a * a)) * (s * s - 0.5) - x[HESS])
    else:  # REGRESS or NORMALISED (checked above)
        v = x[VAR]
        if v < p[P_VMIN]:
            v = p[P_VMIN]
        if variant == REGRESS:
            rate = p[P_K] * 0.5 * a * a * x[COV] / v
        else:
            x[LEVEL] += dt * 0.1 * wl * (j - x[LEVEL])
            rate = p[P_K] * x[R_LP] * x[R_LP] * x[COV] / (v * max(x[LEVEL], 1e-12))
        x[COV] += dt * wl * (hp * hr - x[COV])
        x[VAR] += dt * wl * (hr * hr - x[VAR])
    rate *= gain
    if rate > p[P_RATE]:
        rate = p[P_RATE]
    elif rate < -p[P_RATE]:
        rate = -p[P_RATE]
    rh = x[R_HAT] + dt * rate
    if p[P_TRACK] > 0.0:
        e = rh - x[R_LP]
        if e > p[P_BAND]:
            rh -= dt * p[P_TRACK] * (e - p[P_BAND])
        elif e < -p[P_BAND]:
            rh -= dt * p[P_TRACK] * (e + p[P_BAND])
    if rh < p[P_LO]:
        rh = p[P_LO]
        if x[XI] < 0.0 and variant == CLASSIC:
            x[XI] = 0.0
    elif rh > p[P_HI]:
        rh = p[P_HI]
        if x[XI] > 0.0 and variant == CLASSIC:
            x[XI] = 0.0
    x[R_HAT] = rh


@dataclass(frozen=True)
class EscState:
    """States of several links, one row each (columns :data:`FIELDS`)."""

    rows: Array

    @property
    def r_hat(self) -> Array:
        return self.rows[:, R_HAT]


def born(r: Array, j: Array) -> EscState:
    """States of links born at measured spacings ``r`` (m) with indices ``j``."""
    r = np.asarray(r, dtype=np.float64)
    rows = np.zeros((r.size, NE))
    for q in range(r.size):
        born_row(rows[q], float(r[q]), float(np.asarray(j)[q]))
    return EscState(rows)


def step(state: EscState, j: Array, r: Array, t: float, dt: float, p: EscParams,
         omega: Array | None = None, phase: float | None = None) -> EscState:
    """Advance every link by ``dt`` (s) at time ``t`` (s) given the measured indices
    ``j`` and spacings ``r`` (m); ``omega``: per-link dither frequencies (rad/s,
    default omega0); ``phase``: demodulation lag (rad, default ``p.phase``)."""
    rows = state.rows.copy()
    pa = p.array()
    phi = p.phase if phase is None else phase
    for q in range(rows.shape[0]):
        w = p.omega0 if omega is None else float(omega[q])
        step_row(rows[q], float(j[q]), float(r[q]), math.sin(w * t - phi), dt, pa)
    return EscState(rows)
