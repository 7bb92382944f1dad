"""Determinism checks users can run on their own scenarios (like PettingZoo's ``seed_test``).

>>> from cosim import config, testing
>>> cfg = config.resolve({}, ["sim.duration=0.5"])
>>> testing.seed_test(cfg).ok
True

A run is reproducible when the same seed and configuration give identical
summary figures (wall-clock figures aside) and identical time series, bit for
bit; a different seed must change a run whose outcome depends on randomness
(J from packets, or any loss). :func:`compare` is the comparison itself, usable
across transports and process layouts.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cosim.sim.kernel import Result, Simulation

#: summary keys that measure the machine, not the model
WALL_KEYS = frozenset({"wall_time_s", "rtf", "compile_s", "transport", "deploy", "realtime"})


@dataclass
class Comparison:
    """Differences between two runs (empty lists: identical)."""

    summary: list[str] = field(default_factory=list)
    timeseries: list[str] = field(default_factory=list)

    @property
    def identical(self) -> bool:
        return not self.summary and not self.timeseries

    def __str__(self) -> str:
        if self.identical:
            return "identical"
        return "; ".join([f"summary.{k}" for k in self.summary] + [f"timeseries.{k}" for k in self.timeseries])


def compare(a: Result, b: Result, ignore: frozenset[str] = WALL_KEYS) -> Comparison:
    """Compare summaries (keys in ``ignore`` aside) and time series, exactly."""
    c = Comparison()
    keys = (set(a.summary) | set(b.summary)) - ignore
    for k in sorted(keys):
        if a.summary.get(k) != b.summary.get(k):
            c.summary.append(k)
    for k in sorted(set(a.timeseries) | set(b.timeseries)):
        x, y = a.timeseries.get(k), b.timeseries.get(k)
        if x is None or y is None or x.shape != y.shape or not np.array_equal(x, y, equal_nan=True):
            c.timeseries.append(k)
    return c


@dataclass
class SeedTest:
    same_seed: Comparison
    other_seed: Comparison | None  #: None when the run uses no randomness

    @property
    def ok(self) -> bool:
        return self.same_seed.identical and (self.other_seed is None or not self.other_seed.identical)


def uses_randomness(cfg: dict[str, dict[str, Any]]) -> bool:
    r = cfg["radio"]
    return (cfg["esc"]["j_source"] == "packets" or r["outage"] != "none" or r["extra_loss"] > 0
            or r["burst_p_gb"] > 0 or r["jitter_ms"] > 0 or r["mac"]["kind"] == "csma"
            or r["shadowing"]["sigma_db"] > 0)


def run(cfg: dict[str, dict[str, Any]]) -> Result:
    return Simulation(copy.deepcopy(cfg)).run()


def seed_test(cfg: dict[str, dict[str, Any]]) -> SeedTest:
    """Run ``cfg`` twice with its seed and once with the next seed."""
    a, b = run(cfg), run(cfg)
    other = None
    if uses_randomness(cfg):
        c2 = copy.deepcopy(cfg)
        c2["run"]["seed"] = int(cfg["run"]["seed"]) + 1
        other = compare(a, run(c2))
    return SeedTest(compare(a, b), other)
