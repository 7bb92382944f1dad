"""``cosim run``: what it writes, and how it refuses a bad configuration."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cosim.cli import main
from cosim.output import load_timeseries

REQUIRED = {
    "seed", "complete", "sim_time_s", "wall_time_s", "rtf", "r_star", "j_source", "transport",
    "links_final", "estimate_error_median", "estimate_error_max", "convergence_time_s",
    "spacing_min", "spacing_median", "spacing_max", "connected_throughout", "lambda2_min",
    "hull_area_initial", "hull_area_final", "packets", "outage_estimate_error",
}


def test_run_writes_outputs_and_config_reproduces(tmp_path: Path) -> None:
    out = tmp_path / "a"
    assert main(["run", "--set", "sim.duration=0.3", "--set", 'esc.j_source="packets"',
                 "--seed", "5", "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert REQUIRED <= set(s)
    assert s["seed"] == 5 and s["complete"] is True and s["j_source"] == "packets"
    assert set(s["packets"]) >= {"sent", "delivered", "lost", "late", "rejected"}
    for f in ("formation.png", "estimates.png", "outage.png"):
        assert (out / "figures" / f).stat().st_size > 1000
    ts = load_timeseries(out / "timeseries.npz")
    assert int(ts["seed"]) == 5 and ts["positions"].shape[1:] == (10, 2)
    # the written config alone reproduces the run
    again = tmp_path / "b"
    assert main(["run", str(out / "config.toml"), "--out", str(again), "--quiet", "--no-figures"]) == 0
    s2 = json.loads((again / "summary.json").read_text())
    for k in REQUIRED - {"wall_time_s", "rtf"}:
        assert s2[k] == s[k], k
    ts2 = load_timeseries(again / "timeseries.npz")
    for k in ts:
        assert np.array_equal(ts[k], ts2[k], equal_nan=True), k


def test_bad_configuration_stops_before_the_run(tmp_path: Path, capsys) -> None:
    out = tmp_path / "never"
    code = main(["run", "--set", "sim.dt=-1", "--out", str(out), "--quiet"])
    assert code == 2
    assert "sim.dt" in capsys.readouterr().err
    assert not out.exists()


def test_bad_configuration_file(tmp_path: Path, capsys) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text('[esc]\nj_source = "telepathy"\n')
    assert main(["run", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "esc.j_source" in err and "telepathy" in err


def test_readme_configuration_reference_is_current() -> None:
    from cosim.config_cmd import keys_markdown

    readme = (Path(__file__).parents[2] / "README.md").read_text()
    assert keys_markdown() in readme, "regenerate the README table with `cosim config --keys`"
