from __future__ import annotations

from typing import Any

import pytest

from cosim import config


@pytest.fixture
def short_paper() -> dict[str, Any]:
    """The paper's ten agents over 0.4 s (links form, packets are lost and delivered)."""
    return config.resolve({}, ["sim.duration=0.4"])
