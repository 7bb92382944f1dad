"""Configuration: defaults, overrides, and errors that name the key and the value."""

from __future__ import annotations

import tomllib

import pytest

from cosim import config
from cosim.config.scenarios import PAPER_POSITIONS


def test_defaults_are_the_papers_scenario() -> None:
    c = config.resolve({})
    assert c["scenario"]["positions"] == PAPER_POSITIONS
    assert (c["control"]["mu"], c["esc"]["omega0"], c["esc"]["omega_l"], c["esc"]["omega_h"],
            c["esc"]["a"], c["esc"]["k"]) == (50.0, 400.0, 4.0, 25.0, 0.5, 55.0)
    assert c["channel"]["r_min"] == 50.0 and c["channel"]["r_x"] == 150.0
    assert c["neighbours"]["rule"] == "range" and c["sim"]["duration"] == 30.0
    assert c["esc"]["j_source"] == "model" and c["channel"]["j_scale"] == 100.0


def test_set_overrides_and_file_table() -> None:
    c = config.resolve({"esc": {"a": 2}}, ["esc.omega0=10", "seed=7", 'esc.j_source="oracle"'])
    assert c["esc"]["a"] == 2.0 and c["esc"]["omega0"] == 10.0
    assert c["run"]["seed"] == 7 and c["esc"]["j_source"] == "oracle"


def test_chain_and_grid_scenarios() -> None:
    c = config.resolve({}, ['scenario.name="chain"', "scenario.n=6"])
    assert c["scenario"]["positions"] == [[40.0 * i, 0.0] for i in range(6)]
    assert c["neighbours"]["rule"] == "fixed"
    assert c["neighbours"]["links"] == [[i, i + 1] for i in range(5)]
    g = config.resolve({}, ['scenario.name="grid"', "scenario.n=16", "seed=3"])
    assert len(g["scenario"]["positions"]) == 16
    g2 = config.resolve({}, ['scenario.name="grid"', "scenario.n=16", "seed=4"])
    assert g["scenario"]["positions"] != g2["scenario"]["positions"]  # jitter from the seed


def test_preset_sets_delay_and_user_keys_win() -> None:
    c = config.resolve({}, ['radio.preset="wifi-adhoc"'])
    assert (c["radio"]["latency_ms"], c["radio"]["jitter_ms"]) == pytest.approx((10.0, 13.0))
    c = config.resolve({}, ['radio.preset="wifi-adhoc"', "radio.jitter_ms=5"])
    assert c["radio"]["jitter_ms"] == 5.0


def test_dumped_config_resolves_to_itself() -> None:
    c = config.resolve({}, ['scenario.name="grid"', "scenario.n=9", "seed=11", "esc.a=1.5"])
    again = config.resolve(tomllib.loads(config.dumps(c)))
    assert again == c


BAD = [
    (["sim.dt=-0.001"], "sim.dt"),
    (["sim.dt=0"], "sim.dt"),
    (["sim.dtt=1"], "sim.dtt"),
    (["simulation.dt=1"], "simulation"),
    (['esc.a="big"'], "esc.a"),
    (["esc.k=true"], "esc.k"),
    (["sim.dt=0.01"], "sim.dt"),  # too coarse for omega0 = 400 rad/s
    (['esc.j_source="packets"', 'esc.tuning="paper"', "radio.beacon_hz=100"], "radio.beacon_hz"),
    (['esc.j_source="packets"', 'esc.tuning="measured-2026"', "radio.beacon_hz=2"], "radio.beacon_hz"),  # 10 rad/s
    (["scenario.positions=[[0, 0]]"], "scenario.positions"),
    (["scenario.positions=[[0, 0], [5, 5], [0, 0]]"], "scenario.positions"),
    (["radio.extra_loss=1.5"], "radio.extra_loss"),
    (['esc.j_source="measured"'], "esc.j_source"),
    (['neighbours.rule="voronoi"'], "neighbours.rule"),
    (["radio.beacon_hz=3000"], "radio.beacon_hz"),
    (["esc.rhat_max=0.5"], "esc.rhat_max"),
    (['scenario.name="custom"'], "scenario.positions"),
    (["run.seed=-1"], "run.seed"),
    (["sim.duration=nan"], "sim.duration"),
    (["channel.snr0=-1e7"], "channel.snr0"),
    (['radio.preset="5g"'], "radio.preset"),
    (["neighbours.links=[[0, 99]]"], "neighbours.links"),
    (["scenario.n=1", 'scenario.name="chain"'], "scenario.n"),
]


@pytest.mark.parametrize(("sets", "key"), BAD, ids=[b[1] + ":" + b[0][-1] for b in BAD])
def test_bad_configuration_names_the_key(sets: list[str], key: str) -> None:
    with pytest.raises(config.ConfigError, match=key.replace(".", r"\.")):
        config.resolve({}, sets)


def test_unknown_top_level_key_in_file() -> None:
    with pytest.raises(config.ConfigError, match="speed"):
        config.resolve({"speed": 3})


def test_missing_and_malformed_files(tmp_path) -> None:
    with pytest.raises(config.ConfigError, match="not found"):
        config.load(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[sim\nduration = 3\n")
    with pytest.raises(config.ConfigError, match="not valid TOML"):
        config.load(bad)
