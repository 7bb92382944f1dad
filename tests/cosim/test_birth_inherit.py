"""``esc.birth_inherit`` (issue 29, shadowing on the Gabriel layout): a link born new starts
with ``r_hat`` at the median of its agent's other sought links' estimates, not at its
spacing (SPEC 2.3, the default)."""

from __future__ import annotations

import numpy as np

from cosim.testing import run_sets

#: agent 0 with a link of 60 m to agent 1 and of 100 m to agent 2; nothing reaches link 0-2
#: from 3.0 to 3.4 s, so it dies (no hold) and is born new at 3.4 s (no resume)
TRIO = ['scenario.name="custom"', "scenario.positions=[[0.0, 0.0], [60.0, 0.0], [0.0, 100.0]]",
        'esc.j_source="oracle"', "sim.duration=4.0", "neighbours.timeout=0.1", "neighbours.hold=0.0",
        "esc.resume=0.0", "esc.k=1e-9", "esc.track=0.0"]
BLACKOUT = {"faults": [{"kind": "blackout", "link": [0, 2], "start": 3.0, "end": 3.4}]}


def _reborn(inherit: bool) -> tuple[float, float, float]:
    """(r_hat of link 0-2 at its rebirth, of link 0-1 then, the spacing 0-2 then), m."""
    ts = run_sets([*TRIO, f"esc.birth_inherit={str(inherit).lower()}"], BLACKOUT).timeseries
    t = ts["t"][ts["link_sample"]]
    m02 = (ts["link_i"] == 0) & (ts["link_j"] == 2) & (t > 3.35)
    k = int(np.flatnonzero(m02)[0])
    m01 = (ts["link_i"] == 0) & (ts["link_j"] == 1) & (ts["link_sample"] == ts["link_sample"][k])
    return float(ts["r_hat"][k]), float(ts["r_hat"][m01][0]), float(ts["spacing"][k])


def test_a_link_born_new_starts_at_its_spacing_by_default() -> None:
    r02, r01, spacing = _reborn(False)
    assert abs(r02 - spacing) < 6.0 and abs(r02 - r01) > 20.0, (r02, r01, spacing)


def test_with_birth_inherit_it_starts_at_the_agents_other_estimates() -> None:
    """Agent 0's one other sought link is 0-1 (its r_hat still near 60 m, no gain): the reborn
    link takes that, some 40 m from its own spacing."""
    r02, r01, spacing = _reborn(True)
    assert abs(r02 - r01) < 1e-6 and abs(r02 - spacing) > 20.0, (r02, r01, spacing)
