"""Extremum-seeker variants on a single link with a known J (issue: measured ESC)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.model import esc


def bump(width: float):
    """J with its maximum 100 at 70 m; curvature J''(70) = -200 / width^2."""
    return lambda r: 100.0 * math.exp(-(((r - 70.0) / width) ** 2))


def run_link(p: esc.EscParams, j, r0: float, seconds: float, spacing=None,
             lag: float = 0.0) -> np.ndarray:
    """One link: the measured spacing is r_hat + the dither lagged by ``lag`` (rad)
    (or ``spacing(r_hat, lagged dither)``), J is measured there, and the seeker
    demodulates with sin(w t - p.phase); returns r_hat every 0.1 s."""
    dt = 1e-3
    pa = p.array()
    x = np.zeros(esc.NE)
    esc.born_row(x, r0, j(r0))
    out = []
    for k in range(round(seconds / dt)):
        t = k * dt
        d = p.a * math.sin(p.omega0 * t - lag)
        r = x[esc.R_HAT] + d if spacing is None else spacing(x[esc.R_HAT], d)
        esc.step_row(x, j(r), r, math.sin(p.omega0 * t - p.phase), dt, pa)
        if k % 100 == 0:
            out.append(x[esc.R_HAT])
    return np.array(out)


VARIANTS = {
    "classic": esc.EscParams(omega0=50.0, a=1.0, k=50.0),
    "newton": esc.EscParams(omega0=50.0, a=1.0, variant="newton", k_newton=1.0, omega_l=4.0),
    "regress": esc.EscParams(omega0=50.0, a=1.0, variant="regress", k=50.0),
}


@pytest.mark.parametrize("variant", sorted(VARIANTS))
@pytest.mark.parametrize("r0", [45.0, 95.0])
def test_each_variant_climbs_from_both_sides(variant: str, r0: float) -> None:
    r = run_link(VARIANTS[variant], bump(30.0), r0, 30.0)
    assert abs(r[-1] - 70.0) < 0.5, r[-1]
    # and it went the right way from the start
    assert (r[20] - r0) * (70.0 - r0) > 0


def settle_time(r: np.ndarray, start: float, frac: float = 0.2) -> float:
    """Seconds until the error first falls below ``frac`` of its initial value."""
    err = np.abs(r - 70.0)
    k = np.flatnonzero(err < frac * abs(start - 70.0))
    return float(k[0]) * 0.1 if k.size else math.inf


def test_newton_rate_does_not_depend_on_curvature() -> None:
    """Within 25 % when J's curvature changes 4x (classic: about 4x slower)."""
    p = VARIANTS["newton"]
    t_wide = settle_time(run_link(p, bump(30.0), 62.0, 20.0), 62.0)
    t_narrow = settle_time(run_link(p, bump(15.0), 62.0, 20.0), 62.0)
    assert math.isfinite(t_wide) and math.isfinite(t_narrow)
    assert abs(t_wide - t_narrow) / t_wide < 0.25, (t_wide, t_narrow)
    c = esc.EscParams(omega0=50.0, a=1.0, k=5.0)
    c_wide = settle_time(run_link(c, bump(30.0), 62.0, 40.0), 62.0)
    c_narrow = settle_time(run_link(c, bump(15.0), 62.0, 40.0), 62.0)
    assert c_wide > 2.5 * c_narrow  # the gradient variant's rate scales with curvature


def test_phase_compensation_recovers_a_lagged_spacing() -> None:
    """The spacing follows the command through a lag that, with the washout's lead
    atan(omega_h / w), leaves J 90 deg behind the demodulator: sin(w t) does not
    climb, sin(w t - phi) with phi = lag - atan(omega_h / w) does."""
    lead = math.atan2(25.0, 50.0)
    lag = math.pi / 2 + lead
    p0 = esc.EscParams(omega0=50.0, a=1.0, k=5.0)
    p1 = esc.EscParams(omega0=50.0, a=1.0, k=5.0, phase=lag - lead)
    j = bump(30.0)
    # measured spacing: r_hat plus the dither, lagged by `lag` (the demodulator of p1 knows it)
    def lagged(r_hat: float, d_lag: float) -> float:
        return r_hat + d_lag

    r_plain = run_link(p0, j, 50.0, 10.0, spacing=lagged, lag=lag)
    r_comp = run_link(p1, j, 50.0, 10.0, spacing=lagged, lag=lag)
    assert abs(r_comp[-1] - 70.0) < 1.0
    assert r_plain[-1] - 50.0 < 0.2 * (r_comp[-1] - 50.0)


