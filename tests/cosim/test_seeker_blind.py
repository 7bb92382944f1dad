"""The seeker finds r* from J alone (issue 14): nothing in the control or seeking code
knows r* or the channel's outage constants.

* With the seeker's gain switched off (k -> 0) the spacing stays where it started:
  nothing else moves it towards r*.
* With the same tuning, channels whose r* lies elsewhere (r_min = 100 m: 105.38 m;
  snr0 = 1e6: 55.94 m; the default 68.11 m) each end at their own r*.
* The agents' compiled tick never reads the outage constants when J comes from
  packets: set to NaN in every agent, the run is the same, bit for bit.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from cosim import config
from cosim.model.tick import Param
from cosim.sim import metrics
from cosim.sim.kernel import Simulation
from radios import ChannelParams

#: two agents 80 m apart (between the three optima), J from the formula at the true spacing
PAIR = ['scenario.name="custom"', "scenario.positions=[[0.0, 0.0], [80.0, 0.0]]", 'esc.j_source="oracle"']


def _run(sets: list[str], nan_outage: bool = False) -> Any:
    sim = Simulation(config.resolve({}, sets))
    if nan_outage:
        for a in sim.agents:
            a._pa[Param.OUTAGE_C] = a._pa[Param.NU_P] = np.nan
    try:
        return sim.run()
    finally:
        sim.close()


def _tail_spacing(res: Any) -> float:
    _, spacing = metrics.tail_means(res.timeseries, 2.0)
    return float(np.median(spacing))


def test_without_the_seekers_gain_the_spacing_stays_where_it_started() -> None:
    res = _run([*PAIR, "sim.duration=20.0", "esc.k=1e-9"])
    assert abs(_tail_spacing(res) - 80.0) < 0.2  # r* is 68.11 m: 12 m away
    assert abs(res.summary["estimate_error_median"] - (80.0 - 68.11) / 68.11) < 0.005


@pytest.mark.parametrize("channel", [[], ["channel.r_min=100.0"], ["channel.snr0=1e6"]])
def test_the_same_tuning_finds_each_channels_own_optimum(channel: list[str]) -> None:
    r_star = ChannelParams(**{k.split("=")[0].split(".")[1]: float(k.split("=")[1]) for k in channel}).r_star
    res = _run([*PAIR, "sim.duration=30.0", *channel])
    assert res.summary["r_star"] == pytest.approx(r_star)
    assert abs(_tail_spacing(res) - r_star) < 0.01 * r_star, (_tail_spacing(res), r_star)
    assert res.summary["estimate_error_median_tail"] < 0.01


def test_the_tick_never_reads_the_outage_constants_with_j_from_packets() -> None:
    sets = ["sim.duration=0.5", 'esc.j_source="packets"', 'estimator.kind="snr"']
    a, b = _run(sets), _run(sets, nan_outage=True)
    for k in ("positions", "r_hat", "outage_est"):
        assert np.array_equal(a.timeseries[k], b.timeseries[k], equal_nan=True), k
    assert np.isfinite(b.timeseries["r_hat"]).all()
