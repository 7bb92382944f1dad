"""``radio.reception``: ``outage`` (the default, the paper's model: what was built before the
key) or ``sinr`` (radios.mac.Sinr of ``radio.propagation.*`` and ``radio.sinr.*``), and bad
values refused with one line naming the key."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim import config
from cosim.cli import main
from cosim.config import ConfigError, build
from cosim.sim.kernel import Simulation
from radios.mac import Sinr
from radios.propagation import Propagation

WIFI = ['radio.mac.preset="wifi-adhoc"', 'radio.mac.profile="802.11g-adhoc"']
SINR = [*WIFI, 'radio.reception="sinr"']


def test_outage_is_the_default_and_builds_what_was_built_before() -> None:
    cfg = config.resolve({}, WIFI)
    assert cfg["radio"]["reception"] == "outage"
    m = build.mac(cfg)
    assert m is not None and m.reception.sinr is None
    assert build.radio(cfg).outage == cfg["radio"]["outage"] == "rayleigh"


def test_sinr_builds_the_model_of_the_keys_and_leaves_the_noise_to_it() -> None:
    """The keys' Sinr in the MAC's reception; the radio's own outage off (the SINR against the
    noise decides it), the fading of radio.outage = rayleigh kept on the received power."""
    cfg = config.resolve({}, [*SINR, "radio.propagation.exponent=3.5", "radio.propagation.bandwidth_mhz=10",
                              "radio.sinr.detect_db=5", "radio.sinr.frame_capture=true"])
    m = build.mac(cfg)
    assert m is not None
    assert m.reception.sinr == Sinr(propagation=Propagation(exponent=3.5, bandwidth_hz=10e6), detect_db=5.0,
                                    frame_capture_db=5.0)
    assert m.reception.fading
    assert build.radio(cfg).outage == "none"
    assert build.mac(config.resolve({}, SINR)).reception.sinr == Sinr()  # type: ignore[union-attr]
    plain = build.mac(config.resolve({}, [*SINR, 'radio.outage="none"']))
    assert plain is not None and not plain.reception.fading


def test_bad_values_are_refused_naming_the_key() -> None:
    with pytest.raises(ConfigError, match=r"radio\.reception"):
        config.resolve({}, [*WIFI, 'radio.reception="ns3"'])
    with pytest.raises(ConfigError, match=r"radio\.propagation\.exponent"):
        config.resolve({}, [*SINR, "radio.propagation.exponent=0"])
    with pytest.raises(ConfigError, match=r"radio\.sinr\.decode_db"):
        config.resolve({}, [*SINR, 'radio.sinr.decode_db="high"'])
    with pytest.raises(ConfigError, match=r"radio\.reception = 'sinr' needs a MAC"):
        build.validate(config.resolve({}, ['radio.reception="sinr"']))
    with pytest.raises(ConfigError, match=r"radio\.reception = 'sinr'.*'correlated'"):
        build.validate(config.resolve({}, [*SINR, 'radio.outage="correlated"']))


def test_the_command_refuses_sinr_without_a_mac_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                                            ) -> None:
    out = tmp_path / "never"
    assert main(["run", "--set", 'radio.reception="sinr"', "--out", str(out), "--quiet"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "radio.reception" in lines[0]
    assert not out.exists()


def test_a_run_by_sinr_loses_what_is_beyond_the_detection_range_as_outage() -> None:
    """The paper's team over 802.11g ad hoc at 100 Hz for 0.2 s (beacons off the grid, as
    ns-3 sends them): by SINR with ns-3's propagation (51.5 m of range, no fading) the pairs
    farther apart are lost as ``outage`` and the near ones are received; by outage (the
    default, here without fading) nothing is lost so."""
    sets = [*WIFI, "sim.duration=0.2", "radio.beacon_hz=100", 'radio.outage="none"', 'radio.beacon_phase="random"',
            "radio.mac.send_jitter_us=999"]
    by_sinr = Simulation(config.resolve({}, [*sets, 'radio.reception="sinr"'])).run().summary["packets"]
    by_outage = Simulation(config.resolve({}, sets)).run().summary["packets"]
    assert by_sinr["delivered"] > 0
    assert by_sinr["lost_by_cause"]["outage"] > 0
    assert by_outage["lost_by_cause"]["outage"] == 0
    assert by_sinr["sent"] == by_outage["sent"]
