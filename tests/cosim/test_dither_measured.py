"""``esc.dither = "measured"`` (issue 29, the 1 Hz rows): each link's dither amplitude from the
coherence time it measures, ``a0 sqrt(T_c / T_0)`` within ``[a0, a_max]`` (:func:`cosim.model.coherence.dither_m`),
set at the link's birth and low-passed; off by default (tests/test_fingerprint.py: nothing changes)."""

from __future__ import annotations

import numpy as np
import pytest

from cosim import config
from cosim.cli import main
from cosim.config import tuning
from cosim.model import coherence as CO
from cosim.testing import run_sets

A0, T0, A_MAX = 3.0, 0.15, 6.0


def test_the_law_at_no_coherence_at_t0_and_far_beyond() -> None:
    """a0 where nothing is measured (T_c = 0: no packet yet, independent fading) and at and below
    T_0; a0 sqrt(T_c / T_0) between; a_max for a very long coherence; a0 when the law is off."""
    assert CO.dither_m(0.0, A0, T0, A_MAX) == A0
    assert CO.dither_m(T0, A0, T0, A_MAX) == A0
    assert CO.dither_m(0.5 * T0, A0, T0, A_MAX) == A0
    assert CO.dither_m(2.0 * T0, A0, T0, A_MAX) == pytest.approx(A0 * np.sqrt(2.0))
    assert CO.dither_m(0.423, A0, T0, A_MAX) == pytest.approx(5.038, abs=1e-3)  # 1 Hz Clarke
    assert CO.dither_m(1e6, A0, T0, A_MAX) == A_MAX
    assert CO.dither_m(10.0, A0, 0.0, A_MAX) == A0
    tc = np.linspace(0.0, 5.0, 2001)
    a = np.array([CO.dither_m(x, A0, T0, A_MAX) for x in tc])
    assert np.all(np.diff(a) >= 0.0) and a.min() == A0 and a.max() == A_MAX


def test_a_coherence_of_few_beacons_leaves_the_dither_at_a0() -> None:
    """The law follows a coherence time only where it spans at least ten beacon intervals
    (coherence.DITHER_BEACONS): the same 0.26 s reading (an independent channel's scatter at 10 Hz,
    2.6 intervals) is a0 at 10 Hz, and the law's value at 1 kHz (260 intervals)."""
    from cosim.model.layout import SLOT_WIDTH, Param, Slot

    row = np.zeros(SLOT_WIDTH)
    row[Slot.TC_CROSS] = 10.0
    row[Slot.TC_TIME] = 10.0 * 0.26 / CO.COHERENCE_PER_CROSSING  # reads 0.26 s
    pa = np.zeros(max(Param) + 1)
    pa[[Param.A, Param.DITHER_T0, Param.DITHER_MAX]] = (A0, T0, A_MAX)
    for interval, want in ((0.1, A0), (0.001, A0 * np.sqrt(0.26 / T0))):
        pa[Param.INTERVAL] = interval
        assert CO.coherence_s(row, interval) == pytest.approx(0.26)
        assert CO.dither_of(row, pa) == pytest.approx(want), interval


def test_the_rule_is_auto_s_a_and_twice_it() -> None:
    assert tuning.measured_dither(3.0) == (tuning.DITHER_T0, 6.0, tuning.DITHER_TAU)
    assert tuning.measured_dither(5.0)[1] == 10.0  # shadowing: auto's 5 m


#: four agents in a chain, J from packets, auto tuning (a0 = 3 m), 8 s
RUN = ['scenario.name="chain"', "scenario.n=4", 'esc.j_source="packets"', "sim.duration=8.0"]
SLOW = ['radio.outage="correlated"', "radio.doppler_hz=1.0"]


def test_the_amplitude_that_ran_follows_the_coherence_each_link_measured() -> None:
    """1 Hz Clarke fading (coherence 0.423 s: the law's 5.04 m): with the option the six link ends
    ran wider than a0, their median within 10 % of the law at the median coherence they measured
    (a monotone law: the median's law is the laws' median; 10 %: the 2 s low-pass's lag behind a
    coherence estimate that moves over its 10 s memory), and within [a0, a_max]; under independent
    fading (no coherence resolved) every link ran a0 exactly; with the option off (``esc.dither = "fixed"``) a0 at 1 Hz too."""
    slow = run_sets([*RUN, *SLOW, 'esc.dither="measured"']).summary["tuning"]
    d, c = slow["dither"], slow["estimator"]["coherence_s"]["measured"]
    assert d["per_link"] == "measured" and "esc.dither = measured: per link a" in d["why"]
    m = d["a_links_m"]
    assert m["links"] == 6 and A0 <= m["min"] and m["max"] <= A_MAX, m
    assert m["median"] > 1.2 * A0, m
    assert m["median"] == pytest.approx(CO.dither_m(c["median"], A0, T0, A_MAX), rel=0.10), (m, c)
    fast = run_sets([*RUN, 'esc.dither="measured"']).summary["tuning"]["dither"]["a_links_m"]
    assert fast["links"] == 6 and fast["min"] == fast["max"] == A0, fast
    off = run_sets([*RUN, *SLOW, 'esc.dither="fixed"']).summary["tuning"]["dither"]
    assert off["per_link"] == "fixed" and off["a_links_m"]["min"] == off["a_links_m"]["max"] == A0, off
    assert "esc.dither: schema default" in off["why"] and "esc.dither = measured" not in off["why"], off


def test_auto_dithers_per_link_from_packets_with_the_snr_estimator() -> None:
    """``esc.tuning = "auto"`` chooses ``esc.dither = "measured"`` for J from packets with the snr
    estimator (the one that sees each packet's SNR), says why, and leaves it fixed where the user's
    estimator counts losses (no SNR, no coherence) or J comes from the oracle; a user's choice wins."""
    e = tuning.explain(config.resolve({}, [*RUN, *SLOW]))["dither"]
    assert e["per_link"] == "measured" and "esc.dither = measured (J from packets, the snr estimator)" in e["why"], e
    assert config.resolve({}, [*RUN, 'estimator.kind="ewma"'])["esc"]["dither"] == "fixed"
    assert config.resolve({}, [*RUN[:2], 'esc.j_source="oracle"', "sim.duration=8.0"])["esc"]["dither"] == "fixed"
    assert config.resolve({}, [*RUN, 'esc.dither="fixed"'])["esc"]["dither"] == "fixed"


@pytest.mark.parametrize(("sets", "match"), [
    (['esc.dither="coherence"'], r"^esc\.dither"),
    (['esc.dither="measured"', 'estimator.kind="ewma"'], r"^esc\.dither = 'measured' needs estimator\.kind"),
])
def test_a_bad_dither_is_refused_naming_the_key(sets: list[str], match: str) -> None:
    with pytest.raises(config.ConfigError, match=match):
        config.resolve({}, sets)


def test_a_bad_dither_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "--set", 'esc.dither="coherence"']) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "esc.dither must be one of ['fixed', 'measured']" in err, err
