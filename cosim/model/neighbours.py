"""Neighbour rules: which of the senders an agent hears count as its neighbours.

Each rule is a function of the agent's own position and the positions it knows
of the senders it heard within the timeout (m):

* ``range``: r_ij <= range (the paper's rule, range = r_x).
* ``knn``: the k nearest (ties broken by sender id).
* ``gabriel``: j is a neighbour unless another known agent lies strictly inside the
  circle with diameter (x_i, x_j) (the Gabriel graph over what the agent knows);
  links longer than ``range`` are excluded too.
* ``fixed``: an explicit set of undirected links.

The seeker may run on a sparser graph than the law's (``seek``, a dense team: the
paper's range rule links every pair within 150 m, whose spacings no team in the plane can
all set): ``all`` (every link), ``gabriel`` or ``rng`` (the Gabriel or the relative
neighbourhood graph of the law's neighbours, by what the agent knows). A link of the law
outside it is kept (it counts in ``d_ij`` and in the graph's connectivity) but carries no
estimate: it is commanded at its own spacing, so it pulls not, and its seeker rests at that
spacing (sought later, it starts there).

The rules run inside the agents' compiled tick
(:func:`cosim.model.tick.select_neighbours`); :func:`select` calls the same
code on plain arrays. :data:`RULES` is the one list of them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from cosim.model import tick as K
from cosim.model.tick import Param, Slot

Array = npt.NDArray[np.float64]
Mask = npt.NDArray[np.bool_]
RULES = K.RULES  #: rule name -> its code in the compiled tick
SEEKS = K.SEEKS  #: seek graph name -> its code in the compiled tick


@dataclass(frozen=True)
class NeighbourParams:
    rule: str = "range"
    range: float = 150.0  #: m
    k: int = 3
    timeout: float = 0.1  #: s
    hold: float = 0.0  #: a neighbour stays one while heard within this, s (below the timeout: the timeout)
    links: frozenset[tuple[int, int]] = field(default_factory=frozenset)
    seek: str = "all"  #: the links the seeker runs on: all, or the gabriel or rng graph of the law's
    fade_hold: float = 0.0  #: and within this many of the mean silence heard from it (0: off)
    hold_max: float = 10.0  #: but no longer than this, s (the fade hold's bound)
    gabriel_keep: float = 0.0  #: a live Gabriel link dies only for a witness inside (1 - this) of its circle's radius squared (0: off)
    gabriel_birth: float = 0.0  #: a Gabriel link is born only with no witness inside (1 + this) of its circle's radius squared (0: off)
    seek_age: float = 0.0  #: a link is sought only once it has been a neighbour this long since it was born new, s (0: from its birth)
    seek_clock: str = "lived"  #: what seek_age counts: "lived", its lives since it was born new; "life", its current life
    seek_young: str = "rest"  #: a young link: "rest", commanded at its spacing (pulls not); "hold", pulled to its r_hat, not sought

    def __post_init__(self) -> None:
        if self.rule not in RULES:
            raise ValueError(f"neighbours.rule must be one of {sorted(RULES)}, got {self.rule!r}")
        if self.seek not in SEEKS:
            raise ValueError(f"neighbours.seek must be one of {sorted(SEEKS)}, got {self.seek!r}")
        if self.seek_clock not in ("lived", "life"):
            raise ValueError(f"neighbours.seek_clock must be lived or life, got {self.seek_clock!r}")
        if self.seek_young not in ("rest", "hold"):
            raise ValueError(f"neighbours.seek_young must be rest or hold, got {self.seek_young!r}")


def select(me: int, x_i: Array, ids: npt.NDArray[np.int64], x_known: Array, p: NeighbourParams,
           sought: bool = False) -> Mask:
    """Mask over ``ids``, the senders heard, at positions ``x_known`` (k, 2) m: the law's
    neighbours (with ``sought``, those the seeker runs on, ``p.seek``)."""
    k = ids.size
    S = np.zeros((k, K.SLOT_WIDTH))
    S[:, Slot.SENDER] = ids
    S[:, Slot.CANDIDATE] = 1.0
    S[:, Slot.PX] = x_known[:, 0]
    S[:, Slot.PY] = x_known[:, 1]
    S[:, Slot.DIST] = np.hypot(x_known[:, 0] - x_i[0], x_known[:, 1] - x_i[1])
    pa = np.zeros(len(Param))
    pa[Param.RULE], pa[Param.RANGE], pa[Param.KNN], pa[Param.SEEK] = RULES[p.rule], p.range, p.k, SEEKS[p.seek]
    n = int(max(ids.max(initial=0), me)) + 1
    allowed = np.zeros(n, dtype=np.uint8)
    for a, b in p.links:
        if a == me and b < n:
            allowed[b] = 1
        elif b == me and a < n:
            allowed[a] = 1
    K.select_neighbours(S, k, float(x_i[0]), float(x_i[1]), pa, allowed)
    sel = S[:, Slot.SELECTED]
    return np.asarray((sel > 0) & (sel <= 1) if sought else sel > 0)
