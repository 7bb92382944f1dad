"""``radio.backend``: refused before the run, with one line naming the key, when it cannot be
had (runs without the ns3 wheel too)."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim import config
from cosim.cli import main
from cosim.config import ConfigError
from cosim.net import ns3


def test_ns3_without_the_wheel_is_one_line_naming_the_key_and_the_extra(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(ns3, "available", lambda: False)
    out = tmp_path / "never"
    assert main(["run", "--set", 'radio.backend="ns3"', "--set", "sim.duration=0.01", "--out", str(out),
                 "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "radio.backend" in err and '".[ns3]"' in err, err
    assert not out.exists()


@pytest.mark.parametrize(("sets", "key"), [
    (['radio.mac.preset="wifi-adhoc"'], "radio.mac.kind"),
    (["radio.shadowing.sigma_db=4"], "radio.shadowing.sigma_db"),
    (["radio.mac.send_jitter_us=1000"], "radio.mac.send_jitter_us"),
])
def test_what_ns3_does_not_do_is_refused_naming_the_key(sets: list[str], key: str,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(ns3, "available", lambda: True)  # the checks after the wheel's, with or without it
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        config.resolve({}, ['radio.backend="ns3"', *sets])


def test_the_emulated_radio_is_the_default() -> None:
    assert config.resolve({}, [])["radio"]["backend"] == "emulated"


def test_cosim_deploy_refuses_the_ns3_backend_naming_the_key(monkeypatch: pytest.MonkeyPatch) -> None:
    from cosim.deploy.coordinator.plan import Plan

    monkeypatch.setattr(ns3, "available", lambda: True)
    cfg = config.resolve({}, ['radio.backend="ns3"', "sim.duration=0.01"])
    with pytest.raises(ConfigError, match=r"radio\.backend = 'ns3' runs in one process"):
        Plan.of(cfg, "r")
