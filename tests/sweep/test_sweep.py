"""cosim sweep and cosim report: grid, CSVs, resume, failures, Dask, report from CSV alone.

Runs are short (sim.duration = 0.2 s) and use at most two local jobs.
"""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import tomllib
from pathlib import Path

import pytest

from cosim import config, sweep
from cosim.cli import main
from cosim.outputs.run_folder import load_timeseries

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


#: put on the spawned workers' path (sitecustomize runs when a worker's interpreter starts):
#: a run with radio.latency_ms = 10 and seed 1 raises, one with latency 0 and seed 2 kills
#: its worker process; the sweep's own code has no such hook
FAULTY_WORKERS = """
import os
from cosim.sim import kernel

_run = kernel.Simulation.run

def run(self, *a, **kw):
    key = (self.cfg["radio"]["latency_ms"], self.cfg["run"]["seed"])
    if key == (10.0, 1):
        raise RuntimeError("injected failure")
    if key == (0.0, 2):
        os._exit(17)
    return _run(self, *a, **kw)

kernel.Simulation.run = run
"""


def test_failing_and_crashing_runs_are_recorded(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "fail"
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(FAULTY_WORKERS)
    path = os.environ.get("PYTHONPATH")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(hook), *([path] if path else [])]))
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
    if path is None:
        monkeypatch.delenv("PYTHONPATH")
    else:
        monkeypatch.setenv("PYTHONPATH", path)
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
        (["radio.latency_ms=0,10", "radio.latency_ms=20"], ["--grid", "radio.latency_ms", "twice"]),
    ],
)
def test_grid_errors_before_any_run(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                    grid: list[str], words: list[str]) -> None:
    out = tmp_path / "bad"
    args = ["sweep", *SHORT, "--seeds", "1", "--out", str(out)]
    for g in grid:
        args += ["--grid", g]
    assert main(args) == 2
    raw = capsys.readouterr().err
    assert len(raw.strip().splitlines()) == 1, raw  # one line, whatever its length
    err = " ".join(raw.split())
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
    """SIGINT to the sweep's process group (a terminal's Ctrl-C) while runs are going: sent
    as soon as the first (short) run is written, while the second, of 20 s simulated
    (over half a second of wall time on any machine), is going, so that some runs are done
    and some are not however fast or loaded the machine is."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "int"
    grid = "sim.duration=0.5,20,21,22"
    args = [sys.executable, "-m", "cosim", "sweep", "--grid", grid, "--seeds", "1", "--jobs", "1",
            "--out", str(out), "--quiet", "--no-report"]
    p = subprocess.Popen(args, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 300
        # the digest is a run's last file (cosim.outputs.run_folder.write_run): its summary alone, written
        # before it, let a SIGINT on a loaded machine land between the two and leave no run done
        while time.monotonic() < deadline and not list(out.glob("runs/*/digest.json")) and p.poll() is None:
            time.sleep(0.02)
        os.killpg(p.pid, signal.SIGINT)
        assert p.wait(timeout=120) == 130
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    _, rows = rows_of(out / "results.csv")
    done = [r for r in rows if r["status"] == "ok"]
    assert 1 <= len(done) < 4
    assert all(sweep.is_complete(out / "runs" / r["run"]) for r in done)
    plan = sweep.make_plan({}, [sweep.parse_grid(grid)], 1, out, [])
    before = summaries(out)
    stats = sweep.run_plan(plan, jobs=2)
    assert stats.skipped == len(done) and stats.done == 4 - len(done)
    after = summaries(out)
    assert all(after[r["run"]] == before[r["run"]] for r in done)


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def test_duplicate_axes_in_the_sweep_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "s.toml"
    f.write_text('[sweep.grid]\nradio.latency_ms = [0, 10]\n"radio.latency_ms" = [20]\n')
    assert main(["sweep", str(f), "--out", str(tmp_path / "o"), "--dry-run"]) == 2
    line = one_line(capsys.readouterr().err)
    assert "sweep.grid" in line and "radio.latency_ms" in line and "twice" in line


@pytest.mark.parametrize("where", ["flag", "file"])
def test_unknown_metric_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture[str], where: str) -> None:
    out = tmp_path / "m"
    args = ["sweep", *SHORT, "--grid", "radio.latency_ms=0,10", "--seeds", "1", "--jobs", "1",
            "--out", str(out), "--quiet"]
    if where == "flag":
        args += ["--metric", "spacing_median", "--metric", "nosuchmetric"]
    else:
        f = tmp_path / "s.toml"
        f.write_text("[sweep]\nmetrics = ['spacing_median', 'nosuchmetric']\n")
        args.insert(1, str(f))
    assert main(args) == 2
    line = one_line(capsys.readouterr().err)
    assert "'nosuchmetric'" in line and ("--metric" if where == "flag" else "sweep.metrics") in line
    assert "spacing_median" in line and "packets.lost_by_cause.<name>" in line  # the known ones
    assert not out.exists()


def test_every_measure_of_a_sweep_is_a_known_metric(small: Path, tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    """The list of known metrics is the measures a sweep writes (checked on a real results.csv)."""
    measures = sweep.measure_columns(sweep.read_results(small / "results.csv"))
    assert "packets.lost_by_cause.outage" in measures and "tail_speed_rms" in measures
    assert sweep.check_metrics(measures) == measures
    with pytest.raises(config.ConfigError, match="did you mean spacing_median"):
        sweep.check_metrics(["spacing_medain"])
    # cosim report refuses one too (knowing the CSV's own columns)
    capsys.readouterr()
    assert main(["report", str(small), "--metric", "nosuchmetric", "--quiet", "--no-figures"]) == 2
    assert "nosuchmetric" in one_line(capsys.readouterr().err)


def test_resume_reruns_runs_whose_files_do_not_match_their_digest(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "dig"
    args = ["sweep", *SHORT, "--grid", "radio.latency_ms=0,10", "--seeds", "1", "--jobs", "1",
            "--out", str(out), "--quiet", "--no-report"]
    assert main(args) == 0
    _, rows = rows_of(out / "results.csv")
    truncated, tampered = (out / "runs" / r["run"] for r in rows)
    true_spacing = rows[1]["spacing_median"]
    npz = truncated / "timeseries.npz"
    npz.write_bytes(npz.read_bytes()[: npz.stat().st_size // 2])
    s = json.loads((tampered / "summary.json").read_text())
    s["spacing_median"] = 1234.5  # still complete: true
    (tampered / "summary.json").write_text(json.dumps(s))
    assert not sweep.is_complete(truncated) and not sweep.is_complete(tampered)
    capsys.readouterr()
    assert main(args) == 0
    line = one_line(capsys.readouterr().err)  # said, on one line, which and why
    assert "2 run(s) run again" in line
    assert f"{truncated.name} (timeseries.npz does not match digest.json)" in line
    assert f"{tampered.name} (summary.json does not match digest.json)" in line
    _, again = rows_of(out / "results.csv")
    assert again[1]["spacing_median"] == true_spacing and all(r["status"] == "ok" for r in again)
    assert sweep.is_complete(truncated) and sweep.is_complete(tampered)
    assert load_timeseries(npz)["t"].size > 0
    # a run folder without digest.json (or from before digests) is not trusted either
    (tampered / "digest.json").unlink()
    assert sweep.run_state(tampered) == ("mismatch", "no digest.json")
    plan = sweep.make_plan({}, [sweep.parse_grid("radio.latency_ms=0,10")], 1, out, ["sim.duration=0.2"])
    row = sweep.read_row(tampered, next(sp for sp in plan.runs if sp.name == tampered.name))
    assert row["status"] == "pending" and "digest.json" in row["error"] and "spacing_median" not in row


def test_another_grid_into_a_sweep_folder_is_refused_or_extends_it(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "grid"

    def sweep_args(values: str, *more: str) -> list[str]:
        return ["sweep", *SHORT, "--grid", f"radio.latency_ms={values}", "--seeds", "1", "--jobs", "1",
                "--out", str(out), "--quiet", "--no-report", *more]

    assert main(sweep_args("0,10")) == 0
    results = (out / "results.csv").read_bytes()
    before = summaries(out)
    capsys.readouterr()
    # another grid: refused, results.csv untouched, the message says what to do
    assert main(sweep_args("0,20")) == 2
    line = one_line(capsys.readouterr().err)
    assert str(out) in line and "another --out" in line
    assert main(sweep_args("0,20", "--extend")) == 2  # --extend cannot drop the run at 10 ms
    assert "another --out" in one_line(capsys.readouterr().err)
    assert main(sweep_args("0,10,20")) == 2  # a superset: refused without --extend, which it names
    assert "--extend" in one_line(capsys.readouterr().err)
    assert (out / "results.csv").read_bytes() == results
    # --extend: the new value runs, the two runs there are kept as they were
    assert main(sweep_args("0,10,20", "--extend")) == 0
    _, rows = rows_of(out / "results.csv")
    assert [(r["radio.latency_ms"], r["status"]) for r in rows] == [("0", "ok"), ("10", "ok"), ("20", "ok")]
    after = summaries(out)
    assert {k: after[k] for k in before} == before and len(after) == 3
    # and the extended sweep resumes as itself
    assert main(sweep_args("0,10,20")) == 0
    assert summaries(out) == after
    # a folder that holds no sweep, and a path that cannot be a folder: refused, nothing written
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    (tmp_path / "afile").write_text("x")
    for where in (tmp_path / "other", tmp_path / "afile" / "sub"):
        assert main(["sweep", *SHORT, "--seeds", "1", "--out", str(where), "--quiet"]) == 2
        assert str(where) in one_line(capsys.readouterr().err)
    assert [p.name for p in (tmp_path / "other").iterdir()] == ["notes.txt"]


def _descendants(pid: int) -> list[tuple[int, str]]:
    """(pid, start time) of every process descending from ``pid`` (from /proc)."""
    import os

    parent: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            stat = _stat(int(entry))
            if stat is not None:
                parent[int(entry)] = int(stat[1])
    found, frontier = [], [pid]
    while frontier:
        p = frontier.pop()
        for child, ppid in parent.items():
            if ppid == p:
                stat = _stat(child)
                if stat is not None:
                    found.append((child, stat[19]))
                    frontier.append(child)
    return found


def _stat(pid: int) -> list[str] | None:
    """Fields 3.. of /proc/PID/stat (state, ppid, ...; field 22, the start time, at [19])."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text[text.rindex(")") + 2:].split()


