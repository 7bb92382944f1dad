from __future__ import annotations

import pytest

from cosim import config


@pytest.fixture
def short_paper() -> dict:
    """The paper's scenario over 0.4 s (enough for links to form and move)."""
    return config.resolve({}, ["sim.duration=0.4"])
