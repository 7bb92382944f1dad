"""Every command once, as a user types it, in a subprocess: it exits 0 and writes what it says.

`.ci/run` runs this file beside the fingerprints on the newest versions `pyproject.toml`
allows too, so that an install without the lock is checked command by command.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.net import auth, zsession
from tests.zenoh.zhelpers import run_pieces

COSIM = [sys.executable, "-m", "cosim"]
SHORT = ["--set", "sim.duration=0.2"]
TIMEOUT = 600  # s: a bound on a hung command, not a measure of speed


def cosim(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    p = subprocess.run([*COSIM, *args], cwd=cwd, capture_output=True, text=True, timeout=TIMEOUT,
                       stdin=subprocess.DEVNULL)
    assert p.returncode == 0, f"cosim {' '.join(args)} exited {p.returncode}:\n{p.stderr[-3000:]}"
    return p


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("smoke")
    cosim("run", *SHORT, "--seed", "3", "--out", str(d / "run"), "--quiet", "--mcap", cwd=d)
    return d / "run"


def test_run(run_dir: Path) -> None:
    s = json.loads((run_dir / "summary.json").read_text())
    assert s["complete"] and s["seed"] == 3 and s["sim_time_s"] == pytest.approx(0.2)
    for f in ("config.toml", "timeseries.npz", "digest.json", "run.mcap", "figures/formation.png"):
        assert (run_dir / f).is_file(), f


def test_config_and_radio(tmp_path: Path) -> None:
    keys = cosim("config", "--keys", cwd=tmp_path).stdout
    assert "esc.j_source" in keys and "radio.beacon_hz" in keys
    resolved = cosim("config", "--set", "scenario.n=4", "--set", 'scenario.name="chain"', cwd=tmp_path).stdout
    assert "chain" in resolved
    out = cosim("radio", "--out", str(tmp_path / "radio"), cwd=tmp_path).stdout
    assert "68.1" in out  # r* of the paper's channel, m
    assert (tmp_path / "radio" / "fig1_outage.png").is_file()


def test_export_and_report_of_a_run(run_dir: Path) -> None:
    cosim("export", str(run_dir), "--animate", "--quiet", cwd=run_dir.parent)
    assert (run_dir / "figures" / "formation.gif").is_file()
    cosim("report", str(run_dir), "--html", "--quiet", cwd=run_dir.parent)
    assert (run_dir / "report.html").stat().st_size > 1000


def test_sweep_and_report(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    cosim("sweep", *SHORT, "--grid", "radio.latency_ms=0,5", "--seeds", "2", "--jobs", "1", "--out", str(out),
          "--quiet", cwd=tmp_path)
    rows = (out / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 2
    table = cosim("report", str(out), cwd=tmp_path).stdout
    assert "latency" in table


def test_deploy(tmp_path: Path) -> None:
    out = tmp_path / "dep"
    cosim("deploy", "-P", "2", *SHORT, "--out", str(out), "--quiet", "--no-figures", cwd=tmp_path)
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] and s["deploy"]["processes"] == 2


def test_coordinator_and_agents(tmp_path: Path) -> None:
    secret = auth.write_secret_file(tmp_path / "secret", auth.new_secret())
    endpoint = f"tcp/127.0.0.1:{zsession.free_port()}"
    out = tmp_path / "pieces"
    common = ["--run-id", "smoke", "--secret-file", str(secret)]
    codes, _ = run_pieces(tmp_path, [*common, *SHORT, "--set", "deploy.startup_timeout_s=300", "--listen", endpoint,
                                     "--out", str(out), "--quiet", "--no-figures"],
                          [[*common, "--agents", ids, "--connect", endpoint, "--quiet"] for ids in ("0-4", "5-9")],
                          TIMEOUT)
    assert codes == [0, 0, 0], codes
    assert json.loads((out / "summary.json").read_text())["complete"]
