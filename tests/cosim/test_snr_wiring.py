"""The received SNR in the agents' tick: the medium measures it where it decides a
packet's fate (never on the wire), the ``snr`` estimator reads it, and it beats loss
counting on the same packets."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from cosim import config
from cosim.config import ConfigError
from cosim.model.beacon import RX_WIDTH, SNR, WIDTH
from cosim.sim.kernel import Simulation
from cosim.testing import run_sets
from radios import SnrReport


def _run(sets: list[str]) -> Any:
    return run_sets(sets)


#: two agents at r* (68.11 m), J from the formula (the paper's tuning barely moves them):
#: a stationary link of outage ~0.09, the case SPEC 2.9 and radios/ESTIMATORS.md measure
PAIR = ['scenario.name="custom"', "scenario.positions=[[0.0, 0.0], [68.11, 0.0]]", "sim.duration=20.0",
        "estimator.tau=0.1"]


def _errors(kind: str) -> np.ndarray:
    res = _run([*PAIR, f'estimator.kind="{kind}"'])
    ts = res.timeseries
    late = ts["t"][ts["link_sample"]] >= 1.0  # ten tau in
    return np.asarray(ts["outage_est"][late] - ts["outage_true"][late])


def test_snr_estimator_has_several_times_less_variance_than_counting() -> None:
    """Same seed, same packets, same tau (so the same samples): the variance of P_hat - P
    with the received SNR is about 1 + p / ln(1 - p)^2 = 10 times lower than loss
    counting's (``ewma_time``) at p = 0.09 (measured: 11.0). Each series has 2 x 1,900
    samples 10 ms apart, about 190 independent ones (tau = 0.1 s), so its variance is
    known to about +-10 %: 5 is far below what is measured and far above 1."""
    count, snr = _errors("ewma_time"), _errors("snr")
    assert count.size == snr.size > 3000
    gain = float(np.var(count) / np.var(snr))
    assert gain > 5.0, gain
    assert abs(float(np.mean(snr))) < 0.01  # f tau = 100: a small-sample bias of a few 1e-4


def test_the_medium_measures_the_snr_only_when_an_estimator_reads_it() -> None:
    base = ["sim.duration=0.05", 'esc.j_source="packets"']
    plain = Simulation(config.resolve({}, [*base, 'estimator.kind="ewma_time"']))
    assert plain.medium.snr is None
    sim = Simulation(config.resolve({}, [*base, 'estimator.kind="snr"', "radio.snr_step_db=2.0"]))
    assert sim.medium.snr == SnrReport(step_db=2.0)
    rows = np.zeros((1, WIDTH))
    rows[0, 8:10] = 0.0  # true position of sender 0
    rows[0, 10] = 0.0
    ids = np.arange(10, dtype=np.int64)
    pos = np.column_stack([np.linspace(0, 90, 10), np.zeros(10)])
    for m, measured in ((plain.medium, False), (sim.medium, True)):
        rec, _, prow = m.deliver(rows, ids, pos)
        assert prow.shape == (rec.size, RX_WIDTH) and rec.size > 0
        assert np.isnan(prow[:, SNR]).all() != measured
    rec, _, prow = sim.medium.deliver(rows.copy(), ids, pos)
    want = sim.medium.radio.received_snr_db(np.zeros(rec.size, dtype=np.int64), np.zeros(rec.size, dtype=np.int64),
                                            rec, np.maximum(pos[rec, 0], 1e-9))
    assert np.array_equal(prow[:, SNR], SnrReport(step_db=2.0).quantise(want))
    assert (prow[:, SNR] % 2.0 == 0).all()


@pytest.mark.parametrize("sets", [
    ['estimator.kind="snr"'],
    ['estimator.kind="snr"', 'radio.outage="correlated"', "radio.latency_ms=5", "radio.jitter_ms=3",
     'radio.delay_kind="uniform"'],
])
def test_the_snr_estimator_changes_the_estimates_and_nothing_on_the_wire(sets: list[str]) -> None:
    """The SNR is the receiver's measurement: the same packets are sent, lost and
    delivered with ``snr`` as with ``ewma_time``; only the estimates differ."""
    base = ["sim.duration=0.3", 'esc.j_source="packets"', "estimator.tau=0.05"]
    a = _run([*base, *[s for s in sets if "kind" not in s], 'estimator.kind="ewma_time"'])
    b = _run([*base, *sets])
    assert a.summary["packets"]["sent"] == b.summary["packets"]["sent"]
    assert a.summary["packets"]["lost_by_cause"]["outage"] > 0
    assert not np.array_equal(a.timeseries["outage_est"], b.timeseries["outage_est"])


def test_bad_snr_report_keys_are_refused() -> None:
    with pytest.raises(ConfigError, match="snr_step_db"):
        config.resolve({}, ["radio.snr_step_db=0"])
    with pytest.raises(ConfigError, match="max_db"):
        config.resolve({}, ["radio.snr_min_db=30", "radio.snr_max_db=10"])
    with pytest.raises(ConfigError, match=r"estimator\.tau"):
        config.resolve({}, ["estimator.tau=-1"])
    with pytest.raises(ConfigError, match=r"channel\.delta"):
        config.resolve({}, ['estimator.kind="snr"', "channel.delta=0"])
