"""With shadowing, each link's optimum is its own (summary ``estimate_error_own_*``):
r* of the channel whose snr0 carries the link's shadowing is the argmax of J with the
outage at the shadowed distance, the medium's rule (radios.ShadowField.effective_distance)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cosim import config
from cosim.config import build
from cosim.sim.summary import own_optimum
from radios import ShadowField, Shadowing
from radios.channel import ChannelParams, outage, shape


@pytest.mark.parametrize("s_db", [-6.0, -1.5, 0.0, 4.0, 9.0])
def test_the_own_optimum_is_the_argmax_of_j_at_the_shadowed_distance(s_db: float) -> None:
    ch = ChannelParams()
    r = np.linspace(20.0, 140.0, 120_001)
    field = ShadowField(Shadowing(sigma_db=6.0), 0, 2)
    r_eff = field.effective_distance(r, np.full(r.size, s_db), ch.nu_p)
    j = ch.j_scale * shape(r, ch) * (1.0 - outage(r_eff, ch))
    own = dataclasses.replace(ch, snr0=ch.snr0 * 10.0 ** (s_db / 10.0)).r_star
    assert abs(r[int(np.argmax(j))] - own) < 2e-3  # the grid's step is 1e-3 m
    if s_db > 0:
        assert own > ch.r_star  # a link with gain (S > 0) is best longer
    elif s_db < 0:
        assert own < ch.r_star


def test_a_shadowed_run_reports_its_links_own_optima() -> None:
    cfg = config.resolve({}, ["sim.duration=0.3", "radio.shadowing.sigma_db=6", 'esc.j_source="oracle"'])
    from cosim.sim.kernel import Simulation

    res = Simulation(cfg).run()
    s = res.summary
    assert s["r_star_own_min"] < s["r_star"] < s["r_star_own_max"]  # sigma = 6 dB over tens of links
    again = own_optimum(config.spec(cfg), build.agent(cfg), res.timeseries)
    assert again["estimate_error_own_median"] == s["estimate_error_own_median"]
    plain = Simulation(config.resolve({}, ["sim.duration=0.3", 'esc.j_source="oracle"'])).run().summary
    assert "estimate_error_own_median" not in plain
