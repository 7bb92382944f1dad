"""Steady-state offset of the extremum seeker with a large dither (SPEC 2.6, issue 7).

Two agents on a line, one link, J from the formula at the *true* spacing (``oracle``),
no tracking anti-windup, a 10 m dither at 10 rad/s, the default tuning's seeker
otherwise (``esc.tuning = "auto"``: the normalised regress slope, its filters set from
the dither, w_h = w / 10, at its own gain).

What "the offset of r_hat" is here. J is measured at the true spacing
``r(t) = r_bar + a_eff sin(w t - theta)``, not at the command, so the seeker's averaged
fixed point is a statement about the *mean spacing* r_bar: the demodulated gradient
``<(J(r(t)) - eta) sin(w t - phi)>`` vanishes where ``<J(r_bar + a_eff sin x) sin x> = 0``
(the demodulation phase phi only scales this average by cos(theta - phi), it does not move
its zero), i.e. to second order in a_eff::

    r_bar - r* = -J'''(r*) a_eff^2 / (8 J''(r*))          (radios.channel.es_bias)

with a_eff the amplitude of the true spacing's oscillation, not the commanded a.
r_hat is tied to r_bar by the control law. With two agents on a line agent 0 moves at
``g (r - c_01)`` and agent 1 at ``-g (r - c_10)`` (g = mu / (1 + |N|) = mu / 2, commands
``c = r_hat + a sin(w t)``, the same dither at both ends of the link), so exactly

    r' = -mu (r - (r_hat_01 + r_hat_10) / 2 - a sin(w t)),

a first-order lag G(s) = mu / (s + mu) with G(0) = 1: the mean spacing equals the mean of
the two ends' estimates, and a_eff = a |G(j w)| = a mu / sqrt(mu^2 + w^2). So here the
offset of the averaged r_hat (both ends, over whole dither periods at the end) *is* the
offset of the mean spacing, and it is compared with es_bias at the a_eff *measured* from
the simulated spacing (a least-squares sinusoid at w over the last periods); a_eff is
also checked against the inner-loop prediction a |G(j w)|. (In a larger formation only
the spacings' means are pinned this way: r_hat and the spacing differ by whatever the
other links' pulls need, and a uniform offset of every r_hat is unobservable in J.)

The regress slope ``cov(J - eta, r - r_lp) / var(r - r_lp)`` has the same zero (for
``r = r_bar + a_eff sin x`` its numerator is ``a_eff <J sin x>`` when the washout passes
the whole oscillation; what it leaves of it in ``eta`` and ``r_lp``, w_h / w, moves the
zero by about 3 % at w_h / w = 1/4 and well under 1 % at 1/10).

The second-order formula is a truncation: the exact zero of the average above lies 4 %
below it at a_eff = 10 m (the a_eff^4 term); the simulation agrees with that exact zero
to within 2 %, and with the formula within 10 % as the issue asks.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from cosim import config
from cosim.config import build
from cosim.sim.kernel import Simulation
from radios import channel as C

A = 10.0  #: dither amplitude, m
W = 10.0  #: dither frequency, rad/s (well below the inner loop's mu = 50 rad/s)
PERIODS = 10  #: whole dither periods averaged at the end


def run_link() -> tuple[dict[str, np.ndarray], dict[str, dict[str, object]], float]:
    cfg = config.resolve({}, [
        'scenario.name="custom"', "scenario.positions=[[0.0, 0.0], [68.0, 0.0]]",
        'esc.j_source="oracle"', f"esc.a={A}", f"esc.omega0={W}", "esc.freq_spread=0.0",
        "esc.track=0.0", "sim.duration=12.0", "sim.sample_interval=0.01",
    ])
    sim = Simulation(cfg)
    try:
        res = sim.run()
    finally:
        sim.close()
    return res.timeseries, cfg, res.summary["r_star"]


def exact_average_zero(p: C.ChannelParams, a_eff: float) -> float:
    """r_bar - r* where <J(r_bar + a_eff sin x) sin x> = 0 (no truncation)."""
    x = np.linspace(0.0, 2.0 * math.pi, 4001)[:-1]
    s = np.sin(x)

    def g(rb: float) -> float:
        return float(np.mean(C.index(rb + a_eff * s, p) * s))

    return brentq(g, p.r_star - 10.0, p.r_star + 10.0) - p.r_star


def test_large_dither_offset_matches_the_averaging_prediction() -> None:
    ts, cfg, r_star = run_link()
    p = build.agent(cfg).channel
    mu = float(cfg["control"]["mu"])
    t, s = ts["t"], ts["link_sample"]
    t_end = float(t[-1])
    t0 = t_end - PERIODS * 2.0 * math.pi / W
    offsets = []
    for i, j in ((0, 1), (1, 0)):
        m = (ts["link_i"] == i) & (ts["link_j"] == j)
        tt = t[s[m]]
        sel = (tt > t0) & (tt <= t_end)
        assert sel.sum() > 500, "the link must be alive over the averaging window"
        offsets.append(float(ts["r_hat"][m][sel].mean()) - r_star)
        if i == 0:
            sp, tsp = ts["spacing"][m][sel], tt[sel]
    rhat_offset = float(np.mean(offsets))
    # the spacing: mean + sinusoid at w
    X = np.c_[np.ones(tsp.size), np.sin(W * tsp), np.cos(W * tsp)]
    c = np.linalg.lstsq(X, sp, rcond=None)[0]
    a_eff = math.hypot(c[1], c[2])
    spacing_offset = float(c[0]) - r_star

    # a_eff as the inner loop predicts (first-order lag of bandwidth mu). Measured: 2 %
    # more (10.00 m against 9.81 m): r_hat itself ripples at w (~0.18 m, the demodulated
    # product's w component through k), in phase with the dither, and the beacons are 1-2 ms old
    a_pred = A * mu / math.hypot(mu, W)
    assert abs(a_eff - a_pred) / a_pred < 0.05, (a_eff, a_pred)
    # the mean spacing is the mean estimate (G(0) = 1), and both ends agree
    assert abs(spacing_offset - rhat_offset) < 0.02, (spacing_offset, rhat_offset)
    assert abs(offsets[0] - offsets[1]) < 0.02, offsets
    # the offset is large: ~1.1 m, where the period-averaged estimate moves by millimetres
    pred = C.es_bias(p, a_eff)
    assert pred > 1.0
    assert abs(rhat_offset - pred) / pred < 0.10, (rhat_offset, pred)
    # and the gap to the formula is the truncation of the average (a_eff^4 term)
    exact = exact_average_zero(p, a_eff)
    assert abs(rhat_offset - exact) / exact < 0.02, (rhat_offset, exact)
