"""A full disk loses no finished result: what cannot be written where asked goes to a
fallback folder under the system temp dir, named in one line on stderr, exit 1
(``cosim/docs/outputs.md``), for every command that writes a run's outputs.

The disk is a small tmpfs (the ``small_disk`` fixture: root only, else skipped), big
enough for the output folder's lock and a deployment's partial snapshot but not for
the run's final outputs; each test checks that the fallback was used, so a disk that
turned out big enough would fail it rather than pass it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from cosim.net import auth, zsession
from cosim.outputs.io import check_digest

COSIM = [sys.executable, "-m", "cosim"]
ROOT = Path(__file__).parents[2]
TIMEOUT = 600  # s: a bound on a hung command, not a measure of speed
DISK_KIB = 200  #: holds the lock, the configuration and a deployment's partial snapshot, not the outputs
SHORT = ["--set", "sim.duration=0.5", "--seed", "4", "--quiet"]


def _env(tmp: Path) -> dict[str, str]:
    """The commands' environment: the system temp dir (where the fallback goes) is ``tmp``."""
    tmp.mkdir()
    return {**os.environ, "TMPDIR": str(tmp), "PYTHONPATH": str(ROOT)}


def _start(args: list[str], env: dict[str, str], cwd: Path) -> subprocess.Popen[str]:
    return subprocess.Popen([*COSIM, *args], cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _end(procs: list[subprocess.Popen[str]]) -> list[tuple[int, str]]:
    """Each process's exit code and stderr (every one waited for, killed if it hangs)."""
    out = []
    try:
        for p in procs:
            _, err = p.communicate(timeout=TIMEOUT)
            out.append((p.returncode, err))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.communicate()
    return out


def _command(name: str, out: Path, env: dict[str, str], cwd: Path) -> tuple[int, str]:
    """Run ``cosim NAME`` (a coordinator with its two agent processes) into ``out``."""
    if name == "run":
        return _end([_start(["run", *SHORT, "--out", str(out)], env, cwd)])[0]
    if name == "deploy":
        return _end([_start(["deploy", "-P", "2", *SHORT, "--out", str(out)], env, cwd)])[0]
    secret = auth.write_secret_file(cwd / "secret", auth.new_secret())  # not on the small disk
    endpoint = f"tcp/127.0.0.1:{zsession.free_port()}"
    common = ["--run-id", "fulldisk", "--secret-file", str(secret)]
    coord = _start(["coordinator", *common, *SHORT, "--set", "deploy.startup_timeout_s=300", "--listen", endpoint,
                    "--out", str(out)], env, cwd)
    agents = [_start(["agent", *common, "--agents", ids, "--connect", endpoint, "--quiet"], env, cwd)
              for ids in ("0-4", "5-9")]
    ended = _end([coord, *agents])
    assert [c for c, _ in ended[1:]] == [0, 0], ended[1:]
    return ended[0]


@pytest.mark.parametrize(("command", "kib"), [("run", DISK_KIB), ("deploy", DISK_KIB), ("coordinator", DISK_KIB),
                                             ("deploy", 20)])
def test_a_finished_run_on_a_full_disk_goes_to_a_fallback_folder(
        command: str, kib: int, small_disk: Callable[[int], Path], tmp_path: Path) -> None:
    """20 KiB do not even hold a deployment's partial snapshot: the run goes on without it."""
    out = small_disk(kib) / "o"
    tmp = tmp_path / "tmp"
    code, err = _command(command, out, _env(tmp), tmp_path)
    assert "Traceback" not in err, err
    assert code == 1, err
    *before, line = err.splitlines()
    # before it only what a deployment prints to paste, even when --quiet: nothing about the disk
    assert not any("space" in b or "partial" in b for b in before), before
    (fallback,) = tmp.iterdir()
    assert line == (f"cosim {command}: could not write the outputs to {out} (No space left on device); "
                    f"they are in {fallback} instead"), line
    assert fallback.name.startswith(f"cosim-{command}-")
    s = json.loads((fallback / "summary.json").read_text())
    assert s["complete"] is True and s["sim_time_s"] == pytest.approx(0.5) and "partial" not in s
    assert check_digest(fallback, ("config.toml", "summary.json", "timeseries.npz", "figures/formation.png")) is None


SWEEP = ["sweep", "--grid", "sim.duration=0.2,0.3", "--seeds", "2", "--jobs", "1", "--quiet"]


def _results(d: Path) -> list[dict[str, str]]:
    import csv

    with (d / "results.csv").open(newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize(("kib", "runs_written"), [(DISK_KIB, True), (60, False)])
def test_a_sweep_on_a_full_disk_keeps_its_runs_and_writes_its_results_elsewhere(
        kib: int, runs_written: bool, small_disk: Callable[[int], Path], tmp_path: Path) -> None:
    """200 KiB hold the four runs' folders but not the sweep's figures; 60 KiB not even the
    runs: they are recorded as failed, with the reason, and the sweep goes on."""
    from cosim.sweep.plan import is_complete

    out = small_disk(kib) / "sw"
    tmp = tmp_path / "tmp"
    p = subprocess.run([*COSIM, *SWEEP, "--out", str(out)], cwd=tmp_path, env=_env(tmp), capture_output=True,
                       text=True, timeout=TIMEOUT, stdin=subprocess.DEVNULL)
    assert "Traceback" not in p.stderr, p.stderr
    assert p.returncode == 1, p.stderr
    (line,) = p.stderr.splitlines()
    (fallback,) = tmp.iterdir()
    assert line == (f"cosim sweep: could not write results.csv, aggregate.csv and the figures to {out} "
                    f"(No space left on device); they are in {fallback} instead"), line
    assert fallback.name.startswith("cosim-sweep-")
    assert (fallback / "aggregate.csv").is_file() and any((fallback / "figures").glob("*.png"))
    rows = _results(fallback)
    assert len(rows) == 4
    complete = [is_complete(out / "runs" / r["run"]) for r in rows]
    if runs_written:
        assert all(complete) and {r["status"] for r in rows} == {"ok"}
    else:
        assert not all(complete)
        for r, c in zip(rows, complete, strict=True):
            assert (r["status"], r["error"]) == (("ok", "") if c else
                                                 ("failed", "OSError: [Errno 28] No space left on device")), r
