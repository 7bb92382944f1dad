"""``neighbours.gabriel_keep`` (issue 29, shadowing on the Gabriel layout): hysteresis of the
Gabriel rule, so that a link whose witness sits on its circle does not die and come back
every few ticks (a live link dies only for a witness well inside its circle)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.config import build
from cosim.config.resolve import load
from cosim.model.graph import select_neighbours
from cosim.model.layout import SLOT_WIDTH, Param, Rule, Seek, Slot

#: agent 0 at the origin; slot 0: agent 1 at (100, 0); slot 1: a witness at (50, 45), inside the
#: circle on (0, 1) (45 m from its centre, radius 50 m) but outside that circle shrunk to 0.75 of
#: its radius squared (43.3 m)
WITNESS = (50.0, 45.0)


def _selected(keep: float, alive: bool, witness: tuple[float, float] = WITNESS, birth: float = 0.0) -> float:
    """Agent 0 at the origin, agent 1 at (100, 0), a witness at ``witness``: slot 0's selection
    under ``neighbours.gabriel_keep = keep`` and ``gabriel_birth = birth``, its link alive or not."""
    S = np.zeros((2, SLOT_WIDTH))
    for s, (x, y) in enumerate(((100.0, 0.0), witness)):
        S[s, Slot.CANDIDATE], S[s, Slot.PX], S[s, Slot.PY], S[s, Slot.DIST] = 1.0, x, y, math.hypot(x, y)
        S[s, Slot.LINK] = 1.0 if alive else 0.0
    pa = np.zeros(len(Param))
    pa[Param.RULE], pa[Param.RANGE], pa[Param.SEEK] = Rule.GABRIEL, 1000.0, Seek.ALL
    pa[Param.GABRIEL_KEEP], pa[Param.GABRIEL_BIRTH] = keep, birth
    select_neighbours(S, 2, 0.0, 0.0, pa, np.ones(3))
    return float(S[0, Slot.SELECTED])


def test_without_it_a_witness_inside_the_circle_drops_the_link_alive_or_not() -> None:
    assert _selected(0.0, alive=True) == 0.0 and _selected(0.0, alive=False) == 0.0


def test_with_it_a_live_link_stays_but_no_link_is_born() -> None:
    assert _selected(0.25, alive=True) == 1.0  # kept: the witness is outside the shrunk circle
    assert _selected(0.25, alive=False) == 0.0  # born only with no witness inside the circle itself
    assert _selected(0.1, alive=True) == 0.0  # 0.9 of the radius squared: 47.4 m, the witness is inside


def test_the_key_reaches_the_kernel_and_is_checked() -> None:
    cfg = load(None, ["neighbours.rule=\"gabriel\"", "neighbours.gabriel_keep=0.2"])
    assert build.agent(cfg).array()[Param.GABRIEL_KEEP] == pytest.approx(0.2)
    with pytest.raises(Exception, match="gabriel_keep"):
        load(None, ["neighbours.gabriel_keep=1.0"])


def test_gabriel_birth_keeps_a_link_unborn_while_a_witness_is_near_its_circle() -> None:
    """``neighbours.gabriel_birth``: a witness at (50, 55), 55 m from the centre, outside the circle
    (radius 50 m) but inside it grown to 1.44 of its radius squared (60 m): the link is not born with
    it, is born without it, and a live link is not held to the wider circle (it dies only inside
    the circle itself, or gabriel_keep's)."""
    near = (50.0, 55.0)
    assert _selected(0.0, False, near) == 1.0
    assert _selected(0.0, False, near, birth=0.44) == 0.0
    assert _selected(0.0, True, near, birth=0.44) == 1.0
    assert _selected(0.0, False, (50.0, 65.0), birth=0.44) == 1.0  # 65 m: outside the grown circle too


def test_gabriel_birth_reaches_the_kernel_and_is_checked() -> None:
    cfg = load(None, ["neighbours.rule=\"gabriel\"", "neighbours.gabriel_birth=0.3"])
    assert build.agent(cfg).array()[Param.GABRIEL_BIRTH] == pytest.approx(0.3)
    with pytest.raises(Exception, match="gabriel_birth"):
        load(None, ["neighbours.gabriel_birth=-0.1"])