def test_anti_windup_on_an_infeasible_link() -> None:
    """The spacing cannot follow the estimate (held at 40 m while J peaks at 70 m):
    without tracking the estimate winds up to its bound; with it, it settles where
    the pull back (gain 2/s beyond a 5 m band) balances the gradient, ~30 m above."""
    held = lambda r_hat, d: 40.0 + d  # noqa: E731 - the plant ignores r_hat
    free = esc.EscParams(omega0=50.0, a=1.0, k=50.0, rhat_max=300.0)
    r = run_link(free, bump(30.0), 40.0, 30.0, spacing=held)
    assert r[-1] == 300.0
    tracked = esc.EscParams(omega0=50.0, a=1.0, k=50.0, rhat_max=300.0, track=2.0, band=5.0)
    r = run_link(tracked, bump(30.0), 40.0, 30.0, spacing=held)
    assert 45.0 < r[-1] < 100.0
    assert abs(r[-1] - r[-50]) < 0.5  # settled over the last 5 s


def test_gain_decay_quietens_the_estimate() -> None:
    """With noisy J, the estimate's spread shrinks when the gain decays."""
    rng = np.random.default_rng(7)
    j0 = bump(30.0)

    def noisy(r: float) -> float:
        return j0(r) + 20.0 * rng.standard_normal()

    base = esc.EscParams(omega0=50.0, a=1.0, k=20.0)
    decayed = esc.EscParams(omega0=50.0, a=1.0, k=20.0, k_decay=2.0)
    spread = []
    for p in (base, decayed):
        r = run_link(p, noisy, 70.0, 30.0)
        spread.append(np.std(r[-100:]))
    assert spread[1] < 0.5 * spread[0], spread


def test_array_step_matches_row_step() -> None:
    p = VARIANTS["newton"]
    s = esc.born(np.array([50.0, 90.0]), np.array([1.0, 2.0]))
    s2 = esc.step(s, np.array([3.0, 4.0]), np.array([50.5, 89.0]), 0.01, 1e-3, p)
    for q in range(2):
        row = s.rows[q].copy()
        esc.step_row(row, [3.0, 4.0][q], [50.5, 89.0][q], math.sin(p.omega0 * 0.01), 1e-3, p.array())
        assert np.array_equal(row, s2.rows[q])


def test_unknown_variant_is_refused() -> None:
    with pytest.raises(ValueError, match=r"esc\.variant"):
        esc.EscParams(variant="bayes ian")  # neither built in nor a name of user code


