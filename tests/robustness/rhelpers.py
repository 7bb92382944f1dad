"""Helpers of the robustness suite (imported by name: tests/ has no packages)."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from cosim import config
from cosim.sim.kernel import Result, Simulation


def run(faults: list[dict[str, Any]], sets: tuple[str, ...] = (), duration: float = 3.0) -> Result:
    cfg = config.resolve({"faults": faults}, [f"sim.duration={duration}", *sets])
    return Simulation(copy.deepcopy(cfg)).run()


def conserved(s: dict[str, Any]) -> bool:
    """sent x receivers in range (+ duplicates) = delivered + lost + rejected + in flight."""
    p = s["packets"]
    return bool(p["sent"] + p["duplicated"] == p["delivered"] + p["lost"] + p["rejected"] + p["in_flight"])


def links_at(r: Result, t: float) -> set[tuple[int, int]]:
    ts = r.timeseries
    k = int(np.argmin(np.abs(ts["t"] - t)))
    m = ts["link_sample"] == k
    return set(zip(ts["link_i"][m].tolist(), ts["link_j"][m].tolist(), strict=True))