def _alive(procs: list[tuple[int, str]]) -> list[int]:
    """Those of ``procs`` still running (the same process: same start time; a zombie is dead)."""
    out = []
    for pid, start in procs:
        stat = _stat(pid)
        if stat is not None and stat[19] == start and stat[0] not in ("Z", "X"):
            out.append(pid)
    return out


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="finds the workers through /proc")
def test_workers_die_when_the_sweep_is_killed(tmp_path: Path) -> None:
    """SIGKILL the sweep's process while its two workers simulate: every process it
    started (the workers and multiprocessing's resource tracker) is gone soon after."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "killed"
    p = subprocess.Popen([sys.executable, "-m", "cosim", "sweep", "--set", "sim.duration=120", "--grid",
                          "radio.latency_ms=0,10", "--seeds", "1", "--jobs", "2", "--out", str(out), "--quiet",
                          "--no-report"], start_new_session=True, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    procs: list[tuple[int, str]] = []
    try:
        deadline = time.monotonic() + 300
        while len(list(out.glob("runs/*/.started"))) < 2:  # both workers are simulating
            assert p.poll() is None and time.monotonic() < deadline, "the sweep's runs never started"
            time.sleep(0.1)
        procs = _descendants(p.pid)
        workers = {int((m).read_text()) for m in out.glob("runs/*/.started")}
        assert workers <= {pid for pid, _ in procs} and len(workers) == 2
        os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
        deadline = time.monotonic() + 20
        while _alive(procs) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _alive(procs), f"still running 20 s after the sweep was killed: {_alive(procs)}"
    finally:
        for pid in _alive(procs):
            os.kill(pid, signal.SIGKILL)
        if p.poll() is None:
            p.kill()
            p.wait()


def test_a_sweep_folder_in_use_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The folder's lock is held (here by this process, through its own open of the lock
    file): the sweep is refused, naming the holder's pid, and runs nothing."""
    import os

    from cosim.outputs import outdir

    out = tmp_path / "busy"
    with outdir.claim(out):
        assert main(["sweep", *SHORT, "--seeds", "1", "--out", str(out), "--quiet"]) == 2
        line = one_line(capsys.readouterr().err)
        assert str(out) in line and f"pid {os.getpid()}" in line
        assert outdir.contents(out) == []


