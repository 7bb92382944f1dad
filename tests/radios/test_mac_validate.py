"""experiments/mac/validate.py: the emulated MAC against ns-3's recorded figures on the
saturated circle (issue 28), its arguments and its busy time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radios.mac import Sinr
from radios.mac_params import profile
from tests.radios.experiment_module import load

V = load("experiments/mac/validate.py", "mac_validate")


@pytest.mark.parametrize("n", [5, 20])
def test_the_ns3_profile_within_5_percent_of_ns3_on_the_saturated_circle(n: int) -> None:
    """802.11g-adhoc with the reception model by SINR (radios.mac.Sinr: ns-3's propagation and
    noise, 4 dB detection and decoding, no fading; the one validate.py uses), against ns-3
    3.44's figures (experiments/mac/ns3_reference.json, 10 s): frames/s, PDR and busy
    fraction within 5 % over 3 s (measured: within 1 %)."""
    ns3 = V.ns3_figures(V.HERE / "ns3_reference.json")[n]
    params = profile("802.11g-adhoc", sensing_range=math.inf, reception=V.sinr_reception())
    assert params.reception.sinr == Sinr()
    e = V.emulate(params, n, 3.0, 0.5, 1)
    for got, ref in ((e.frames_per_s, ns3.frames_per_s), (e.pdr, ns3.pdr), (e.busy, ns3.busy)):
        assert abs(got / ref - 1.0) < 0.05, (n, got, ref)


def test_validate_refuses_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    assert V.main(["--profile", "wifi"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("--profile")
    assert V.main(["--n", "1"]) == 2
    assert capsys.readouterr().err.startswith("--n")


def test_busy_time_is_the_union_of_the_intervals() -> None:
    s = np.array([0.0, 1.0, 1.5, 5.0])
    e = np.array([2.0, 1.2, 3.0, 6.0])
    assert V.busy_time(s, e, 0.0, 10.0) == pytest.approx(4.0)
    assert V.busy_time(s, e, 1.0, 5.5) == pytest.approx(2.5)


def test_the_ns3_profile_within_5_percent_of_ns3_on_the_paper_layout_at_1khz() -> None:
    """The paper's ten agents at 1 kHz (ns-3's send offsets) with the same propagation on
    both sides: the emulation receives by SINR (ns-3's log-distance power, noise floor and
    detection) and senses as far as it detects a preamble, 51.5 m, as ns-3 does; frames/s,
    PDR and busy within 5 % over 3 s (measured over 10 s: within 0.2 %)."""
    reach, paper = V.ns3_paper(V.HERE / "ns3_reference.json")
    row = next(r for r in paper if r["hz"] == 1000.0)
    rec = V.sinr_reception()
    assert rec.sinr is not None and rec.sinr.detect_range_m == pytest.approx(reach, rel=0.01)
    e = V.emulate_paper(profile("802.11g-adhoc", sensing_range=rec.sinr.detect_range_m, reception=rec), row, 3.0,
                        0.5, 1, reach)
    for got, ref in ((e.frames_per_s, row["frames_per_s"]), (e.pdr, row["pdr_in_range"]), (e.busy, row["busy"])):
        assert abs(got / ref - 1.0) < 0.05, (got, ref)