def ages(p: esc.EscParams, j, r0: float, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """One link as in :func:`run_link`, no lag: (r_hat, age) every 0.1 s."""
    dt = 1e-3
    pa = p.array()
    x = np.zeros(esc.NE)
    esc.born_row(x, r0, j(r0))
    r_hat, age = [], []
    for k in range(round(seconds / dt)):
        t = k * dt
        r = x[esc.R_HAT] + p.a * math.sin(p.omega0 * t)
        esc.step_row(x, j(r), r, math.sin(p.omega0 * t), dt, pa)
        if k % 100 == 0:
            r_hat.append(x[esc.R_HAT])
            age.append(x[esc.AGE])
    return np.array(r_hat), np.array(age)


def test_settled_decay_clock_keeps_the_gain_of_a_link_born_far_away() -> None:
    """k_decay = 1 s from 130 m on a wide bump: counted over the link's life the gain
    falls so fast that the link is still beyond 90 m after 40 s; counted only while
    settled, the clock stands still during the climb (its gradient keeps one sign),
    the link arrives (error within 20 %) in under 10 s, and once there the clock runs
    (>= 0.8 s per s: the gain then decays as before)."""
    base = dict(omega0=50.0, a=1.0, k=20.0, k_decay=1.0)
    life = esc.EscParams(**base)
    settled = esc.EscParams(**base, decay_clock="settled")
    r_life, age_life = ages(life, bump(60.0), 130.0, 40.0)
    r_set, age_set = ages(settled, bump(60.0), 130.0, 40.0)
    t_life, t_set = settle_time(r_life, 130.0), settle_time(r_set, 130.0)
    assert t_set < 10.0 and r_life[-1] > 90.0, (t_set, t_life, r_life[-1])
    np.testing.assert_allclose(age_life[-1], 39.9, atol=0.01)  # the life clock is plain time
    k_arrive = round(t_set / 0.1)
    assert age_set[k_arrive] < 0.3 * t_set, (age_set[k_arrive], t_set)
    assert abs(r_set[-1] - 70.0) < 0.1
    assert (age_set[-1] - age_set[-101]) / 10.0 >= 0.8, age_set[-101:]


def test_decay_clock_is_validated() -> None:
    with pytest.raises(ValueError, match="decay_clock"):
        esc.EscParams(decay_clock="wall")


def test_born_at_clamps_the_estimate_not_the_spacing_filter() -> None:
    p = esc.EscParams(birth_min=50.0, birth_max=150.0).array()
    for r, want in ((5.0, 50.0), (90.0, 90.0), (400.0, 150.0)):
        x = np.zeros(esc.NE)
        esc.born_at(x, r, 3.0, p)
        assert x[esc.R_HAT] == want and x[esc.R_LP] == r and x[esc.ETA] == 3.0
    x = np.zeros(esc.NE)
    esc.born_at(x, 5.0, 0.0, esc.EscParams().array())  # no clamp by default (SPEC 2.3)
    assert x[esc.R_HAT] == 5.0


def _born_5_m_apart(sets: list[str]) -> dict:
    from cosim import config
    from cosim.sim.kernel import Simulation

    cfg = config.resolve({"scenario": {"name": "custom", "positions": [[0.0, 0.0], [5.0, 0.0]]},
                          "neighbours": {"rule": "fixed", "links": [[0, 1]]}},
                         ["sim.duration=3", "sim.sample_interval=0.5", 'esc.j_source="oracle"', *sets])
    sim = Simulation(cfg)
    try:
        return sim.run().summary
    finally:
        sim.close()


@pytest.mark.parametrize("clamp", [False, True])
def test_a_link_born_in_the_flat_tail_of_j(clamp: bool) -> None:
    """Two agents born 5 m apart, oracle J, the classic seeker (measured-2026): J's slope
    there is ~1e-3 of its slope near r*, so a seeker starting at r_hat = 5 m barely
    moves in 3 s; clamped into [r_min, r_x] it starts at 50 m, the formation opens and
    the seeker finds r*."""
    s = _born_5_m_apart(['esc.tuning="measured-2026"', f"esc.birth_clamp={str(clamp).lower()}"])
    if clamp:
        assert abs(s["spacing_median"] / s["r_star"] - 1.0) < 0.1, s["spacing_median"]
    else:
        assert s["spacing_max"] < 20.0, s["spacing_max"]


def test_the_normalised_seeker_leaves_the_flat_tail_without_a_clamp() -> None:
    """The same link with the default tuning: ``d ln J / d ln r`` is about nu_s = 4 in the
    tail however flat J is there, so the estimate climbs at up to the rate limit (10 m/s)."""
    s = _born_5_m_apart([])
    assert s["spacing_max"] > 15.0, s["spacing_max"]


NORMALISED = esc.EscParams(omega0=50.0, a=1.0, variant="normalised", k=0.3, omega_l=20.0, omega_h=12.5)


@pytest.mark.parametrize("r0", [45.0, 95.0])
def test_normalised_climbs_from_both_sides(r0: float) -> None:
    r = run_link(NORMALISED, bump(30.0), r0, 20.0)
    assert abs(r[-1] - 70.0) < 0.5, r[-1]
    assert (r[20] - r0) * (70.0 - r0) > 0


def test_normalised_rate_ignores_the_scale_of_j_and_of_the_spacing() -> None:
    """The normalised step climbs ln J against ln r: J 100 times smaller gives the same
    estimates (to rounding); J stretched twice as wide about twice the spacing (J'' 8
    times smaller at its optimum) settles as fast, within 25 %, where classic takes
    several times longer."""
    a = run_link(NORMALISED, bump(30.0), 62.0, 10.0)
    b = run_link(NORMALISED, lambda r: 0.01 * bump(30.0)(r), 62.0, 10.0)
    np.testing.assert_allclose(a, b, rtol=1e-9)

    def stretched(r: float) -> float:
        return bump(30.0)(r / 2.0)

    def settle(p: esc.EscParams, j, r0: float, opt: float, seconds: float) -> float:
        err = np.abs(run_link(p, j, r0, seconds) - opt)
        k = np.flatnonzero(err < 0.2 * abs(r0 - opt))
        return float(k[0]) * 0.1 if k.size else math.inf

    t1 = settle(NORMALISED, bump(30.0), 62.0, 70.0, 20.0)
    t2 = settle(NORMALISED, stretched, 124.0, 140.0, 20.0)
    assert math.isfinite(t1) and abs(t2 - t1) / t1 < 0.25, (t1, t2)
    c = esc.EscParams(omega0=50.0, a=1.0, k=5.0)
    assert settle(c, stretched, 124.0, 140.0, 80.0) > 3.0 * settle(c, bump(30.0), 62.0, 70.0, 80.0)
