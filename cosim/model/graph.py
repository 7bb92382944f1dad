"""Compiled neighbour graphs of one agent's tick (:mod:`cosim.model.tick`): the law's
neighbours among the senders it heard, by the rule of :class:`cosim.model.layout.Param`
(:mod:`cosim.model.neighbours` has the rules), and the sparser graph of those the seeker
runs on (``neighbours.seek``: Gabriel or the relative neighbourhood graph). Positions in
m, in the plane or in space.
"""

from __future__ import annotations

import numpy as np

from cosim.jit import jit
from cosim.model.layout import Param, Rule, Seek, Slot


@jit
def select_neighbours(S: np.ndarray, ns: int, xi0: float, yi0: float, pa: np.ndarray,
                      allowed: np.ndarray, zi0: float = 0.0) -> None:
    """Set ``S[:, SELECTED] = 1`` for the candidates (``S[:, CANDIDATE] = 1``, positions
    ``PX, PY, PZ`` at distance ``DIST``) that pass the neighbour rule of ``pa`` (see
    :mod:`cosim.model.neighbours`; Gabriel's circle is a sphere in 3-D; a live link's circle
    shrunk by ``Param.GABRIEL_KEEP``, ``neighbours.gabriel_keep``; a link to be born's grown by
    ``Param.GABRIEL_BIRTH``, ``neighbours.gabriel_birth``)."""
    for s in range(ns):
        S[s, Slot.SELECTED] = 0.0
    rule = int(pa[Param.RULE])
    if rule == Rule.RANGE or rule == Rule.GABRIEL:
        for s in range(ns):
            if S[s, Slot.CANDIDATE] > 0 and S[s, Slot.DIST] <= pa[Param.RANGE]:
                S[s, Slot.SELECTED] = 1.0
        if rule == Rule.GABRIEL:  # drop j when a witness lies inside the circle on (i, j)
            for s in range(ns):
                if S[s, Slot.SELECTED] == 0.0:
                    continue
                cx = 0.5 * (S[s, Slot.PX] + xi0)
                cy = 0.5 * (S[s, Slot.PY] + yi0)
                cz = 0.5 * (S[s, Slot.PZ] + zi0)
                rad2 = 0.25 * S[s, Slot.DIST] * S[s, Slot.DIST] * (1.0 - 1e-12)
                if S[s, Slot.LINK] > 0.0:  # a live link: the hysteresis of neighbours.gabriel_keep
                    rad2 *= 1.0 - pa[Param.GABRIEL_KEEP]
                else:  # a link to be born: neighbours.gabriel_birth's wider circle
                    rad2 *= 1.0 + pa[Param.GABRIEL_BIRTH]
                for m in range(ns):
                    if m == s or S[m, Slot.CANDIDATE] == 0.0 or S[m, Slot.DIST] > pa[Param.RANGE]:
                        continue
                    if (S[m, Slot.PX] - cx) ** 2 + (S[m, Slot.PY] - cy) ** 2 + (S[m, Slot.PZ] - cz) ** 2 < rad2:
                        S[s, Slot.SELECTED] = -1.0  # excluded, but still a witness for others
                        break
            for s in range(ns):
                if S[s, Slot.SELECTED] < 0:
                    S[s, Slot.SELECTED] = 0.0
    elif rule == Rule.KNN:  # k nearest, ties by sender id
        kk = int(pa[Param.KNN])
        for _ in range(kk):
            best = -1
            for s in range(ns):
                if S[s, Slot.CANDIDATE] > 0 and S[s, Slot.SELECTED] == 0.0:
                    if best < 0 or S[s, Slot.DIST] < S[best, Slot.DIST] or (
                            S[s, Slot.DIST] == S[best, Slot.DIST] and S[s, Slot.SENDER] < S[best, Slot.SENDER]):
                        best = s
            if best < 0:
                break
            S[best, Slot.SELECTED] = 1.0
    elif rule == Rule.FIXED:
        for s in range(ns):
            if S[s, Slot.CANDIDATE] > 0 and allowed[int(S[s, Slot.SENDER])] > 0:
                S[s, Slot.SELECTED] = 1.0
    else:
        raise ValueError("tick select_neighbours: unknown neighbour rule code")
    sparsify(S, ns, xi0, yi0, zi0, int(pa[Param.SEEK]))


@jit
def sparsify(S: np.ndarray, ns: int, xi0: float, yi0: float, zi0: float, seek: int) -> None:
    """Mark ``S[:, SELECTED] = 2`` the neighbours (``SELECTED = 1``, at ``PX, PY, PZ``, distance
    ``DIST`` m) that the seeker does not run on: with ``seek`` Gabriel, those with another
    neighbour strictly inside the circle (sphere) on (i, j); with RNG, those with another
    neighbour strictly nearer to both i and j than r_ij. The witnesses are the law's
    neighbours, sought or not, so the result does not depend on the order of the slots."""
    if seek == Seek.ALL:
        return
    if not (seek == Seek.GABRIEL or seek == Seek.RNG):
        raise ValueError("tick sparsify: unknown seek graph code")
    for s in range(ns):
        if S[s, Slot.SELECTED] <= 0.0:
            continue
        d2 = S[s, Slot.DIST] * S[s, Slot.DIST] * (1.0 - 1e-12)
        cx = 0.5 * (S[s, Slot.PX] + xi0)
        cy = 0.5 * (S[s, Slot.PY] + yi0)
        cz = 0.5 * (S[s, Slot.PZ] + zi0)
        for m in range(ns):
            if m == s or S[m, Slot.SELECTED] <= 0.0:
                continue
            if seek == Seek.GABRIEL:
                inside = (S[m, Slot.PX] - cx) ** 2 + (S[m, Slot.PY] - cy) ** 2 + (S[m, Slot.PZ] - cz) ** 2 < 0.25 * d2
            else:
                dj2 = ((S[m, Slot.PX] - S[s, Slot.PX]) ** 2 + (S[m, Slot.PY] - S[s, Slot.PY]) ** 2
                       + (S[m, Slot.PZ] - S[s, Slot.PZ]) ** 2)
                inside = S[m, Slot.DIST] * S[m, Slot.DIST] < d2 and dj2 < d2
            if inside:
                S[s, Slot.SELECTED] = 2.0
                break
