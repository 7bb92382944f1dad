"""A short run with a crash fault, shared by the viewable-output tests."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from cosim.cli import main
from tests.viz.vhelpers import CRASH, SPACE

HAVE_FOXGLOVE = importlib.util.find_spec("foxglove") is not None


@pytest.fixture(scope="session")
def viz_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``cosim run`` of the paper's scenario for 1 s (101 samples) with agent 9 crashing at
    0.3 s and restarting at 0.6 s, with ``--animate`` and, where foxglove-sdk is installed,
    ``--mcap``."""
    d = tmp_path_factory.mktemp("viz")
    cfg = d / "crash.toml"
    cfg.write_text(CRASH)
    out = d / "run"
    code = main(["run", str(cfg), "--quiet", "--animate", *(["--mcap"] if HAVE_FOXGLOVE else []), "--out", str(out)])
    assert code == 0
    return out


@pytest.fixture(scope="session")
def space_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``cosim run`` of five drones in space (:data:`tests.viz.vhelpers.SPACE`, 1 s, 101
    samples) with ``--animate`` and, where foxglove-sdk is installed, ``--mcap``."""
    d = tmp_path_factory.mktemp("space")
    cfg = d / "space.toml"
    cfg.write_text(SPACE)
    out = d / "run"
    assert main(["run", str(cfg), "--quiet", "--animate", *(["--mcap"] if HAVE_FOXGLOVE else []),
                 "--out", str(out)]) == 0
    return out
