"""``cosim run``: what it writes, and how it refuses a bad configuration."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.outputs.run_folder import load_timeseries

REQUIRED = {
    "seed", "complete", "sim_time_s", "wall_time_s", "rtf", "r_star", "j_source", "transport",
    "links_final", "estimate_error_median", "estimate_error_max", "convergence_time_s",
    "spacing_min", "spacing_median", "spacing_max", "connected_throughout", "lambda2_min",
    "hull_area_initial", "hull_area_final", "packets", "outage_estimate_error", "outage_estimate_bias",
    "outage_estimate_rms", "outage_estimate_bias_link_median", "outage_estimate_bias_link_max",
    "outage_estimate_rms_link_median", "outage_estimate_rms_link_max", "settle_s",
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


def test_the_configuration_reference_is_current() -> None:
    from cosim.cli.config import keys_markdown

    doc = (Path(__file__).parents[2] / "cosim" / "docs" / "configuration.md").read_text()
    assert keys_markdown() in doc, "regenerate it: cosim config --write-readme cosim/docs/configuration.md"


# -- the output folder: never clobbered, checked before the run, locked, rescued -----------------

SHORT = ["--set", "sim.duration=0.3", "--quiet", "--no-figures"]


def one_line(err: str) -> str:
    """The single line of an error report (asserting there is exactly one, and no traceback)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def test_a_folder_holding_other_outputs_is_refused_unless_forced(tmp_path: Path, capsys) -> None:
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine\n")
    assert main(["run", *SHORT, "--out", str(foreign)]) == 2
    assert str(foreign) in one_line(capsys.readouterr().err)
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]  # nothing written
    out = tmp_path / "o"
    assert main(["run", *SHORT, "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    capsys.readouterr()
    # another configuration into the same folder: refused, the folder untouched
    assert main(["run", "--set", "sim.duration=0.4", "--quiet", "--no-figures", "--out", str(out)]) == 2
    line = one_line(capsys.readouterr().err)
    assert str(out) in line and "--force" in line
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    # the same configuration again: its own outputs, rewritten
    assert main(["run", *SHORT, "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["sim_time_s"] == 0.3
    # --force overwrites
    assert main(["run", "--set", "sim.duration=0.4", "--quiet", "--no-figures", "--out", str(out), "--force"]) == 0
    assert json.loads((out / "summary.json").read_text())["sim_time_s"] == 0.4


@pytest.mark.parametrize("command", [["deploy", "-P", "2"], ["coordinator", "--listen", "tcp/127.0.0.1:7"]])
def test_a_deployment_claims_its_folder_as_a_run_does(tmp_path: Path, capsys, command: list[str]) -> None:
    """Refused before any process or session starts: the folder of another run's outputs
    is left as it was, and the line names it and --force."""
    out = tmp_path / "o"
    assert main(["run", *SHORT, "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    capsys.readouterr()
    assert main([*command, "--set", "sim.duration=0.4", "--quiet", "--no-figures", "--out", str(out)]) == 2
    line = one_line(capsys.readouterr().err)
    assert str(out) in line and "--force" in line and line.startswith(f"cosim {command[0]}")
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before


def _unwritable(tmp_path: Path) -> Path:
    """An existing folder that this process cannot create files in, even as root
    (chattr +i; chmod does not stop root)."""
    import os
    import shutil

    d = tmp_path / "locked"
    d.mkdir()
    if os.geteuid() != 0:
        d.chmod(0o555)
        return d
    if shutil.which("chattr") is None or subprocess.run(["chattr", "+i", str(d)], capture_output=True).returncode:
        pytest.skip("no way to make a folder unwritable for root here (chattr +i)")
    return d


@pytest.fixture
def unwritable(tmp_path: Path):
    import os

    d = _unwritable(tmp_path)
    yield d
    if os.geteuid() == 0:
        subprocess.run(["chattr", "-i", str(d)], check=False)
    else:
        d.chmod(0o755)


@pytest.mark.parametrize("where", ["under_a_file", "dev_null", "unwritable"])
def test_a_bad_output_path_stops_before_the_run(tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch,
                                                request: pytest.FixtureRequest, where: str) -> None:
    from cosim.sim.kernel import Simulation

    def never(*a: object, **k: object) -> None:
        raise AssertionError("the simulation ran")

    monkeypatch.setattr(Simulation, "run", never)
    if where == "under_a_file":
        (tmp_path / "afile").write_text("x")
        out = tmp_path / "afile" / "sub"
    elif where == "dev_null":
        out = Path("/dev/null")
    else:
        out = request.getfixturevalue("unwritable") / "sub"
    assert main(["run", *SHORT, "--out", str(out)]) == 2
    assert str(out) in one_line(capsys.readouterr().err)
    if where == "unwritable":
        assert list(out.parent.iterdir()) == []


def test_outputs_that_cannot_be_written_at_the_end_go_to_a_fallback_folder(
        tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch) -> None:
    """The folder is replaced by a file while the run goes: the outputs land in a fresh
    folder under the system temp dir, named on stderr, and the command exits 1."""
    import shutil
    import tempfile

    from cosim.sim.kernel import Simulation

    out = tmp_path / "o"
    real_run = Simulation.run

    def run_then_break(self: Simulation, *a: object, **k: object) -> object:
        res = real_run(self, *a, **k)  # type: ignore[arg-type]
        shutil.rmtree(out, ignore_errors=True)
        out.write_text("not a folder any more")
        return res

    monkeypatch.setattr(Simulation, "run", run_then_break)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    assert main(["run", *SHORT, "--out", str(out)]) == 1
    line = one_line(capsys.readouterr().err)
    (fallback,) = (tmp_path / "tmp").iterdir()
    assert str(out) in line and str(fallback) in line
    assert out.read_text() == "not a folder any more"
    s = json.loads((fallback / "summary.json").read_text())
    assert s["complete"] is True and s["sim_time_s"] == 0.3
    from cosim.outputs.io import check_digest

    assert check_digest(fallback) is None


@pytest.mark.parametrize(("umask", "file_mode", "dir_mode"), [(0o022, 0o644, 0o755), (0o077, 0o600, 0o700)])
def test_output_files_respect_the_umask(tmp_path: Path, umask: int, file_mode: int, dir_mode: int) -> None:
    import os

    out = tmp_path / "o"
    old = os.umask(umask)
    try:
        assert main(["run", "--set", "sim.duration=0.3", "--quiet", "--out", str(out)]) == 0
    finally:
        os.umask(old)
    files = [p for p in out.rglob("*") if p.is_file()]
    assert {p.relative_to(out).as_posix() for p in files} >= {
        "config.toml", "summary.json", "timeseries.npz", "digest.json", "figures/formation.png"}
    for p in files:
        assert p.stat().st_mode & 0o777 == file_mode, p
    for p in (out, out / "figures"):
        assert p.stat().st_mode & 0o777 == dir_mode, p


def test_digest_covers_every_file_of_a_run(tmp_path: Path) -> None:
    from cosim.outputs.io import check_digest

    out = tmp_path / "o"
    assert main(["run", "--set", "sim.duration=0.3", "--quiet", "--out", str(out)]) == 0
    digests = json.loads((out / "digest.json").read_text())["sha256"]
    assert set(digests) == {"config.toml", "summary.json", "timeseries.npz", "figures/formation.png",
                            "figures/estimates.png", "figures/outage.png"}
    assert check_digest(out) is None
    png = out / "figures" / "outage.png"
    png.write_bytes(png.read_bytes()[:-10])
    assert check_digest(out) == "figures/outage.png does not match digest.json"


# -- real processes: SIGTERM and the lock -----------------------------------------------------------


def _start_long_run(out: Path) -> tuple[subprocess.Popen[str], list[str]]:
    """``cosim run`` of 60 s simulated, started; returns once it prints its first progress
    line (the simulation is running), with the stderr lines read so far."""
    import selectors
    import time

    p = subprocess.Popen([sys.executable, "-m", "cosim", "run", "--set", "sim.duration=60", "--no-figures",
                          "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    assert p.stderr is not None
    lines: list[str] = []
    sel = selectors.DefaultSelector()
    sel.register(p.stderr, selectors.EVENT_READ)
    deadline = time.monotonic() + 300  # a fresh clone compiles the kernels first
    while time.monotonic() < deadline:
        if not sel.select(timeout=max(0.0, deadline - time.monotonic())):
            break
        line = p.stderr.readline()
        if not line:
            break
        lines.append(line)
        if line.startswith("cosim run: ") and " s simulated" in line:
            return p, lines
    p.kill()
    p.wait()
    raise AssertionError("cosim run never said it was running: " + "".join(lines))


def test_sigterm_writes_the_outputs_marked_incomplete(tmp_path: Path) -> None:
    out = tmp_path / "term"
    p, _ = _start_long_run(out)
    try:
        p.send_signal(signal.SIGTERM)
        code = p.wait(timeout=120)
        assert p.stderr is not None
        rest = p.stderr.read()
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert code == 143, rest
    assert "Traceback" not in rest
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and 0 < s["sim_time_s"] < 60
    ts = load_timeseries(out / "timeseries.npz")
    assert ts["t"][-1] == pytest.approx(s["sim_time_s"])


def test_a_second_run_into_a_locked_folder_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "busy"
    p, _ = _start_long_run(out)
    try:
        second = subprocess.run([sys.executable, "-m", "cosim", "run", *SHORT, "--out", str(out)],
                                capture_output=True, text=True, timeout=300)
        assert second.returncode == 2, second.stderr
        line = one_line(second.stderr)
        assert str(out) in line and f"pid {p.pid}" in line
        assert p.poll() is None  # the first goes on
    finally:
        p.send_signal(signal.SIGTERM)
        p.wait(timeout=120)
    assert json.loads((out / "summary.json").read_text())["sim_time_s"] > 0.3
