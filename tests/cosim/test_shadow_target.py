"""The optimum a link's seeker can see under shadowing (cosim.sim.shadow_target): J
averaged over the dither's swing (a semicircle) and over the places of the last 2 s."""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt
import pytest
from scipy.optimize import brentq
from scipy.special import jn_zeros

from cosim import config
from cosim.sim import shadow_target as st
from radios import ShadowField, Shadowing
from radios.channel import ChannelParams, shape

CH = ChannelParams()
X = np.arange(st.GRID_M[0], st.GRID_M[1] + st.STEP_M / 2, st.STEP_M)


def _spacing_field(fn):  # type: ignore[no-untyped-def]
    """A hand-made field: S (dB) a function of the link's spacing only."""
    def db(i: npt.NDArray[np.int64], j: npt.NDArray[np.int64], pa: npt.NDArray[np.float64],
           pb: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return np.asarray(fn(np.linalg.norm(pa - pb, axis=1)), dtype=np.float64)
    return db


def _line(db, a: float) -> float:  # type: ignore[no-untyped-def]
    pi, pj = np.array([[10.0, -3.0]]), np.array([[80.0, 20.0]])
    s = st.line_shadow(db, np.array([0]), np.array([1]), pi, pj, X)
    return float(st.seen_optima(CH, s, X, a)[0])


def _demodulated_zero(ch: ChannelParams, a: float, s_db=lambda x: 0.0 * x) -> float:  # type: ignore[no-untyped-def]
    """Where the seeker stops, from its own law: the zero of <J_S(r + a sin th) sin th>_th,
    J_S(x) = J(x) with the outage of snr0 10^(S(x)/10)."""
    th = np.linspace(0.0, 2.0 * np.pi, 4096, endpoint=False)

    def g(r: float) -> float:
        x = r + a * np.sin(th)
        j = shape(x, ch) * np.exp(-ch.outage_coeff * x ** ch.nu_p * 10.0 ** (-s_db(x) / 10.0))
        return float(np.mean(j * np.sin(th)))
    return float(brentq(g, 60.0, 78.0, xtol=1e-9))


def test_without_shadowing_the_target_is_where_the_dithered_seeker_stops() -> None:
    field = ShadowField(Shadowing(sigma_db=0.0), 3, 2)
    seen = _line(field.db, 3.0)
    assert seen == pytest.approx(_demodulated_zero(CH, 3.0), abs=0.01)
    assert abs(seen - CH.r_star) / CH.r_star < 0.002  # the swing's bias: +0.1 m
    assert _line(field.db, 0.0) == pytest.approx(CH.r_star, abs=0.01)  # no swing: r* itself


@pytest.mark.parametrize("s_db", [-6.0, 2.5, 8.0])
def test_a_constant_shadow_gives_the_links_own_optimum(s_db: float) -> None:
    own = dataclasses.replace(CH, snr0=CH.snr0 * 10.0 ** (s_db / 10.0))
    seen = _line(_spacing_field(lambda r: np.full(r.shape, s_db)), 3.0)
    assert seen == pytest.approx(_demodulated_zero(own, 3.0), abs=0.01)
    assert abs(seen - own.r_star) / own.r_star < 0.003


def test_a_ripple_within_the_swing_is_seen_as_the_dithered_seeker_sees_it() -> None:
    # S a ripple of 5 m wavelength along the spacing: J at each spacing (a = 0) peaks on the
    # ripple, the swing's average where the seeker's own law (the demodulated gradient) stops
    a = 3.0
    k = float(jn_zeros(1, 1)[0]) / a  # the semicircle's mean of cos(k y) over [-a, a] is 0 here

    def ripple(r):  # type: ignore[no-untyped-def]
        return 1.5 * np.cos(k * r + 0.7)
    seen, pointwise = _line(_spacing_field(ripple), a), _line(_spacing_field(ripple), 0.0)
    assert seen == pytest.approx(_demodulated_zero(CH, a, ripple), abs=0.02)
    assert abs(pointwise - seen) / seen > 0.01
    # to first order in the ripple its mean over the swing is 0: the target stays near r*
    assert abs(seen - CH.r_star) / CH.r_star < 0.015


def _two_agents(n_samples: int, r_hat: float) -> dict[str, npt.NDArray]:  # type: ignore[type-arg]
    t = np.arange(n_samples) * 0.1
    pos = np.zeros((n_samples, 2, 2))
    pos[:, 1, 0] = 70.0 + np.sin(t)  # the link's end moves: its places change
    rows = np.repeat(np.arange(n_samples), 2)
    return {"t": t, "positions": pos, "link_sample": rows, "link_i": np.tile([0, 1], n_samples),
            "link_j": np.tile([1, 0], n_samples), "r_hat": np.full(rows.size, r_hat)}


def test_the_series_covers_the_last_third_and_the_figures_measure_against_it() -> None:
    ts = _two_agents(90, CH.r_star * 1.05)
    zero = _spacing_field(np.zeros_like)
    seen = st.series(zero, CH, 0.0, ts)
    done = np.isfinite(seen)
    assert set(ts["link_sample"][done].tolist()) == set(range(60, 90))  # t from 6 s (2/3 of 8.9 s) on
    assert np.allclose(seen[done], CH.r_star, atol=0.01)
    ts["r_star_seen"] = seen
    f = st.figures(ts, np.ones(seen.size, dtype=bool))
    assert f["estimate_error_seen_median"] == pytest.approx(0.05 / 1.0, rel=1e-3)
    assert f["seen_from_s"] == pytest.approx(6.0)


def test_the_target_averages_the_places_of_the_window() -> None:
    # S = +6 dB for the first half of the samples, then 0: within 2 s of the switch the
    # target is between the two optima, 2 s after it at r*
    ts = _two_agents(90, CH.r_star)
    flip = 66

    def db(i, j, pa, pb):  # type: ignore[no-untyped-def]
        return np.full(i.shape, 6.0 if db.k < flip else 0.0)
    calls = iter(st.tail_samples(ts["t"], st.WINDOW_S).tolist())

    def counted(i, j, pa, pb):  # type: ignore[no-untyped-def]
        db.k = next(calls)
        return db(i, j, pa, pb)
    seen = st.series(counted, CH, 0.0, ts)
    high = dataclasses.replace(CH, snr0=CH.snr0 * 10.0 ** 0.6).r_star
    at = {int(k): float(seen[ts["link_sample"] == k][0]) for k in (65, 76, 89)}
    assert at[65] == pytest.approx(high, abs=0.01)
    assert CH.r_star + 0.1 < at[76] < high - 0.1
    assert at[89] == pytest.approx(CH.r_star, abs=0.01)


def test_a_run_reports_the_seen_target_only_when_asked() -> None:
    from cosim.sim.kernel import Simulation

    base = ["sim.duration=0.6", "radio.shadowing.sigma_db=6", 'esc.j_source="oracle"']
    for seen in (False, True):
        sim = Simulation(config.resolve({}, [*base, f"radio.shadowing.seen={str(seen).lower()}"]))
        try:
            res = sim.run()
        finally:
            sim.close()
        assert ("estimate_error_seen_median" in res.summary) is seen
        assert ("r_star_seen" in res.timeseries) is seen
    s = res.summary
    assert s["r_star_seen_min"] <= s["r_star_seen_median"] <= s["r_star_seen_max"]
    assert np.isfinite(res.timeseries["r_star_seen"]).any()


@pytest.mark.parametrize(("sets", "a"), [
    (['esc.j_source="packets"', "radio.shadowing.sigma_db=4"], 5.0),
    (['esc.j_source="packets"', "radio.shadowing.sigma_db=8", "radio.shadowing.d_corr=40"], 5.0),
    (['esc.j_source="packets"'], 3.0),
    (['esc.j_source="packets"', "radio.shadowing.sigma_db=4", "esc.a=2.5"], 2.5),  # the user's wins
    (['esc.j_source="oracle"', "radio.shadowing.sigma_db=4"], 2.0),
])
def test_auto_widens_the_dither_of_j_from_packets_under_shadowing(sets: list[str], a: float) -> None:
    from cosim.config import tuning

    e = tuning.explain(config.resolve({}, sets))
    assert e["dither"]["a"] == a
    assert ("under shadowing" in e["dither"]["why"]) is (a == 5.0)
