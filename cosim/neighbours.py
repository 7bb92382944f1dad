"""Neighbour rules: which of the senders an agent hears count as its neighbours.

Each rule is a pure function of the agent's own position and the positions it
knows of the senders it has heard recently (m); it returns a boolean mask over
those senders.

* ``range``: r_ij <= range (the paper's rule, range = r_x).
* ``knn``: the k nearest (ties broken by sender id).
* ``gabriel``: j is a neighbour unless another known agent lies strictly inside the
  circle with diameter (x_i, x_j); links longer than ``range`` are excluded too.
* ``fixed``: an explicit set of undirected links.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
Mask = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class NeighbourParams:
    rule: str = "range"
    range: float = 150.0  #: m
    k: int = 3
    timeout: float = 0.1  #: s
    links: frozenset[tuple[int, int]] = field(default_factory=frozenset)


def select(me: int, x_i: Array, ids: npt.NDArray[np.int64], x_known: Array, p: NeighbourParams) -> Mask:
    """Mask over ``ids`` (senders heard, positions ``x_known`` (k, 2))."""
    if ids.size == 0:
        return np.zeros(0, dtype=bool)
    diff = x_known - x_i
    r = np.sqrt(np.einsum("ij,ij->i", diff, diff))
    if p.rule == "range":
        return np.asarray(r <= p.range)
    if p.rule == "knn":
        order = np.lexsort((ids, r))
        mask = np.zeros(ids.size, dtype=bool)
        mask[order[: p.k]] = True
        return mask
    if p.rule == "gabriel":
        return gabriel(x_i, x_known) & (r <= p.range)
    if p.rule == "fixed":
        return np.array([(min(me, int(j)), max(me, int(j))) in p.links for j in ids], dtype=bool)
    raise ValueError(f"neighbours.rule must be range, knn, gabriel or fixed, got {p.rule!r}")


def gabriel(x_i: Array, x_known: Array) -> Mask:
    """Gabriel-graph neighbours of ``x_i`` among ``x_known`` (k, 2)."""
    k = x_known.shape[0]
    centre = (x_known + x_i) / 2.0  # (k, 2)
    rad2 = np.einsum("ij,ij->i", x_known - x_i, x_known - x_i) / 4.0
    d = centre[:, None, :] - x_known[None, :, :]  # (k, k, 2): centre of link a to agent b
    inside = np.einsum("abc,abc->ab", d, d) < rad2[:, None] * (1 - 1e-12)
    inside[np.arange(k), np.arange(k)] = False
    return np.asarray(~inside.any(axis=1))
