"""A user seeker's steps (``esc.variant`` = user code, :mod:`cosim.model.components`) of a
batch of links after their compiled ticks: the links of one agent, or of every team
member with a user seeker (:class:`cosim.sim.team.Team`), in one pass.

The batch is gathered by one compiled call (:func:`cosim.model.tick.seek_inputs`: what the
compiled seeker would get), their states copied out as one block; each link's own agent's
step is then called on that link alone (its state row, a copy, and its own j, r, s), and
what the steps return is checked and stored as one block. The order of the links does not
matter: each step reads and writes its own link's state only.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

from cosim.model import components as CP
from cosim.model import tick as K
from cosim.model.esc import NE
from cosim.model.layout import Slot

Array = npt.NDArray[np.float64]

_ESC = slice(int(Slot.ESC), int(Slot.ESC) + NE)


class Seekers:
    """The user seeker's steps of the links of agents by row: ``steps[k]``, the step of
    the agent of row ``k`` (its id ``ids[k]``), all of the seeker ``name``; ``loop``: the
    compiled loop of a ``jit = True`` seeker (:func:`cosim.model.components.compiled_links`,
    then every agent's step is the same compiled function); ``dt``: the tick, s."""

    def __init__(self, user: CP.UserCode, name: str, steps: Mapping[int, CP.SeekerStep], ids: Mapping[int, int],
                 loop: CP.LinksLoop | None, dt: float) -> None:
        self._user, self._name, self._steps, self._ids, self._loop, self._dt = user, name, steps, ids, loop, dt
        self._at = np.empty((0, 2), dtype=np.int64)  # per link: (row, slot)
        self._inp = np.empty((0, 3))  # per link: (j, r, s)
        self._done = np.zeros(1, dtype=np.int64)  # the compiled loop's link under way

    def step(self, rows: npt.NDArray[np.int64], G: Array, S3: Array, pa: Array, pe: Array, t: float) -> None:
        """Every link of the agents of ``rows`` (of ``G`` and the slot tables ``S3``) that
        their ticks at ``t`` (s) measured J on (not one held through a silence), stepped."""
        need = rows.size * S3.shape[1]
        if self._inp.shape[0] < need:
            self._at, self._inp = np.empty((need, 2), dtype=np.int64), np.empty((need, 3))
        at, inp = self._at, self._inp
        m = K.seek_inputs(rows, G, S3, pa, pe, t, at, inp)
        if not m:
            return
        ks, sl = at[:m, 0], at[:m, 1]
        name, user = self._name, self._user
        new: Array
        if self._loop is not None:  # a compiled seeker: one compiled call for every link
            new = np.empty((m, NE))
            loop, done = self._loop, self._done
            done[0] = 0
            user.call("esc.variant", name, lambda: self._ids[int(ks[done[0]])], t,
                      lambda: loop(S3, at, inp, m, t, self._dt, new, done))
            out: list[object] = list(new)
        else:
            out = []
            ids, rows_of = self._ids, ks.tolist()
            user.call("esc.variant", name, lambda: ids[rows_of[len(out)]], t,
                      lambda: _steps(self._steps, rows_of, inp[:m].tolist(), S3[ks, sl, _ESC], t, self._dt, out))
            try:
                new = np.array(out)
            except ValueError:  # ragged
                new = np.empty(0)
            if new.shape != (m, NE) or new.dtype.kind not in "fiu":  # raises, saying what the first bad one was
                new = np.array([CP.seeker_state(name, self._ids[k], t, v) for k, v in zip(rows_of, out, strict=True)])
        bad = ~np.isfinite(new).all(axis=1)
        if bad.any():  # raises, saying what the first one returned
            q = int(np.argmax(bad))
            CP.seeker_state(name, self._ids[int(ks[q])], t, out[q])
        S3[ks, sl, _ESC] = new


def _steps(steps: Mapping[int, CP.SeekerStep], rows: list[int], inp: list[list[float]], xs: Array, t: float,
           dt: float, out: list[object]) -> None:
    """Each link's step by its agent's seeker (``steps[row]``), its state a row of ``xs`` (a
    copy), into ``out`` (its length: the link under way)."""
    for k, (j, r, s), x in zip(rows, inp, xs, strict=True):
        out.append(steps[k](x, j, r, t, dt, s))
