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
    # no fading memory, no fade to outlive: a silence is a collision run or a death
    assert e["links"]["fade_hold"] == 0.0 and "no fade hold" in e["links"]["why"]


def test_slow_fading_names_the_snr_estimator_its_capped_memory_and_the_holds() -> None:
    """Clarke fading at 3 Hz (coherence 0.423 / 3 = 0.141 s): the received SNR over at most
    0.5 s (issue 29; loss counting over 20 ms before), links held through the fades."""
    cfg = config.resolve({}, SLOW)
    e = tuning.explain(cfg)
    assert (e["estimator"]["kind"], e["estimator"]["tau"]) == ("snr", 0.5)
    assert "10 fading memories = 1.41 s, 0.5 s)) = 0.5 s" in e["estimator"]["why"]
    assert e["dither"]["omega0"] == pytest.approx(2.0 / e["estimator"]["lag_s"])  # the dither follows it
    assert e["links"]["hold"] == cfg["neighbours"]["hold"] == 0.5  # the estimator's memory
    assert e["links"]["fade_hold"] == cfg["neighbours"]["fade_hold"] == 20.0
    assert "fade_hold = 20 mean silences" in e["links"]["why"]
    assert e["gains"]["decay_clock"] == "settled"


def test_fading_slower_than_the_snr_can_average_is_counted() -> None:
    """The per-beacon Gauss-Markov chain at 8 Hz, 1 kHz keeps its memory 1.58 s: ten of them
    exceed 5 s, so the losses are counted (ewma_time, 20 ms)."""
    e = tuning.explain(config.resolve({}, [*SLOW, 'radio.fading_model="gauss-markov"', "radio.doppler_hz=8.0"]))
    assert (e["estimator"]["kind"], e["estimator"]["tau"]) == ("ewma_time", 0.02)
    assert e["estimator"]["why"].startswith("ewma_time (loss counting)")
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
    coherence = s["tuning"]["estimator"].pop("coherence_s")  # what the links measured: the run's, not the rule's
    assert coherence["configured"] == pytest.approx(0.141) and coherence["measured"]["links"] > 0
    ran = s["tuning"]["dither"].pop("a_links_m")  # the amplitudes the links ran: the run's too (auto: esc.dither = measured; 0.3 s resolves no coherence, so a0)
    assert ran["links"] == coherence["measured"]["links"] and ran["min"] == ran["max"] == 3.0, ran
    assert s["tuning"] == json.loads(json.dumps(tuning.explain(cfg)))
    assert s["tuning"]["estimator"]["kind"] == cfg["estimator"]["kind"] == "snr"
    printed = capsys.readouterr().out
    for text in ("tuning (auto, J from packets)", "snr, tau 0.5 s", "a 3 m (measured), omega0 4.0",
                 "dither a (m) the links ran",
                 "normalised, k 0.06", "neighbour timeout / hold (s) / fade hold (mean silences)", "0.1 / 0.5 / 20",
                 "snr (the received SNR)"):
        assert text in printed, text
