"""Fixtures and options shared by every test folder."""

from __future__ import annotations

from typing import Any

import pytest

from cosim import config


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--update-fingerprints", action="store_true", default=False,
                     help="rewrite tests/fingerprints.json from this run (a change meant to alter results)")


@pytest.fixture
def short_paper() -> dict[str, Any]:
    """The paper's ten agents over 0.4 s (links form, packets are lost and delivered)."""
    return config.resolve({}, ["sim.duration=0.4"])
