"""A coordinator killed (SIGKILL) in the middle of a deployment: its outputs so far
are readable and marked incomplete, and the agent processes exit on their own
within the configured timeout."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from cosim.net import zsession
from cosim.outputs.run_folder import load_timeseries

TIMEOUT_S = 3.0  #: deploy.timeout_s of the run: agents wait at most 2 * this + 5 s for an aggregate


def _summary(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())  # written atomically: whole or absent
    except FileNotFoundError:
        return None


def test_killed_coordinator_leaves_partial_outputs_and_no_process(tmp_path: Path) -> None:
    port = zsession.free_port()
    out = tmp_path / "out"
    cosim = [sys.executable, "-m", "cosim"]
    coord = subprocess.Popen([*cosim, "coordinator", "--run-id", "killed", "--listen", zsession.loopback(port),
                              "--set", "sim.duration=30", "--set", f"deploy.timeout_s={TIMEOUT_S}",
                              "--out", str(out), "--quiet", "--no-figures"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                             env={**os.environ, "COLUMNS": "1000"})  # its messages unwrapped
    # without --secret-file it makes a fresh secret file in its output folder (and says where)
    deadline = time.monotonic() + 120
    while not (out / "secret").exists() and time.monotonic() < deadline:
        assert coord.poll() is None, "the coordinator ended by itself"
        time.sleep(0.05)  # polling a file with a deadline: the coordinator signals nothing else
    assert (out / "secret").stat().st_mode & 0o777 == 0o600
    agents = [subprocess.Popen([*cosim, "agent", "--run-id", "killed", "--agents", ids, "--connect",
                                zsession.loopback(port), "--quiet", "--secret-file", str(out / "secret")],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
              for ids in ("0-4", "5-9")]
    try:
        deadline = time.monotonic() + 180
        s = None
        while time.monotonic() < deadline:  # progress: the partial summary has reached 0.3 s
            s = _summary(out / "summary.json")
            if s is not None and s["sim_time_s"] >= 0.3:
                break
            assert coord.poll() is None, "the coordinator ended by itself"
            time.sleep(0.1)  # polling a file with a deadline: the coordinator signals nothing else
        assert s is not None and s["sim_time_s"] >= 0.3, s
        os.kill(coord.pid, signal.SIGKILL)
        said = coord.communicate(timeout=10)[1]
        killed = time.monotonic()
        errs = []
        for a in agents:
            _, err = a.communicate(timeout=2 * TIMEOUT_S + 5 + 10)
            errs.append(err)
        waited = time.monotonic() - killed
    finally:
        for p in (coord, *agents):
            if p.poll() is None:
                p.kill()
                p.wait(timeout=10)
    assert all(a.returncode == 3 for a in agents), [(a.returncode, e[-300:]) for a, e in zip(agents, errs, strict=True)]
    assert all("coordinator went away" in e for e in errs), errs  # each says why it stopped
    assert waited < 5.0 < 2 * TIMEOUT_S + 5, waited  # at once (its token went), not after the aggregate wait
    assert f"--secret-file {out / 'secret'}" in " ".join(said.split()), said
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["partial"] is True
    assert 0.3 <= summary["sim_time_s"] < 30
    assert summary["deploy"]["assignment"] == {"0": [0, 1, 2, 3, 4], "5": [5, 6, 7, 8, 9]}
    assert (out / "config.toml").read_text().strip()
    ts = load_timeseries(out / "timeseries.npz")
    assert int(ts["seed"]) == summary["seed"] == 1
    t = ts["t"]
    assert t.size >= 2 and (np.diff(t) > 0).all() and t[-1] <= summary["sim_time_s"] + 1e-9
    assert ts["positions"].shape == (t.size, 10, 2)
    assert np.isfinite(ts["positions"][:-1]).all()  # every sample but perhaps the last has every agent
    assert ts["link_sample"].size == ts["link_i"].size == ts["r_hat"].size > 0
    assert ts["link_sample"].max() < t.size
