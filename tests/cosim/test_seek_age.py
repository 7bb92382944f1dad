"""``neighbours.seek_age`` (issue 29, the Gabriel layout's flickering links): a link is sought
only once it has been a neighbour for that long since it was born new (its resumed lives
counted); younger, it is commanded at its spacing and pulls not, as a link outside
``neighbours.seek``, and the time series says so (``link_sought``)."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.config import build
from cosim.config.resolve import load
from cosim.model.layout import Param
from cosim.testing import run_sets

#: agent 0 with a link of 60 m to agent 1 and of 100 m to agent 2; nothing reaches link 0-2
#: from 3.0 to 3.4 s, so it dies (no hold) and is born again at 3.4 s
TRIO = ['scenario.name="custom"', "scenario.positions=[[0.0, 0.0], [60.0, 0.0], [0.0, 100.0]]",
        'esc.j_source="oracle"', "sim.duration=5.0", "neighbours.timeout=0.1", "neighbours.hold=0.0"]
BLACKOUT = {"faults": [{"kind": "blackout", "link": [0, 2], "start": 3.0, "end": 3.4}]}
AGE = 0.5  #: s


def _link(ts: dict[str, np.ndarray], i: int, j: int) -> tuple[np.ndarray, ...]:
    """Link i-j's rows: their times (s), whether sought, r_hat and the spacing (m)."""
    m = (ts["link_i"] == i) & (ts["link_j"] == j)
    return ts["t"][ts["link_sample"][m]], ts["link_sought"][m], ts["r_hat"][m], ts["spacing"][m]


def test_a_link_reborn_new_is_not_sought_while_young_and_rests_at_its_spacing() -> None:
    ts = run_sets([*TRIO, "esc.resume=0.0", f"neighbours.seek_age={AGE}"], BLACKOUT).timeseries
    t, sought, r_hat, spacing = _link(ts, 0, 2)
    young = ((t < AGE - 0.02) | ((t > 3.4) & (t < 3.4 + AGE - 0.02)))
    old = ((t > AGE + 0.02) & (t < 3.0)) | (t > 3.4 + AGE + 0.05)
    assert young.sum() > 50 and old.sum() > 50
    assert not sought[young].any() and sought[old].all()
    # young, its seeker has not run: r_hat is the spacing low-passed (the dither does not run either)
    assert np.max(np.abs(r_hat[young] - spacing[young])) < 1.0
    t1, sought1, _, _ = _link(ts, 0, 1)  # the other link, never silent: sought from AGE on
    assert not sought1[t1 < AGE - 0.02].any() and sought1[t1 > AGE + 0.02].all()


def test_a_link_resumed_keeps_its_age() -> None:
    """Born again within ``esc.resume`` of its death, the link has been a neighbour for 3 s
    already: it is sought at once."""
    ts = run_sets([*TRIO, "esc.resume=2.0", f"neighbours.seek_age={AGE}"], BLACKOUT).timeseries
    t, sought, _, _ = _link(ts, 0, 2)
    assert (t > 3.4).sum() > 50 and sought[t > 3.4].all()


def test_off_by_default_every_link_is_sought_from_its_birth() -> None:
    ts = run_sets([*TRIO, "esc.resume=0.0"], BLACKOUT).timeseries
    t, _, _, _ = _link(ts, 0, 2)  # (the range rule: auto seeks on its Gabriel graph, here every link)
    assert ((t > 3.4) & (t < 3.4 + AGE)).sum() > 20 and ts["link_sought"].all()
    cfg = load(None, [])
    assert cfg["neighbours"]["seek_age"] == 0.0 and build.agent(cfg).array()[Param.SEEK_AGE] == 0.0


def test_the_key_reaches_the_kernel_and_is_checked() -> None:
    cfg = load(None, ["neighbours.rule=\"gabriel\"", "neighbours.seek_age=2.5"])
    assert build.agent(cfg).array()[Param.SEEK_AGE] == pytest.approx(2.5)
    with pytest.raises(Exception, match=r"neighbours\.seek_age"):
        load(None, ["neighbours.seek_age=-1"])


def test_the_tuning_section_says_what_ran() -> None:
    """``summary.json``'s ``tuning`` section (``tuning.explain``) names the age the run used."""
    from cosim.config import tuning

    e = tuning.explain(load(None, ["neighbours.rule=\"gabriel\"", "neighbours.seek_age=2.5"]))
    assert e["links"]["seek_age"] == 2.5 and "neighbours.seek_age: configuration" in e["links"]["why"]
    assert tuning.explain(load(None, []))["links"]["seek_age"] == 0.0


def test_with_the_life_clock_a_resumed_life_is_young_too() -> None:
    """``neighbours.seek_clock = "life"``: the link resumed at 3.4 s (its estimate kept) is not
    sought for ``AGE`` s, as a link born new; the other link is sought from ``AGE`` on as before."""
    ts = run_sets([*TRIO, "esc.resume=2.0", f"neighbours.seek_age={AGE}", 'neighbours.seek_clock="life"'],
                  BLACKOUT).timeseries
    t, sought, _, _ = _link(ts, 0, 2)
    young, old = (t > 3.4) & (t < 3.4 + AGE - 0.02), t > 3.4 + AGE + 0.05
    assert young.sum() > 20 and old.sum() > 20 and not sought[young].any() and sought[old].all()
    t1, sought1, _, _ = _link(ts, 0, 1)
    assert sought1[t1 > AGE + 0.02].all()
    with pytest.raises(Exception, match=r"neighbours\.seek_clock"):
        load(None, ['neighbours.seek_clock="forever"'])


def test_held_a_young_link_keeps_its_birth_spacing_and_pulls_to_it() -> None:
    """``neighbours.seek_young = "hold"``: link 0-2, born new at 3.4 s, is not sought for ``AGE`` s
    and its r_hat stays at the spacing it was born at (its seeker not run, no dither), while with
    ``rest`` r_hat follows the spacing; the other link is sought from ``AGE`` on either way."""
    base = [*TRIO, "esc.resume=0.0", f"neighbours.seek_age={AGE}"]
    ts = run_sets([*base, 'neighbours.seek_young="hold"'], BLACKOUT).timeseries
    t, sought, r_hat, _ = _link(ts, 0, 2)
    young = (t > 3.4) & (t < 3.4 + AGE - 0.02)
    assert young.sum() > 20 and not sought[young].any() and np.ptp(r_hat[young]) < 1e-9
    assert sought[t > 3.4 + AGE + 0.05].all()
    with pytest.raises(Exception, match=r"neighbours\.seek_young"):
        load(None, ['neighbours.seek_young="drift"'])
