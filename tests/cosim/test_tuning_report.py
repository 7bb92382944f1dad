"""``cosim run`` and ``summary.json`` say what ran: the estimator, its time constant, the
dither, the gains and the link hold, and which rule of ``esc.tuning`` chose each (issue 29)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cosim import config
from cosim.cli import main
from cosim.config import tuning

PACKETS = ['esc.j_source="packets"']
SLOW = [*PACKETS, 'radio.outage="correlated"', "radio.doppler_hz=3.0"]


def test_independent_fading_names_the_snr_estimator_and_its_rule() -> None:
    e = tuning.explain(config.resolve({}, PACKETS))
    assert (e["tuning"], e["j_source"]) == ("auto", "packets")
    assert (e["estimator"]["kind"], e["estimator"]["tau"]) == ("snr", 0.05)
    assert e["estimator"]["why"].startswith("snr (the received SNR)")
    assert 0.0 < e["estimator"]["lag_s"] <= 0.05
    assert (e["dither"]["a"], e["dither"]["omega0"]) == (3.0, 20.0)
    assert "omega0 = min(20 rad/s" in e["dither"]["why"]
    assert (e["gains"]["variant"], e["gains"]["k"], e["gains"]["decay_clock"]) == ("normalised", 0.3, "settled")
    assert "no hold" in e["links"]["why"] and e["links"]["hold"] == 0.0


def test_slow_fading_names_loss_counting_and_the_hold() -> None:
    cfg = config.resolve({}, SLOW)
    e = tuning.explain(cfg)
    assert (e["estimator"]["kind"], e["estimator"]["tau"]) == ("ewma_time", 0.02)
    assert e["estimator"]["why"].startswith("ewma_time (loss counting)")
    assert e["links"]["hold"] == cfg["neighbours"]["hold"] > cfg["neighbours"]["timeout"]
    assert "1.5 fading memories = 0.2115 s" in e["links"]["why"]  # Clarke at 3 Hz: 0.423 / 3 = 0.141 s
    assert e["gains"]["decay_clock"] == "life" and "decay clock life" in e["gains"]["why"]


def test_a_users_key_is_named_as_the_configuration_and_what_follows_it_as_the_rule() -> None:
    e = tuning.explain(config.resolve({}, [*PACKETS, "estimator.tau=0.3"]))
    assert e["estimator"]["tau"] == 0.3 and "estimator.tau: configuration" in e["estimator"]["why"]
    # the dither follows the user's estimator by the rule (2 / its lag), not by the user
    assert "esc.omega0" not in e["dither"]["why"] and "2 / the estimator's lag 0.2995 s" in e["dither"]["why"]
    assert e["dither"]["omega0"] == pytest.approx(2.0 / e["estimator"]["lag_s"])
    e = tuning.explain(config.resolve({}, [*PACKETS, "esc.k=2.0"]))
    assert e["gains"]["k"] == 2.0 and "esc.k: configuration" in e["gains"]["why"]


def test_paper_gains_say_nothing_was_changed() -> None:
    e = tuning.explain(config.resolve({}, []))
    assert e["rule"].startswith("auto with J from the model")
    assert e["estimator"]["why"] == "estimator.kind: schema default; estimator.tau: schema default"
    e = tuning.explain(config.resolve({}, [*PACKETS, 'esc.tuning="measured"']))
    assert "MEASURED_2026['packets']" in e["dither"]["why"]


def test_cosim_run_prints_and_writes_what_ran(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COLUMNS", "400")  # one line per row: the table's cells do not wrap
    out = tmp_path / "run"
    assert main(["run", *[a for s in SLOW for a in ("--set", s)], "--set", "sim.duration=0.3",
                 "--no-figures", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    cfg = config.resolve(config.load_file(out / "config.toml"))
    assert s["tuning"] == json.loads(json.dumps(tuning.explain(cfg)))
    assert s["tuning"]["estimator"]["kind"] == cfg["estimator"]["kind"] == "ewma_time"
    printed = capsys.readouterr().out
    for text in ("tuning (auto, J from packets)", "ewma_time, tau 0.02 s", "a 3 m, omega0 20 rad/s",
                 "normalised, k 0.3", "neighbour timeout / hold (s)", "ewma_time (loss counting)"):
        assert text in printed, text