def test_a_sub_table_key_is_a_grid_axis() -> None:
    """``radio.mac.kind`` (a key of the ``[radio.mac]`` sub-table) sweeps like any key,
    next to the file's own keys of that sub-table."""
    table = {"radio": {"mac": {"queue_len": 2}}}
    plan = sweep.make_plan(table, [sweep.parse_grid('radio.mac.kind="csma","tdma"')], 1, "x", ["sim.duration=0.2"])
    got = [(r.cfg["radio"]["mac"]["kind"], r.cfg["radio"]["mac"]["queue_len"]) for r in plan.runs]
    assert got == [("csma", 2), ("tdma", 2)]
    assert all("radio.mac.kind=" in r.name for r in plan.runs)
    with pytest.raises(config.ConfigError, match=r"section\.key"):
        sweep.parse_grid("radio.mac.kind.x=1,2")


def table_results() -> sweep.Results:
    """results.csv of a one-axis grid, two points of two seeds: every default measure (some
    equal for both seeds, as a deterministic one is) and estimate_error_median_tail."""
    measures = [*sweep.DEFAULT_METRICS, "estimate_error_median_tail"]
    cols = ["run", "radio.latency_ms", "seed", "status", "error", *measures]
    rows = []
    for lat in ("0", "20"):
        for seed in (1, 2):
            r = {"run": f"lat{lat}s{seed}", "radio.latency_ms": lat, "seed": str(seed), "status": "ok", "error": ""}
            for k, m in enumerate(measures):
                r[m] = repr(0.1 * (k + 1) + (0.0 if k % 2 else 0.01 * seed))  # odd k: the same for both seeds
            rows.append(r)
    return sweep.Results(["radio.latency_ms"], cols, rows)


