"""Dense teams (issue 29): the seeker runs on a sparser graph than the law's
(``neighbours.seek``). A link of the law outside it is not sought (``link_sought`` false
in the time series), is commanded at its own spacing (it pulls not), and the estimate
errors are over the links sought."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from cosim import config
from cosim.model.neighbours import NeighbourParams, select
from cosim.testing import run_sets

#: three agents on a line within range of each other: the range rule links all three pairs,
#: which no spacing can set at once (0-2 cannot be r* while 0-1 and 1-2 are)
LINE = ['scenario.name="custom"', "scenario.positions=[[0.0, 0.0], [50.0, 0.0], [100.0, 0.0]]",
        'esc.j_source="oracle"', "sim.duration=12.0"]


def _run(sets: list[str]) -> Any:
    return run_sets(sets)


def test_gabriel_and_rng_seek_graphs_of_the_range_law() -> None:
    # agent 0 at the origin; 1 at (60, 0) hides 2 at (120, 0) (inside the circle on (0, 2));
    # 3 at (50, 60) is in the lune of (0, 4) (78 m from both ends, less than 100 m) but
    # outside its circle (60 m from its centre, more than 50 m): RNG drops 0-4, Gabriel keeps it
    ids = np.array([1, 2, 3, 4])
    pos = np.array([[60.0, 0.0], [120.0, 0.0], [50.0, 60.0], [100.0, 0.0]])
    me = np.zeros(2)
    law = select(0, me, ids, pos, NeighbourParams("range", range=150.0, seek="gabriel"))
    assert law.tolist() == [True, True, True, True]  # the law keeps its graph
    gab = select(0, me, ids, pos, NeighbourParams("range", range=150.0, seek="gabriel"), sought=True)
    assert gab.tolist() == [True, False, True, False]  # 1 lies inside the circles on (0, 2) and (0, 4)
    ids2, pos2 = np.array([1, 2]), np.array([[50.0, 60.0], [100.0, 0.0]])
    gab2 = select(0, me, ids2, pos2, NeighbourParams("range", range=150.0, seek="gabriel"), sought=True)
    rng2 = select(0, me, ids2, pos2, NeighbourParams("range", range=150.0, seek="rng"), sought=True)
    assert gab2.tolist() == [True, True] and rng2.tolist() == [True, False]
    every = select(0, me, ids, pos, NeighbourParams("range", range=150.0), sought=True)
    assert every.tolist() == [True, True, True, True]  # seek = "all": every link sought


def test_an_unknown_seek_graph_is_refused() -> None:
    with pytest.raises(ValueError, match=r"neighbours\.seek"):
        NeighbourParams("range", seek="delaunay")
    with pytest.raises(config.ConfigError, match=r"neighbours\.seek"):
        config.resolve({}, ['neighbours.seek="delaunay"'])


def test_a_line_sets_its_near_spacings_when_the_far_link_is_not_sought() -> None:
    """The range law links 0-2 too; sought, it asks for r* where 0-1 and 1-2 do: the line
    settles at a compromise. Seeking on the Gabriel graph, 0-2 (agent 1 inside its circle)
    has no estimate, pulls not, and 0-1, 1-2 reach r*."""
    every = _run([*LINE, 'neighbours.seek="all"'])
    sparse = _run([*LINE, 'neighbours.seek="gabriel"'])
    r_star = sparse.summary["r_star"]
    for res in (every, sparse):
        assert res.summary["links_final"] == 6  # the law's graph: all three pairs, both ways
    assert "links_sought_final" not in every.summary
    assert sparse.summary["links_sought_final"] == 4
    ts = sparse.timeseries
    far = (np.minimum(ts["link_i"], ts["link_j"]) == 0) & (np.maximum(ts["link_i"], ts["link_j"]) == 2)
    assert "link_sought" not in every.timeseries
    assert far.any() and not ts["link_sought"][far].any() and ts["link_sought"][~far].all()
    pos = sparse.timeseries["positions"][-1]
    near = [np.hypot(*(pos[1] - pos[0])), np.hypot(*(pos[2] - pos[1]))]
    assert max(abs(d - r_star) for d in near) < 0.05 * r_star
    assert sparse.summary["estimate_error_max"] < 0.05
    # every link sought: the far link's estimate is off r* by the geometry's compromise
    assert every.summary["estimate_error_max"] > 0.10


def test_a_link_not_sought_rests_at_its_spacing() -> None:
    """The far link of the line, not sought, is born at 100 m and ends near 2 r*: its r_hat
    follows its spacing (frozen at 100 m, a link sought later would start far from where the
    geometry put it and pull the team there)."""
    res = _run([*LINE, 'neighbours.seek="gabriel"'])
    ts = res.timeseries
    last = ts["link_sample"] == len(ts["t"]) - 1
    far = last & ~ts["link_sought"]
    assert far.sum() == 2  # 0 -> 2 and 2 -> 0
    assert np.all(ts["spacing"][far] > 125.0)  # near 2 r*, far from its 100 m at birth
    assert np.all(np.abs(ts["r_hat"][far] - ts["spacing"][far]) < 1.0)


@pytest.mark.parametrize(("sets", "seek"), [
    (['esc.j_source="packets"'], "gabriel"),  # the paper's scenario: the range rule
    (['esc.j_source="oracle"'], "gabriel"),
    ([], "all"),  # J from the model: the paper's tuning, nothing changed
    (['esc.j_source="packets"', 'esc.tuning="paper"'], "all"),
    (['esc.j_source="packets"', 'neighbours.rule="gabriel"'], "all"),  # sparse already
    (['esc.j_source="packets"', 'scenario.name="chain"'], "all"),  # fixed links
    (['esc.j_source="packets"', 'neighbours.seek="all"'], "all"),  # the user's own key wins
])
def test_the_automatic_tuning_seeks_on_the_gabriel_graph_of_a_dense_team(sets: list[str], seek: str) -> None:
    assert config.resolve({}, sets)["neighbours"]["seek"] == seek
