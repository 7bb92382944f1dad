"""Every variant code is named: a code appended to a list (a new built-in variant whose
branches are not written yet) is rejected by every compiled branch on it, never taken
for another family; and each kernel's families are the ones its enum declares."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.model import esc as ES
from cosim.model import tick as K
from cosim.model.tick import Param, Slot
from radios import _est_kernel as E


def _appended(enum: type) -> int:
    """The code a member appended to ``enum`` would get."""
    return max(int(m) for m in enum) + 1


def test_every_code_table_is_its_enum() -> None:
    assert ES.VARIANTS == {m.name.lower(): int(m) for m in ES.Variant if m is not ES.Variant.USER}
    assert K.RULES == {m.name.lower(): int(m) for m in K.Rule}
    assert K.J_SOURCES == {m.name.lower(): int(m) for m in K.Source}
    assert E.KINDS == {m.name.lower(): int(m) for m in E.Kind if m is not E.Kind.EXTERNAL}


def test_an_appended_seeker_variant_is_rejected_not_regressed() -> None:
    p = ES.EscParams(variant="regress").array()
    p[ES.P_VARIANT] = _appended(ES.Variant)
    x = np.zeros(ES.NE)
    ES.born_row(x, 50.0, 1.0)
    with pytest.raises(ValueError, match="unknown seeker variant"):
        ES.step_row(x, 1.0, 50.0, 0.5, 1e-3, p)


@pytest.mark.parametrize("variant", list(ES.Variant))
def test_the_seekers_gradient_family_is_the_declared_one(variant: ES.Variant) -> None:
    """With the settled decay clock, the clock follows the sign of the gradient estimate:
    ``XI`` for the demodulated variants, ``COV`` for the others (the user's: untouched)."""
    p = ES.EscParams(decay_clock="settled").array()
    p[ES.P_VARIANT] = variant
    x = np.zeros(ES.NE)
    ES.born_row(x, 50.0, 1.0)
    x[ES.XI], x[ES.COV] = 1.0, -1.0
    ES.step_row(x, 1.0, 50.0, 0.0, 1e-3, p)
    if variant is ES.Variant.USER:
        assert x[ES.SETTLE] == 0.0 and x[ES.R_HAT] == 50.0
    else:
        assert (x[ES.SETTLE] > 0.0) == variant.demodulated


def test_an_appended_neighbour_rule_is_rejected() -> None:
    S = np.zeros((2, K.SLOT_WIDTH))
    S[:, Slot.CANDIDATE] = 1.0
    pa = np.zeros(len(Param))
    pa[Param.RANGE] = 1e9
    pa[Param.RULE] = _appended(K.Rule)
    with pytest.raises(ValueError, match="unknown neighbour rule"):
        K.select_neighbours(S, 2, 0.0, 0.0, pa, np.ones(2, dtype=np.uint8))


def test_an_appended_j_source_is_rejected_not_packets() -> None:
    S = np.zeros((1, K.SLOT_WIDTH))
    S[0, Slot.DIST] = 10.0
    ep = np.zeros(E.EP_LEN)
    Ob = np.zeros((1, E.ROW))
    pa = np.zeros(len(Param))
    pa[Param.J_SOURCE] = _appended(K.Source)
    with pytest.raises(ValueError, match="unknown J source"):
        K.measure(S, Ob, 0, np.zeros(len(K.Own)), pa, ep, 0.0)


@pytest.mark.parametrize("call", ["reset", "update", "value"])
def test_an_appended_estimator_kind_is_rejected_not_timed(call: str) -> None:
    ep = np.zeros(E.EP_LEN)
    ep[E.EP_KIND] = _appended(E.Kind)
    ep[E.EP_TAU] = 1.0
    row, win = np.zeros(E.ROW), np.zeros(4)
    with pytest.raises(ValueError, match="unknown kind"):
        if call == "reset":
            E.est_reset(row, ep)
        elif call == "update":
            E.est_update(row, win, ep, 1.0, 0.0)
        else:
            E.est_value(row, ep)


@pytest.mark.parametrize("kind", list(E.Kind))
def test_the_estimators_prior_family_is_the_declared_one(kind: E.Kind) -> None:
    """The counting kinds start from the prior; the timed ones (and the caller's) from nothing."""
    ep = np.zeros(E.EP_LEN)
    ep[E.EP_KIND] = kind
    ep[E.EP_PRIOR_SUCCESS] = 2.0
    row = np.zeros(E.ROW)
    E.est_reset(row, ep)
    assert row[E.A] == (0.0 if kind.timed or kind is E.Kind.EXTERNAL else 2.0)
    assert (row[E.EXT_FRESH] == 1.0) == (kind is E.Kind.EXTERNAL)
    assert math.isnan(row[E.EXT_SNR]) == (kind is E.Kind.EXTERNAL)