@pytest.mark.parametrize("width", [80, 120])
def test_the_aggregate_table_fits_and_prints_no_zero_interval(width: int) -> None:
    """At 80 and 120 columns: every header whole on one line (never broken inside a name),
    no line wider than the console; a measure equal for every seed prints its value alone
    (no ``± 0``), with a caption saying what that means, and one that varies its ``±``."""
    import io

    from rich.console import Console

    from cosim.cli.report import print_aggregate

    res = table_results()
    _, agg = sweep.aggregate(res)
    out = io.StringIO()
    print_aggregate(res, agg, [*sweep.DEFAULT_METRICS, "estimate_error_median_tail"],
                    Console(file=out, width=width, color_system=None), title="sweep x")
    text = out.getvalue()
    lines = text.splitlines()
    assert max(len(ln) for ln in lines) <= width
    for m in [*sweep.DEFAULT_METRICS, "estimate_error_median_tail"]:
        assert any(f" {m} " in ln for ln in lines), (m, text)
    assert not re.search(r"± 0(?![.\d])", text), text
    assert "0.2 " in text.replace("│", " ")  # the first measure equal for both seeds: its value alone
    assert "0.115 ± 0.064" in text  # the first that varies: mean 0.115 of 0.11 and 0.12
    assert sweep.NO_INTERVAL in " ".join(text.split())


