"""Every variant code is named: a code appended to a list (a new built-in variant whose
branches are not written yet) is rejected by every compiled branch on it, never taken
for another family; and each kernel's families are the ones its enum declares."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from cosim.model import esc as ES
from cosim.model import tick as K
from cosim.model.tick import Param, Slot
from radios import kernels as E
from radios.estimators import KINDS, TIMED, EstimatorParams


def _appended(enum: type) -> int:
    """The code a member appended to ``enum`` would get."""
    return max(int(m) for m in enum) + 1


def test_every_code_table_is_its_enum() -> None:
    assert ES.VARIANTS == {m.name.lower(): int(m) for m in ES.Variant if m is not ES.Variant.USER}
    assert K.RULES == {m.name.lower(): int(m) for m in K.Rule}
    assert K.J_SOURCES == {m.name.lower(): int(m) for m in K.Source}
    assert KINDS == tuple(m.name.lower() for m in E.Kind if m is not E.Kind.EXTERNAL)
    assert [int(E.Kind[k.upper()]) for k in KINDS] == list(range(len(KINDS)))  # the kernel's order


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
    ep = EstimatorParams().array()
    Ob = np.zeros((1, E.ROW))
    pa = np.zeros(len(Param))
    pa[Param.J_SOURCE] = _appended(K.Source)
    with pytest.raises(ValueError, match="unknown J source"):
        K.measure(S, Ob, 0, np.zeros(len(K.Own)), pa, ep, 0.0)


def _ep(kind: str | int, **kw: float) -> np.ndarray:
    """The parameter vector of ``kind`` (a name, or a bare code in the kind's place)."""
    ep = EstimatorParams(kind=kind if isinstance(kind, str) else "raw", **kw).array()  # type: ignore[arg-type]
    if not isinstance(kind, str):
        ep[0] = kind  # EP_KIND
    return ep


@pytest.mark.parametrize("call", ["reset", "update", "value"])
def test_an_appended_estimator_kind_is_rejected_not_timed(call: str) -> None:
    ep = _ep(_appended(E.Kind))
    row, win = np.zeros(E.ROW), np.zeros(4)
    with pytest.raises(ValueError, match="unknown kind"):
        if call == "reset":
            E.est_reset(row, ep)
        elif call == "update":
            E.est_update(row, win, ep, 1.0, 0.0)
        else:
            E.est_value(row, ep)


def test_the_timed_family_is_the_declared_one() -> None:
    assert TIMED == ("ewma_time", "snr") == tuple(k.name.lower() for k in E.Kind if k.timed)
    for kind in ("beta", "ewma_time"):  # a lost sample after the prior of 2 received ones: only beta counts it
        ep = _ep(kind, prior_success=2.0, forgetting=0.5, tau=1.0)
        row = np.zeros(E.ROW)
        E.est_reset(row, ep)
        E.est_update(row, np.zeros(4), ep, 0.0, 0.0)
        assert E.est_value(row, ep) == (1.0 if E.Kind[kind.upper()].timed else 0.5)


@pytest.mark.parametrize("kind", list(E.Kind))
def test_only_the_external_kind_leaves_its_estimate_to_the_caller(kind: E.Kind) -> None:
    ep = _ep(int(kind))
    row = np.zeros(E.ROW)
    E.est_reset(row, ep)
    assert (row[E.EXT_FRESH] == 1.0) == (kind is E.Kind.EXTERNAL)
    assert math.isnan(row[E.EXT_SNR]) == (kind is E.Kind.EXTERNAL)
    E.est_update(row, np.zeros(4), ep, 0.0, 0.0)  # a lost sample
    if kind is E.Kind.EXTERNAL:
        assert (row[E.EXT_RECEIVED], row[E.EXT_MISSED], E.est_value(row, ep)) == (0.0, 1.0, 0.0)
        E.external_taken(row, 0.25)
        assert (row[E.EXT_FRESH], row[E.EXT_MISSED], E.est_value(row, ep)) == (0.0, 0.0, 0.25)
    else:
        assert E.est_value(row, ep) > 0.0


#: the modules outside the tick that read or write beacon rows (columns cosim.model.beacon.Col)
BEACON_READERS = ("cosim/net/_medium_kernel.py", "cosim/net/medium.py", "cosim/net/transport.py",
                  "cosim/net/wire.py", "cosim/net/_wire_kernel.py")
#: a beacon row (``rows``, ``row``, ``prow``, ``cat``) indexed by a bare column number
BARE_COLUMN = re.compile(r"\b(?:rows|row|prow|cat)\[(?:[^\[\]\n]|\[[^\]\n]*\])*?,\s*\d+(?::\d*)?\s*\]"
                         r"|\brow\[\d+\]")


def bare_columns(source: str) -> list[str]:
    return BARE_COLUMN.findall(source)


def test_the_bare_column_pattern_finds_what_it_should() -> None:
    assert bare_columns("s = rows[b[k], 2] + prow[k, 3] + row[1] + rows[:, 8:10] + pb[c, 0]") == [
        "rows[b[k], 2]", "prow[k, 3]", "row[1]", "rows[:, 8:10]"]
    assert bare_columns("rows[b, Col.TX] + rows[:, Col.SEQ] + out[q, 0]") == []


@pytest.mark.parametrize("path", BEACON_READERS)
def test_beacon_rows_are_read_by_column_name(path: str) -> None:
    source = (Path(__file__).resolve().parents[2] / path).read_text()
    assert bare_columns(source) == []
