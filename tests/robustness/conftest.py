from __future__ import annotations

import pytest
from rhelpers import run

from cosim.kernel import Result


@pytest.fixture(scope="session")
def clean() -> Result:
    """The paper's scenario, 3 s, no fault."""
    return run([])