def test_a_zero_width_interval_is_exactly_zero() -> None:
    """Equal values give half-width 0 (not the rounding of their sum), printed as the value alone."""
    assert sweep.t_ci95([0.1, 0.1, 0.1])[1] == 0.0
    assert sweep.interval_text(0.1, 0.0) == sweep.interval_text(0.1, None) == "0.1"
    assert sweep.interval_text(62.41, 0.0171) == "62.41 ± 0.017"
    assert sweep.without_interval("0.1") and sweep.without_interval("0.1 (n=1)")
    assert not any(map(sweep.without_interval, ["–", "– (n=0)", "62.41 ± 0.017"]))


def test_no_caption_for_a_table_of_dashes() -> None:
    """A measure no run had (``– (n=0)``) is no value without ±: its table has no caption."""
    import io

    from rich.console import Console

    from cosim.cli.report import print_aggregate

    res = table_results()
    for r in res.rows:
        r["convergence_time_s"] = ""
    _, agg = sweep.aggregate(res)
    out = io.StringIO()
    print_aggregate(res, agg, ["convergence_time_s"], Console(file=out, width=80, color_system=None))
    assert "– (n=0)" in out.getvalue() and sweep.NO_INTERVAL not in " ".join(out.getvalue().split())


def _tree(d: Path) -> dict[str, bytes]:
    """Every file under ``d`` (not following links) and its bytes."""
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file() and not p.is_symlink()}


@pytest.mark.parametrize("what", ["a run", "runs", "figures"])
def test_a_sweep_never_writes_through_a_link(tmp_path: Path, capsys: pytest.CaptureFixture[str], what: str) -> None:
    """A run folder (or runs/, or figures/) replaced by a link to another folder: the resume
    (and cosim report) is refused with one line naming it, and nothing is written there or in
    the sweep folder."""
    out = tmp_path / "sw"
    args = ["sweep", *SHORT, "--grid", "radio.latency_ms=0,10", "--seeds", "1", "--jobs", "1",
            "--out", str(out), "--quiet"]
    assert main(args) == 0
    _, rows = rows_of(out / "results.csv")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "config.toml").write_text("mine = true\n")
    (elsewhere / "summary.json").write_text('{"mine": true}\n')
    replaced = {"a run": out / "runs" / rows[0]["run"], "runs": out / "runs", "figures": out / "figures"}[what]
    shutil.rmtree(replaced)
    replaced.symlink_to(elsewhere, target_is_directory=True)
    mine, before = _tree(elsewhere), _tree(out)
    capsys.readouterr()
    for argv in (args, ["report", str(out), "--html"]):
        assert main(argv) == 2
        line = one_line(capsys.readouterr().err)
        assert f"{replaced.relative_to(out)} (to {elsewhere})" in line and "symbolic link" in line, line
        assert _tree(elsewhere) == mine and _tree(out) == before


def test_a_run_folder_linked_during_the_sweep_is_not_written_through(tmp_path: Path) -> None:
    """The worker checks again before it writes (a link made after the sweep's check): the run
    fails, naming the link, and the folder it leads to is left as it was."""
    from cosim.sweep.execute import execute

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "summary.json").write_text('{"mine": true}\n')
    d = tmp_path / "sw" / "runs" / "r"
    d.parent.mkdir(parents=True)
    d.symlink_to(elsewhere, target_is_directory=True)
    res = execute({"name": "r", "cfg": config.resolve({}, ["sim.duration=0.05"]), "dir": str(d), "figures": False})
    assert res["status"] == "failed" and f"{d} is a symbolic link (to {elsewhere}): not written through" in res["error"]
    assert [p.name for p in elsewhere.iterdir()] == ["summary.json"]
