"""Fixtures and options shared by every test folder."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from cosim import config
from tests.versions import differing


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--update-fingerprints", action="store_true", default=False,
                     help="rewrite tests/fingerprints.json from this run (a change meant to alter results)")


def pytest_report_header(config: pytest.Config) -> str:
    """Whether the installed libraries are those the results contract was made with."""
    store = Path(__file__).with_name("fingerprints.json")
    made_with = json.loads(store.read_text()).get("made_with", {}) if store.exists() else {}
    diff = differing(made_with)
    if not diff:
        return "results contract: the libraries tests/fingerprints.json was made with"
    return "results contract: installed libraries differ from tests/fingerprints.json's: " + "; ".join(diff)


@pytest.fixture
def short_paper() -> dict[str, Any]:
    """The paper's ten agents over 0.4 s (links form, packets are lost and delivered)."""
    return config.resolve({}, ["sim.duration=0.4"])
