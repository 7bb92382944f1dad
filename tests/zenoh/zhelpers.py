"""Helpers of the zenoh tests."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from cosim import testing


def with_transport(cfg: dict[str, Any], kind: str) -> dict[str, Any]:
    c = copy.deepcopy(cfg)
    c["sim"]["transport"] = kind
    return c


def assert_identical(a: Any, b: Any) -> None:
    """Summary figures (wall-clock ones aside) equal, every time series array equal."""
    cmp = testing.compare(a, b)
    assert cmp.identical, str(cmp)
    assert set(a.timeseries) == set(b.timeseries)
    for k in a.timeseries:
        assert np.array_equal(a.timeseries[k], b.timeseries[k], equal_nan=True), k
    for k in set(a.summary) - testing.WALL_KEYS:
        assert a.summary[k] == b.summary[k], k
