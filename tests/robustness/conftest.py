from __future__ import annotations

import pytest

from cosim.sim.kernel import Result
from tests.robustness.rhelpers import run


@pytest.fixture(scope="session")
def clean() -> Result:
    """The paper's scenario, 3 s, no fault."""
    return run([])
