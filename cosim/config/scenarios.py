"""Built-in scenarios: defaults that a configuration may override key by key.

* ``paper``: the paper's ten agents (Section IV), range rule r <= r_x = 150 m.
* ``chain``: ``n`` agents on a line ``spacing`` m apart (default 40 m), each linked to
  its two line neighbours by the ``fixed`` rule: every link can reach r*.
* ``grid``: ``n`` agents on a jittered square grid at ``spacing`` m (default 60 m),
  jitter uniform in [-jitter, jitter] m drawn from the run's seed, for scale.
* ``custom``: positions given explicitly in ``scenario.positions``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

PAPER_POSITIONS: list[list[float]] = [
    [0.0, 0.0], [25.0, 25.0], [50.0, 0.0], [25.0, -25.0], [25.0, 0.0],
    [150.0, 0.0], [225.0, 0.0], [188.0, 63.0], [188.0, -63.0], [188.0, 0.0],
]


def defaults_for(name: str, user: dict[tuple[str, str], Any]) -> dict[tuple[str, str], Any]:
    """Scenario defaults, below the user's keys. ``user`` tells n where it matters."""
    n = int(user.get(("scenario", "n"), 10))
    if name == "chain":
        return {
            ("scenario", "spacing"): 40.0,
            ("neighbours", "rule"): "fixed",
            ("neighbours", "links"): [[i, i + 1] for i in range(n - 1)],
        }
    if name == "grid":
        return {("scenario", "spacing"): 60.0, ("scenario", "n"): 100}
    return {}


def fill_positions(cfg: dict[str, dict[str, Any]]) -> None:
    """Fill ``scenario.positions`` from the scenario unless given explicitly."""
    sc = cfg["scenario"]
    if sc["positions"]:
        sc["n"] = len(sc["positions"])
        return
    name, n, s = sc["name"], int(sc["n"]), float(sc["spacing"])
    if name == "paper":
        pos = [list(p) for p in PAPER_POSITIONS]
    elif name == "chain":
        pos = [[i * s, 0.0] for i in range(n)]
    elif name == "grid":
        side = math.ceil(math.sqrt(n))
        rng = np.random.default_rng([int(cfg["run"]["seed"]), 0x67726964])  # child stream "grid"
        jit = rng.uniform(-sc["jitter"], sc["jitter"], size=(n, 2))
        pos = [[(i % side) * s + float(jit[i, 0]), (i // side) * s + float(jit[i, 1])] for i in range(n)]
    else:
        pos = []  # custom without positions: caught by the cross checks
    sc["positions"] = pos
    sc["n"] = len(pos)
