"""A team in space (``scenario.dimensions = 3``) over zenoh: in two agent processes
(``cosim deploy -P 2``, and ``cosim coordinator`` with two ``cosim agent``) and over the
one-process zenoh transport, the run is the in-process run, bit for bit: the beacons'
records carry the altitude (:data:`cosim.net.wire.SPACE`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cosim import config
from cosim.cli import main
from cosim.deploy.launch import deploy
from cosim.net import auth, zsession
from tests.zenoh.zhelpers import assert_identical, run_closed, run_pieces, with_transport

#: five drones at five altitudes: the law pulls them in z as in x, y, and the radio's
#: distance has the altitude in it
DRONES = [[0.0, 0.0, 30.0], [40.0, 0.0, 36.0], [0.0, 40.0, 42.0], [40.0, 40.0, 33.0], [20.0, 70.0, 39.0]]
SETS = ["sim.duration=0.4", 'agent.dynamics="3d"', 'esc.j_source="packets"']
TIMEOUT = 600  # s: a bound on a hung process, not a measure of speed


def _cfg(*sets: str) -> dict[str, Any]:
    return config.resolve({"scenario": {"name": "custom", "positions": DRONES, "dimensions": 3}}, [*SETS, *sets])


@pytest.fixture(scope="module")
def in_process() -> Any:
    a = run_closed(_cfg())
    z = a.timeseries["positions"][..., 2]
    assert a.timeseries["positions"].shape[1:] == (5, 3)
    assert np.all(np.abs(z[-1] - z[0]) > 1e-3)  # every drone climbed or sank: the altitude is in play
    assert a.summary["packets"]["delivered"] > 0 and a.summary["links_born"] > 0
    return a


def test_a_team_in_space_in_two_processes_equals_in_process(in_process: Any, tmp_path: Path) -> None:
    b = deploy(_cfg(), 2, log_dir=tmp_path / "logs")
    assert b.summary["complete"] and b.summary["deploy"]["processes"] == 2
    assert b.summary["packets"]["foreign"] == 0
    assert_identical(in_process, b)


def test_a_team_in_space_over_zenoh_in_one_process_equals_in_process(in_process: Any) -> None:
    assert_identical(in_process, run_closed(with_transport(_cfg(), "zenoh")))


def _toml(path: Path) -> Path:
    rows = ", ".join(f"[{x}, {y}, {z}]" for x, y, z in DRONES)
    path.write_text(f'[scenario]\nname = "custom"\ndimensions = 3\npositions = [{rows}]\n\n'
                    f'[agent]\ndynamics = "3d"\n\n[esc]\nj_source = "packets"\n\n[sim]\nduration = 0.4\n')
    return path


def test_cosim_deploy_of_a_team_in_space_writes_its_outputs_and_figures(in_process: Any, tmp_path: Path) -> None:
    out = tmp_path / "o"
    assert main(["deploy", str(_toml(tmp_path / "c.toml")), "-P", "2", "--out", str(out), "--quiet"]) == 0
    with np.load(out / "timeseries.npz") as ts:
        assert np.array_equal(ts["positions"], in_process.timeseries["positions"])
    for f in ("formation.png", "space.png"):
        assert (out / "figures" / f).stat().st_size > 10_000, f


def test_a_coordinator_and_two_agents_run_a_team_in_space(in_process: Any, tmp_path: Path) -> None:
    secret = auth.write_secret_file(tmp_path / "secret", auth.new_secret())
    endpoint = zsession.loopback(zsession.free_port())
    out = tmp_path / "pieces"
    common = ["--run-id", "space", "--secret-file", str(secret)]
    codes, errs = run_pieces(tmp_path, [str(_toml(tmp_path / "c.toml")), *common, "--listen", endpoint, "--set",
                                        "deploy.startup_timeout_s=300", "--out", str(out), "--quiet", "--no-figures"],
                             [[*common, "--agents", ids, "--connect", endpoint, "--quiet"] for ids in ("0-1", "2-4")],
                             TIMEOUT)
    assert codes == [0, 0, 0], (codes, [e[-2000:] for e in errs])
    assert json.loads((out / "summary.json").read_text())["complete"]
    with np.load(out / "timeseries.npz") as ts:
        assert np.array_equal(ts["positions"], in_process.timeseries["positions"])


def test_a_deployment_in_space_with_faults_is_refused_before_it_starts(tmp_path: Path,
                                                                       capsys: pytest.CaptureFixture[str]) -> None:
    cfg = _toml(tmp_path / "c.toml")
    cfg.write_text(cfg.read_text() + '\n[[faults]]\nkind = "crash"\nagent = 1\nstart = 0.1\n')
    assert main(["deploy", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "[[faults]]" in err[0] and "scenario.dimensions" in err[0]
    assert not (tmp_path / "o").exists()
