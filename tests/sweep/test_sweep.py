"""cosim sweep and cosim report: grid, CSVs, resume, failures, Dask, report from CSV alone.

Runs are short (sim.duration = 0.2 s) and use at most two local jobs.
"""

from __future__ import annotations

import csv
import shutil
import tomllib
from pathlib import Path

import pytest

from cosim import config, sweep
from cosim.cli import main

SHORT = ["--set", "sim.duration=0.2"]
METRICS = ["--metric", "spacing_median", "--metric", "estimate_error_median"]


def rows_of(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with path.open(newline="") as f:
        r = csv.DictReader(f)
        return list(r.fieldnames or []), list(r)


def summaries(out: Path) -> dict[str, tuple[int, int]]:
    """run folder name -> (inode, mtime_ns) of its summary.json."""
    return {p.parent.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in (out / "runs").glob("*/summary.json")}


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 2 x 2 grid, 2 seeds: 8 runs on two local processes."""
    out = tmp_path_factory.mktemp("sweep") / "small"
    code = main(["sweep", *SHORT, "--grid", "radio.latency_ms=0,10", "--grid", "control.mu=25,50",
                 "--seeds", "2", "--jobs", "2", "--out", str(out), *METRICS])
    assert code == 0
    return out


def test_small_grid_results_and_aggregate(small: Path) -> None:
    cols, rows = rows_of(small / "results.csv")
    assert cols[:6] == ["run", "radio.latency_ms", "control.mu", "seed", "status", "error"]
    assert len(rows) == 8
    assert {(r["radio.latency_ms"], r["control.mu"], r["seed"]) for r in rows} == {
        (lat, mu, s) for lat in ("0", "10") for mu in ("25", "50") for s in ("1", "2")}
    assert all(r["status"] == "ok" and r["error"] == "" for r in rows)
    for c in ("spacing_median", "packets.sent", "packets.lost_by_cause.outage", "packets.loss_ratio",
              "tail_spacing_range_median", "convergence_time_s"):
        assert c in cols
    for r in rows:
        d = small / "runs" / r["run"]
        assert sweep.is_complete(d)
        cfg = tomllib.loads((d / "config.toml").read_text())
        assert cfg["radio"]["latency_ms"] == float(r["radio.latency_ms"])
        assert cfg["control"]["mu"] == float(r["control.mu"])
        assert cfg["run"]["seed"] == int(r["seed"])
        assert float(r["packets.sent"]) > 0
    acols, agg = rows_of(small / "aggregate.csv")
    assert acols[:5] == ["radio.latency_ms", "control.mu", "runs", "ok", "failed"]
    assert len(agg) == 4
    assert all(a["runs"] == "2" and a["ok"] == "2" and a["failed"] == "0" for a in agg)
    for m in ("spacing_median", "packets.sent", "connected_throughout"):
        assert {f"{m}.mean", f"{m}.ci95", f"{m}.n"} <= set(acols)
    # the mean is the mean of the seeds' values
    a0 = next(a for a in agg if a["radio.latency_ms"] == "10" and a["control.mu"] == "50")
    vals = [float(r["spacing_median"]) for r in rows if r["radio.latency_ms"] == "10" and r["control.mu"] == "50"]
    assert float(a0["spacing_median.mean"]) == pytest.approx(sum(vals) / 2)
    assert (small / "figures" / "spacing_median__vs__radio.latency_ms.png").exists()
    assert (small / "figures" / "spacing_median__heatmap.png").exists()
    assert (small / "sweep.json").exists()


def test_resume_skips_complete_runs(small: Path, capsys: pytest.CaptureFixture[str]) -> None:
    before = summaries(small)
    assert len(before) == 8
    capsys.readouterr()
    assert main(["sweep", *SHORT, "--grid", "radio.latency_ms=0,10", "--grid", "control.mu=25,50",
                 "--seeds", "2", "--jobs", "2", "--out", str(small), *METRICS]) == 0
    assert "8 skipped as already complete" in " ".join(capsys.readouterr().err.split())
    assert summaries(small) == before  # not one run was written again
    # remove one run's summary: only that run runs again
    victim = sorted(before)[3]
    (small / "runs" / victim / "summary.json").unlink()
    table: dict[str, object] = {}
    axes = [sweep.parse_grid("radio.latency_ms=0,10"), sweep.parse_grid("control.mu=25,50")]
    plan = sweep.make_plan(table, axes, 2, small, ["sim.duration=0.2"])
    stats = sweep.run_plan(plan, jobs=1)
    assert (stats.skipped, stats.done, stats.failed) == (7, 1, 0)
    after = summaries(small)
    assert set(after) == set(before)
    assert {k: v for k, v in after.items() if k != victim} == {k: v for k, v in before.items() if k != victim}
    assert sweep.is_complete(small / "runs" / victim)


def test_failing_and_crashing_runs_are_recorded(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "fail"
    # one run raises, another kills its worker process; the other two finish
    monkeypatch.setenv(sweep.INJECT_ENV, "raise:radio.latency_ms=10__seed=1;exit:radio.latency_ms=0__seed=2")
    code = main(["sweep", *SHORT, "--grid", "radio.latency_ms=0,10", "--seeds", "2", "--jobs", "2",
                 "--out", str(out), "--no-report", "--quiet"])
    assert code == 1
    _, rows = rows_of(out / "results.csv")
    status = {(r["radio.latency_ms"], r["seed"]): r for r in rows}
    assert status[("0", "1")]["status"] == "ok"
    assert status[("10", "2")]["status"] == "ok"
    failed, crashed = status[("10", "1")], status[("0", "2")]
    assert failed["status"] == "failed" and "injected failure" in failed["error"]
    assert crashed["status"] == "crashed" and "died" in crashed["error"]
    for r in (failed, crashed):
        d = out / "runs" / r["run"]
        assert (d / "error.txt").exists() and not sweep.is_complete(d)
        assert r["spacing_median"] == ""
    _, agg = rows_of(out / "aggregate.csv")
    assert [(a["runs"], a["ok"], a["failed"]) for a in agg] == [("2", "1", "1"), ("2", "1", "1")]
    # without the fault, the same sweep completes only the two that failed
    monkeypatch.delenv(sweep.INJECT_ENV)
    plan = sweep.make_plan({}, [sweep.parse_grid("radio.latency_ms=0,10")], 2, out, ["sim.duration=0.2"])
    stats = sweep.run_plan(plan, jobs=2)
    assert (stats.skipped, stats.done, stats.failed) == (2, 2, 0)
    assert all(sweep.is_complete(plan.run_dir(s)) for s in plan.runs)
    assert not any((plan.run_dir(s) / "error.txt").exists() for s in plan.runs)


def test_dask_local_cluster(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    out = tmp_path / "dask"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        code = main(["sweep", *SHORT, "--grid", "radio.preset=none,wifi-adhoc", "--seeds", "1",
                     "--scheduler", address, "--out", str(out), "--no-report", "--quiet"])
    assert code == 0
    _, rows = rows_of(out / "results.csv")
    assert [(r["radio.preset"], r["status"]) for r in rows] == [("none", "ok"), ("wifi-adhoc", "ok")]
    for r in rows:
        d = out / "runs" / r["run"]
        assert sweep.is_complete(d) and (d / "timeseries.npz").exists() and (d / "extra.json").exists()
        cfg = tomllib.loads((d / "config.toml").read_text())
        assert cfg["radio"]["latency_ms"] == (10.0 if r["radio.preset"] == "wifi-adhoc" else 0.0)


def test_report_rebuilds_from_csv_alone(small: Path, tmp_path: Path) -> None:
    figs = sorted(p.name for p in (small / "figures").glob("*.png"))
    assert figs
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(small / "results.csv", alone / "results.csv")  # no runs, no sweep.json
    assert main(["report", str(alone), *METRICS, "--quiet"]) == 0
    assert sorted(p.name for p in (alone / "figures").glob("*.png")) == figs
    assert (alone / "aggregate.csv").read_text() == (small / "aggregate.csv").read_text()
    # and in place: delete the figures, report draws them again (metrics from sweep.json)
    shutil.rmtree(small / "figures")
    (small / "aggregate.csv").unlink()
    assert main(["report", str(small), "--quiet"]) == 0
    assert sorted(p.name for p in (small / "figures").glob("*.png")) == figs
    assert (small / "aggregate.csv").exists()


@pytest.mark.parametrize(
    ("grid", "words"),
    [
        (["radio.latencyy_ms=0,10"], ["radio.latencyy_ms"]),
        (["control.mu=fast,slow"], ["control.mu", "number"]),
        (["radio.latency_ms=0,10,-5"], ["radio.latency_ms=-5", ">= 0"]),
        (["radio.preset=none,lora"], ["radio.preset", "lora"]),
        (["radio.beacon_hz=1000,300"], ["radio.beacon_hz"]),  # 300 Hz is no whole number of 1 ms ticks
        (["seed=1,2"], ["--seeds"]),
        (["radio.latency_ms=0,0"], ["repeats"]),
        (["nodot=1"], ["section.key"]),
    ],
)
def test_grid_errors_before_any_run(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                    grid: list[str], words: list[str]) -> None:
    out = tmp_path / "bad"
    args = ["sweep", *SHORT, "--seeds", "1", "--out", str(out)]
    for g in grid:
        args += ["--grid", g]
    assert main(args) == 2
    err = " ".join(capsys.readouterr().err.split())
    for w in words:
        assert w in err
    assert not out.exists()  # nothing ran, nothing was written


def test_sweep_table_in_the_config(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "s.toml"
    f.write_text(
        "[sim]\nduration = 0.2\n\n"
        "[sweep]\nseeds = 3\nmetrics = ['spacing_median']\n\n"
        "[sweep.grid]\nradio.latency_ms = [0, 20]\n\"control.mu\" = [10, 50, 100]\n"
    )
    assert main(["sweep", str(f), "--out", str(tmp_path / "o"), "--dry-run"]) == 0
    cap = capsys.readouterr()
    assert "2] x control.mu[3] x 3 seeds = 18 runs" in " ".join(cap.err.split())
    assert cap.out.count("todo") == 18
    # a --grid axis replaces the file's axis of the same key, --seeds the seed count
    assert main(["sweep", str(f), "--out", str(tmp_path / "o"), "--dry-run", "--grid", "control.mu=25",
                 "--seeds", "1"]) == 0
    assert capsys.readouterr().out.count("todo") == 2
    f.write_text("[sweep]\nsseeds = 3\n")
    assert main(["sweep", str(f), "--out", str(tmp_path / "o"), "--dry-run"]) == 2
    assert "sweep.sseeds" in capsys.readouterr().err


def test_parse_grid_values() -> None:
    assert sweep.parse_grid("radio.latency_ms=0,5,10").values == (0, 5, 10)
    assert sweep.parse_grid("radio.preset=none,wifi-adhoc").values == ("none", "wifi-adhoc")
    assert sweep.parse_grid("control.extrapolate=true,false").values == (True, False)
    assert sweep.parse_grid("esc.a=[0.5, 2.0]").values == (0.5, 2.0)
    assert sweep.parse_grid("neighbours.links=[[0,1]],[[0,1],[1,2]]").values == ([[0, 1]], [[0, 1], [1, 2]])
    assert sweep.parse_grid("radio.jitter_ms = 0, 13").key == "radio.jitter_ms"
    with pytest.raises(config.ConfigError, match="no values"):
        sweep.parse_grid("radio.jitter_ms=")


def test_run_names_are_deterministic_and_distinct() -> None:
    axes = [sweep.parse_grid("radio.latency_ms=0,10"), sweep.parse_grid("radio.preset=none,wirelesshart")]
    a = sweep.make_plan({}, axes, 2, "x", ["sim.duration=0.2"])
    b = sweep.make_plan({}, axes, 2, "x", ["sim.duration=0.2"])
    assert [s.name for s in a.runs] == [s.name for s in b.runs]
    assert len({s.name for s in a.runs}) == 8
    c = sweep.make_plan({}, axes, 2, "x", ["sim.duration=0.3"])  # another configuration: other folders
    assert not {s.name for s in a.runs} & {s.name for s in c.runs}
    assert a.runs[0].name.startswith("radio.latency_ms=0__radio.preset=none__seed=1__")


def test_t_confidence_interval() -> None:
    mean, half = sweep.t_ci95([1.0, 2.0, 3.0])
    assert mean == 2.0
    assert half == pytest.approx(4.302652729911275 / 3**0.5)
    assert sweep.t_ci95([5.0]) == (5.0, None)


def test_ctrl_c_keeps_what_is_done_and_resumes(tmp_path: Path) -> None:
    """SIGINT to the sweep's process group (a terminal's Ctrl-C) while runs are going."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "int"
    args = [sys.executable, "-m", "cosim", "sweep", "--set", "sim.duration=2", "--grid",
            "radio.latency_ms=0,10,20,30", "--seeds", "1", "--jobs", "1", "--out", str(out), "--quiet",
            "--no-report"]
    p = subprocess.Popen(args, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not list(out.glob("runs/*/summary.json")):
            time.sleep(0.1)
        time.sleep(0.3)
        os.killpg(p.pid, signal.SIGINT)
        assert p.wait(timeout=120) == 130
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    _, rows = rows_of(out / "results.csv")
    done = [r for r in rows if r["status"] == "ok"]
    assert 1 <= len(done) < 4
    assert all(sweep.is_complete(out / "runs" / r["run"]) for r in done)
    plan = sweep.make_plan({}, [sweep.parse_grid("radio.latency_ms=0,10,20,30")], 1, out, ["sim.duration=2"])
    before = summaries(out)
    stats = sweep.run_plan(plan, jobs=2)
    assert stats.skipped == len(done) and stats.done == 4 - len(done)
    after = summaries(out)
    assert all(after[r["run"]] == before[r["run"]] for r in done)
