"""The fading's coherence time each agent measures per link from its received SNR
(:mod:`cosim.model.coherence`), and ``estimator.memory = "measured"``: each link's snr estimator
forgetting over ten of them (issue 29)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim import config
from cosim.cli import main
from cosim.config import tuning
from cosim.model import coherence as CO
from cosim.model.layout import Param, Slot
from cosim.testing import run_sets
from radios import kernels as E
from radios.estimators import EstimatorParams
from radios.fading import FadingField
from radios.radio import SnrReport

F_B = 1000.0  #: beacons per second
GAMMA_TH = 3.0  #: the threshold of delta = 2 bit/s/Hz


def _packets(h2: np.ndarray, t: np.ndarray, p_out: float = 0.09) -> tuple[np.ndarray, np.ndarray]:
    """The packets a link at outage ``p_out`` receives under the fading power ``h2`` (mean 1)
    at times ``t``: their send times and 1 dB reports (a packet below the threshold is lost)."""
    g = GAMMA_TH / -math.log1p(-p_out) * h2
    rx = g >= GAMMA_TH
    return t[rx], SnrReport().quantise(10.0 * np.log10(g[rx]))


@pytest.mark.parametrize(("f_d", "tol"), [(3.0, 0.10), (20.0, 0.05)])
def test_the_coherence_time_of_a_clarke_channel_from_its_packets(f_d: float, tol: float) -> None:
    """Eight links of 120 s of Clarke fading (another field than the calibration's, seed 101):
    the mean over links of the coherence time each measured at the end is 0.423 / f_D within
    ``tol``. Per link the spread of the estimate over its 10 s memory is 8 % at 3 Hz and 2.7 % at
    20 Hz (calibration runs), so the mean of eight has 2.8 % and 1 %: the tolerances are 3.5 and 5
    of those (a miss by chance below 1 in 2000; the field is seeded, so the test is deterministic)."""
    t = np.arange(0.0, 120.0, 1.0 / F_B)
    field = FadingField(f_d, 16, 7, 16)
    end = []
    for k in range(8):
        tt, snr = _packets(np.abs(field.gain(2 * k, 2 * k + 1, t)) ** 2, t)
        end.append(CO.series(snr, tt, 1.0 / F_B)[-1])
    assert np.mean(end) == pytest.approx(CO.CLARKE_COHERENCE / f_d, rel=tol), end


def test_independent_fading_has_no_memory() -> None:
    """Every packet its own Rayleigh draw: no coherence time the packets resolve (below 2.5 beacon
    intervals: 0), at 1 kHz and at 50 Hz, so the measured memory is the rule's least (50 ms;
    at 50 Hz ten beacons)."""
    t = np.arange(0.0, 30.0, 1.0 / F_B)
    tt, snr = _packets(np.random.default_rng(3).exponential(size=t.size), t)
    assert np.all(CO.series(snr, tt, 1.0 / F_B)[tt > 1.0] == 0.0)
    tt, snr = _packets(np.random.default_rng(3).exponential(size=1500), np.arange(1500) / 50.0)
    assert np.all(CO.series(snr, tt, 1.0 / 50.0)[tt > 5.0] == 0.0)  # at 50 Hz too: 10 beacons, not 18
    pa = _memory_pa(1.0 / F_B)
    row = np.zeros(Slot.ESC)
    row[Slot.TC_TIME], row[Slot.TC_CROSS] = 10.0, 10.0 * F_B / 4.5  # a crossing in 4.5 packets
    assert CO.memory_s(row, pa) == 0.05


def _memory_pa(interval: float) -> np.ndarray:
    pa = np.zeros(len(Param))
    pa[Param.MEMORY_FADES], pa[Param.MEMORY_MIN], pa[Param.MEMORY_MAX] = tuning.measured_memory(interval)
    pa[Param.INTERVAL] = interval
    return pa


def test_the_measurement_is_total() -> None:
    """No packet, one, a static channel, packets without a report: finite, never NaN nor inf.
    With no packet the slot knows no memory (0: the rule's least); a static channel never
    crosses its median, so its coherence time grows with the time heard (the rule's most)."""
    assert CO.series([], [], 1e-3).size == 0
    assert CO.coherence_s(np.zeros(Slot.ESC), 1e-3) == 0.0
    assert CO.series([20.0], [5.0], 1e-3).tolist() == [0.0]
    t = np.arange(0.0, 60.0, 1e-3)
    static = CO.series(np.full(t.size, 20.0), t, 1e-3)
    assert np.all(np.isfinite(static)) and static[-1] == pytest.approx(CO.COHERENCE_PER_CROSSING * CO.MEMORY_S, rel=0.01)
    unreported = CO.series(np.full(t.size, np.nan), t, 1e-3)
    assert np.all(np.isfinite(unreported))
    lossy = CO.series(np.full(4, 30.0), [0.0, 10.0, 20.0, 30.0], 1e-3)  # heard once in 10 s: all else lost
    assert np.all(np.isfinite(lossy)) and lossy[-1] > 0.0
    row = np.zeros(Slot.ESC)
    row[Slot.TC_TIME] = CO.MEMORY_S
    assert CO.memory_s(row, _memory_pa(1e-3)) == 0.5
    assert CO.memory_s(np.zeros(Slot.ESC), _memory_pa(1e-3)) == 0.05
    assert CO.memory_s(np.zeros(Slot.ESC), _memory_pa(0.1)) == 1.0  # ten beacons at 10 Hz: auto's least too


def test_a_links_own_tau_forgets_as_that_tau_does() -> None:
    """The estimator kernel's per-link TAU column: a row with its own tau gives, bit for bit,
    what an estimator with that tau gives; 0 (a fresh row) is the parameters' tau."""
    rng = np.random.default_rng(5)
    t = np.arange(2000) * 1e-3
    x = (rng.random(t.size) > 0.1).astype(float)
    snr = np.where(x > 0, rng.uniform(5.0, 25.0, t.size), np.nan)
    want = EstimatorParams(kind="snr", tau=0.3).make().run(x, t, snr)
    own = EstimatorParams(kind="snr", tau=1.0).make()
    own._row[E.TAU] = 0.3
    assert np.array_equal(own.run(x, t, snr), want)
    assert np.array_equal(EstimatorParams(kind="snr", tau=0.3).make().run(x, t, snr), want)


@pytest.mark.parametrize(("sets", "match"), [
    (['estimator.memory="channel"'], r"^estimator\.memory"),
    (['estimator.memory="measured"', 'estimator.kind="ewma"'], r"^estimator\.memory = 'measured' needs estimator\.kind"),
])
def test_a_bad_memory_is_refused_naming_the_key(sets: list[str], match: str) -> None:
    with pytest.raises(config.ConfigError, match=match):
        config.resolve({}, sets)


def test_a_bad_memory_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "--set", 'estimator.memory="channel"']) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "estimator.memory" in err, err


RUN = ['scenario.name="chain"', "scenario.n=4", 'radio.outage="correlated"', "radio.doppler_hz=20.0",
       'esc.j_source="packets"', "sim.duration=4.0"]


def test_measured_memory_sets_each_links_tau_and_is_reported() -> None:
    """20 Hz Doppler (coherence 21 ms, auto's memory 0.21 s): with ``estimator.memory = "measured"``
    the links' memories are ten of the coherence times they measured, near the configured one;
    ``summary.json`` reports those beside the configured radio's either way, and the option
    changes the run (off, nothing changes: tests/test_fingerprint.py)."""
    on = run_sets([*RUN, 'estimator.memory="measured"'])
    off = run_sets(RUN)
    for res in (on, off):
        c = res.summary["tuning"]["estimator"]["coherence_s"]
        assert c["configured"] == pytest.approx(0.423 / 20.0)
        assert c["measured"]["links"] == 6 and 0.6 < c["measured"]["median"] / c["configured"] < 1.6, c
    assert on.summary["tuning"]["estimator"]["memory"] == "measured"
    assert "estimator.memory = measured: per link tau" in on.summary["tuning"]["estimator"]["why"]
    assert not np.array_equal(on.timeseries["outage_est"], off.timeseries["outage_est"])
