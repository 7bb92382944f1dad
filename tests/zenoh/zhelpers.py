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


#: every kind of fault that keeps the lookahead (they only add delay), with restarts
FAULTS = {
    "sim": {"duration": 0.3},
    "faults": [
        {"kind": "spoof", "agent": 3, "as_agent": 6, "start": 0.05, "end": 0.1},
        {"kind": "clock_offset", "agent": 1, "offset_ms": 5.0, "start": 0.1, "end": 0.15},
        {"kind": "corrupt", "fraction": 0.05},
        {"kind": "duplicate", "fraction": 0.05},
        {"kind": "reorder", "fraction": 0.05, "extra_ms": 3.0},
        {"kind": "blackout", "link": [0, 4], "start": 0.1, "end": 0.2},
        {"kind": "crash", "agent": 8, "start": 0.2, "restart": 0.25},
    ],
}
