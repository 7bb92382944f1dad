"""The tutorial of experiments/agents/README.md works as written: its controller, taken
from the README, runs from its own module with the README's configuration."""

from __future__ import annotations

import re
import tomllib
import uuid
from pathlib import Path

import numpy as np
import pytest

from cosim import config
from cosim.sim.kernel import Simulation

README = Path(__file__).resolve().parents[2] / "experiments" / "agents" / "README.md"


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README.read_text(), flags=re.S)


def test_the_tutorial_controller_never_exceeds_its_speed_limit(tmp_path: Path,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    code, = _blocks("python")
    assert 25 <= len(code.strip().splitlines()) <= 35  # "in 30 lines"
    table = tomllib.loads(_blocks("toml")[0])
    module = f"mylaws_{uuid.uuid4().hex[:8]}"
    (tmp_path / f"{module}.py").write_text(code)
    monkeypatch.syspath_prepend(str(tmp_path))
    table["agent"]["controller"] = table["agent"]["controller"].replace("mylaws", module)
    v_max = table["agent"]["controller_params"]["v_max"]
    res = Simulation(config.resolve(table, ["sim.duration=0.5"])).run()
    assert res.summary["complete"] and res.summary["connected_throughout"]
    p, t = res.timeseries["positions"], res.timeseries["t"]
    speed = np.linalg.norm(np.diff(p, axis=0), axis=2) / np.diff(t)[:, None]  # mean speed over each sample
    assert speed.max() <= v_max * (1 + 1e-9)
    assert speed.max() > 0.9 * v_max  # the limit acts: eq. 10 alone moves them faster at the start
    paper = Simulation(config.resolve({}, ["sim.duration=0.5"])).run().timeseries["positions"]
    assert (np.linalg.norm(np.diff(paper, axis=0), axis=2) / np.diff(t)[:, None]).max() > 1.2 * v_max
