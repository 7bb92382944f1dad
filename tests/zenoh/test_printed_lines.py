"""The command lines ``cosim coordinator`` and ``cosim deploy`` print to paste, and the
run's secret that ``cosim deploy --secret-out`` hands to ``cosim watch``."""

from __future__ import annotations

import json
import shlex
import subprocess
from pathlib import Path

import pytest

from cosim import config
from cosim.cli.agent import _agents, ids_text
from cosim.cli.coordinator import start_lines
from cosim.cli.deploy import watch_line
from cosim.deploy import placement
from cosim.net import auth, zsession
from tests.zenoh import procs


def test_agent_ids_are_printed_as_cosim_agent_reads_them() -> None:
    for ids in ([0, 1, 2, 3, 4], [3], [0, 1, 2, 4, 5, 9], [7, 2, 3]):
        assert _agents(ids_text(ids)) == sorted(ids)
    assert ids_text([0, 1, 2, 4, 5, 9]) == "0-2,4-5,9"


def test_the_coordinator_prints_a_line_per_process_of_its_placement() -> None:
    """Without ``--processes`` the fewest the scenario allows: a crashing agent alone, the
    others together; each line names the run, its agents, the endpoint, the secret file."""
    cfg = config.resolve({"faults": [{"kind": "crash", "agent": 3, "start": 0.1}]}, [])
    spec = zsession.SessionSpec(mode="router", listen=("tcp/127.0.0.1:7447",))
    text = start_lines("r1", spec, "/s/secret file", placement.of_config(cfg, 1))
    assert text.splitlines() == [
        "run id r1, listening on tcp/127.0.0.1:7447: start the agent processes with",
        "  cosim agent --run-id r1 --agents 0-2,4-9 --connect tcp/127.0.0.1:7447 --secret-file '/s/secret file'",
        "  cosim agent --run-id r1 --agents 3 --connect tcp/127.0.0.1:7447 --secret-file '/s/secret file'",
        "and watch the run with",
        "  cosim watch r1 --connect tcp/127.0.0.1:7447 --secret-file '/s/secret file'"]
    wild = start_lines("r1", zsession.SessionSpec(mode="router", listen=("tcp/0.0.0.0:7447",)), "s", [[0]])
    assert "--connect tcp/127.0.0.1:7447" in wild and "this machine's address instead of loopback" in wild
    routed = start_lines("r1", zsession.SessionSpec(mode="peer", connect=("tcp/10.0.0.9:7447",)), "s", [[0]])
    assert "connected to tcp/10.0.0.9:7447" in routed and "--connect tcp/10.0.0.9:7447 --secret-file s" in routed
    assert "--connect ENDPOINT" in start_lines("r1", zsession.SessionSpec(mode="router", config_file="z.json5"),
                                               "s", [[0]])  # where is in the file


def test_the_agent_lines_the_coordinator_prints_run_the_deployment(tmp_path: Path) -> None:
    """``cosim coordinator --processes 2`` prints the ``cosim agent`` lines to paste (they were
    placeholders, ``--agents IDS --connect ENDPOINT``); pasted, they run the deployment."""
    endpoint = zsession.loopback(zsession.free_port())
    out = tmp_path / "out"
    coord = subprocess.Popen([*procs.COSIM, "coordinator", "--run-id", "pasted", "--processes", "2", "--listen",
                              endpoint, "--set", "sim.duration=0.2", "--out", str(out), "--no-figures", "--quiet"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    started: list[subprocess.Popen[str]] = [coord]
    try:
        err = procs.Lines(coord.stderr)
        err.until(lambda line: line == f"run id pasted, listening on {endpoint}: start the agent processes with")
        lines = [err.until(lambda line: line.startswith("  cosim agent")).strip() for _ in range(2)]
        secret = str(out / "secret")
        assert lines == [f"cosim agent --run-id pasted --agents {ids} --connect {endpoint} --secret-file {secret}"
                         for ids in ("0-4", "5-9")]
        assert err.until(lambda line: "cosim watch" in line).strip() == \
            f"cosim watch pasted --connect {endpoint} --secret-file {secret}"
        started += [subprocess.Popen([*procs.COSIM, *shlex.split(line)[1:], "--quiet"], stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE, text=True) for line in lines]
        codes = [p.wait() for p in started]  # each bounded by its own timeouts (deploy.*timeout_s)
        assert codes == [0, 0, 0], err.rest()
    finally:
        for p in started:
            if p.poll() is None:
                p.kill()
                p.wait()
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] and s["deploy"]["assignment"] == {"0": [0, 1, 2, 3, 4], "5": [5, 6, 7, 8, 9]}


def test_deploy_says_how_to_watch_it_and_how_to_verify_what_it_shows() -> None:
    assert watch_line("r1", "tcp/127.0.0.1:9", "/tmp/my secret") == \
        "watch it with: cosim watch r1 --connect tcp/127.0.0.1:9 --secret-file '/tmp/my secret'"
    bare = watch_line("r1", "tcp/127.0.0.1:9", None)
    assert bare.startswith("watch it with: cosim watch r1 --connect tcp/127.0.0.1:9  (it shows the run unverified")
    assert "--secret-out PATH" in bare and "--secret-file PATH" in bare


def test_a_secret_file_is_created_new_for_its_owner_alone(tmp_path: Path) -> None:
    s = auth.new_secret()
    f = auth.create_secret_file(tmp_path / "secret", s)
    assert f.stat().st_mode & 0o777 == 0o600 and auth.read_secret_file(f) == s
    with pytest.raises(FileExistsError):
        auth.create_secret_file(f, auth.new_secret())
    assert auth.read_secret_file(f) == s  # not written over
    (tmp_path / "link").symlink_to(tmp_path / "elsewhere")  # dangling: opening it would create its target
    with pytest.raises(FileExistsError):
        auth.create_secret_file(tmp_path / "link", s)
    assert not (tmp_path / "elsewhere").exists()


@pytest.mark.parametrize("kind", ["file", "symlink", "no folder"])
def test_deploy_refuses_a_secret_out_it_would_write_over_or_through(tmp_path: Path, kind: str) -> None:
    """Bad input, before anything starts: one line naming ``--secret-out``, exit 2, the
    file and the symlink's target untouched."""
    target = tmp_path / "target"
    target.write_text("mine\n")
    path = {"file": target, "symlink": tmp_path / "link", "no folder": tmp_path / "none" / "secret"}[kind]
    if kind == "symlink":
        path.symlink_to(target)
    p = subprocess.run([*procs.COSIM, "deploy", "-P", "2", "--secret-out", str(path), "--out", str(tmp_path / "out")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and p.stderr.startswith(f"cosim deploy: --secret-out {path}: "), p.stderr
    assert len(p.stderr.splitlines()) == 1 and target.read_text() == "mine\n"
    assert not (tmp_path / "out").exists()  # nothing started
