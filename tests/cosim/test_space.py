"""Agents in three dimensions (``scenario.dimensions = 3``, issue 27 item 6): a team in
space at one altitude is the planar team, bit for bit; the radio's distance is the distance
in space; the ``3d`` body keeps its thrust bound; bad input in space is one line naming
its key."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cosim import config
from cosim.cli import main
from cosim.model.beacon import WIDTH_3D, Col
from cosim.model.dynamics import Body3D, DoubleIntegrator, body_3d_update, thrust_3d
from cosim.net import _pairs_kernel as PK
from cosim.sim.kernel import Result, Simulation
from cosim.testing import WALL_KEYS

PLANE = [[0.0, 0.0], [40.0, 0.0], [0.0, 40.0], [40.0, 40.0], [20.0, 70.0]]


def _run(positions: list[list[float]], *sets: str, duration: float = 0.4) -> Result:
    cfg = config.resolve({"scenario": {"name": "custom", "positions": positions}},
                         [f"sim.duration={duration}", *sets])
    return Simulation(cfg).run()


def _same_but_positions(a: Result, b: Result) -> None:
    """Every series but the positions and every summary figure but the machine's are equal."""
    for k, v in a.timeseries.items():
        if k != "positions":
            assert np.array_equal(v, b.timeseries[k], equal_nan=True), k
    for k, v in a.summary.items():
        if k not in WALL_KEYS:
            assert v == b.summary[k] or (v != v and b.summary[k] != b.summary[k]), k


@pytest.mark.parametrize("sets", [(), ('esc.j_source="oracle"', 'neighbours.rule="gabriel"',
                                        "control.extrapolate=true")])
def test_a_team_in_space_at_one_altitude_is_the_planar_team_bit_for_bit(sets: tuple[str, ...]) -> None:
    """The law, the neighbour rules, J and the radio are the same formulas in space: at one
    altitude every difference in z is 0 and adds exactly nothing."""
    flat = _run(PLANE, *sets)
    high = _run([[x, y, 35.0] for x, y in PLANE], "scenario.dimensions=3", *sets)
    p2, p3 = flat.timeseries["positions"], high.timeseries["positions"]
    assert p2.shape[2] == 2 and p3.shape[2] == 3
    assert np.array_equal(p3[..., :2], p2)
    assert np.all(p3[..., 2] == 35.0)
    assert np.ptp(p2[-1] - p2[0]) > 0.1  # the team moved: the test compares something
    _same_but_positions(flat, high)


def test_the_3d_body_without_gravity_at_one_altitude_is_the_double_integrator() -> None:
    """``3d`` with ``gravity = 0`` is ``double`` in three axes: at one altitude, bit for bit
    (both unsaturated: their cuts differ, ``double``'s along the acceleration, ``3d``'s
    the vertical channel first)."""
    flat = _run(PLANE, 'agent.dynamics="double"', "agent.double.accel_max=1e6", duration=0.3)
    high = _run([[x, y, 35.0] for x, y in PLANE], "scenario.dimensions=3", 'agent.dynamics="3d"',
                "agent.3d.gravity=0", "agent.3d.thrust_max=1e6", duration=0.3)
    assert np.array_equal(high.timeseries["positions"][..., :2], flat.timeseries["positions"])
    _same_but_positions(flat, high)


def test_the_radio_decides_at_the_distance_in_space() -> None:
    """Every pair kernel (all pairs, the grid of cells) measures the beacon's true position,
    altitude included, against the receiver's: a receiver straight above is its altitude away,
    and one beyond the cutoff in space is not a pair although it is within it on the ground."""
    rows = np.zeros((1, WIDTH_3D))
    rows[0, Col.SENDER] = 0
    rows[0, Col.TX], rows[0, Col.TY], rows[0, Col.TZ] = 10.0, 20.0, 30.0
    pos = np.array([[10.0, 20.0, 30.0], [10.0, 20.0, 75.0], [13.0, 24.0, 42.0], [10.0, 20.0, 131.0]])
    cand = np.arange(4, dtype=np.int64)
    cutoff = 100.0
    out_b, out_r, out_d = np.empty(4, dtype=np.int64), np.empty(4, dtype=np.int64), np.empty(4)
    q = PK.all_pairs(rows, cand, pos[None], np.zeros(1, dtype=np.int64), cutoff, out_b, out_r, out_d)
    assert out_r[:q].tolist() == [1, 2]  # 0 is the sender; 3 is 101 m above it
    assert out_d[:q].tolist() == [45.0, 13.0]  # sqrt(3^2 + 4^2 + 12^2)
    _, gr, gd = PK.grid_pairs(rows, cand, np.ascontiguousarray(pos), cutoff)
    assert gr.tolist() == [1, 2] and gd.tolist() == [45.0, 13.0]


def test_a_run_in_space_records_the_spacing_in_space() -> None:
    """Two drones one above the other: on the ground 0 m apart, 30 m in space, which is what
    the radio and the recorded spacing see."""
    res = _run([[0.0, 0.0, 20.0], [0.0, 0.0, 50.0], [40.0, 0.0, 20.0]], "scenario.dimensions=3", duration=0.1)
    ts = res.timeseries
    rows = np.flatnonzero((ts["link_i"] == 0) & (ts["link_j"] == 1))
    assert rows.size  # 0 heard 1 straight above it: the radio found them within range
    k = rows[0]
    p = ts["positions"][ts["link_sample"][k]]
    assert np.hypot(*(p[1, :2] - p[0, :2])) < 1.0 and ts["spacing"][k] > 25.0
    assert ts["spacing"][k] == np.linalg.norm(p[1] - p[0])


def _thrust(x0: np.ndarray, x1: np.ndarray, body: Body3D, dt: float) -> float:
    """|f| (m/s^2) that took the undamped body from ``x0`` to ``x1`` over ``dt``."""
    a = (x1[3:6] - x0[3:6]) / dt
    return float(np.linalg.norm(a + np.array([0.0, 0.0, body.gravity])))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3), st.floats(10.0, 40.0))
def test_the_3d_body_never_exceeds_its_thrust(u: list[float], fmax: float) -> None:
    body = Body3D(damping=0.0, thrust_max=fmax)
    dt = 1e-3
    x = body.initial(np.array([0.0, 0.0, 40.0]))
    for _ in range(20):
        x1 = body.update(0.0, x, np.array(u), dt)
        assert _thrust(x, x1, body, dt) <= fmax * (1 + 1e-9)
        x = x1


def test_the_3d_body_hovers_and_cuts_the_vertical_channel_last_and_evenly() -> None:
    body = Body3D(thrust_max=30.0)
    g, fmax = body.gravity, body.thrust_max
    x = body.initial(np.array([1.0, 2.0, 40.0]))
    for _ in range(100):  # at rest, commanded to stay: it hovers, exactly
        x = body.update(0.0, x, np.zeros(3), 1e-3)
    assert x.tolist() == [1.0, 2.0, 40.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    assert thrust_3d(x, np.array([0.0, 0.0, 0.001]), body.p)[3] is False
    up, down = thrust_3d(x, np.array([0.0, 0.0, 100.0]), body.p), thrust_3d(x, np.array([0.0, 0.0, -100.0]), body.p)
    assert up[3] and down[3] and up[2] - g == fmax - g == g - down[2]  # a climb and a dive, cut alike
    fx, fy, fz, cut = thrust_3d(x, np.array([100.0, 0.0, 0.0]), body.p)  # a dash: the hover is kept
    assert cut and fz == g and fy == 0.0 and math.isclose(fx, math.sqrt(fmax ** 2 - g ** 2))
    assert body_3d_update(x, np.zeros(3), 1e-3, body.p).shape == (9,)


def test_the_3d_body_is_the_double_integrator_in_the_plane() -> None:
    """Without gravity, unsaturated and at one altitude, the same numbers as ``double``, bit for bit."""
    b3, b2 = Body3D(gravity=0.0, thrust_max=1e6), DoubleIntegrator(accel_max=1e6)
    x3, x2 = b3.initial(np.array([1.0, 2.0, 40.0])), b2.initial(np.array([1.0, 2.0]))
    for k in range(200):
        u = np.array([30.0 * math.sin(0.01 * k), -20.0])
        x3, x2 = b3.update(0.0, x3, np.append(u, 0.0), 1e-3), b2.update(0.0, x2, u, 1e-3)
    assert x3[[0, 1, 3, 4, 6, 7]].tolist() == x2.tolist()
    assert x3[[2, 5, 8]].tolist() == [40.0, 0.0, 0.0]


@pytest.mark.parametrize("table, sets, key", [
    ({"scenario": {"name": "custom", "positions": [[0, 0, 10], [5, 0, 10]]}}, [], "scenario.positions"),
    ({"scenario": {"name": "custom", "positions": [[0, 0], [5, 0]], "dimensions": 3}}, [], "scenario.positions"),
    ({"scenario": {"name": "custom", "positions": [[0, 0, 1], [5, 0]], "dimensions": 3}}, [], "scenario.positions"),
    ({}, ["scenario.dimensions=4"], "scenario.dimensions"),
    ({}, ['agent.dynamics="3d"'], "agent.dynamics"),
    ({"scenario": {"name": "custom", "positions": [[0, 0, 10], [5, 0, 10]], "dimensions": 3}},
     ['agent.dynamics="unicycle"'], "agent.dynamics"),
    ({"scenario": {"name": "custom", "positions": [[0, 0, 10], [5, 0, 10]], "dimensions": 3}},
     ['agent.dynamics="3d"', "agent.3d.thrust_max=5"], "agent.3d.thrust_max"),
    ({"scenario": {"name": "custom", "positions": [[0, 0, 10], [5, 0, 10]], "dimensions": 3}},
     ['radio.mac.kind="csma"'], "radio.mac.kind"),
])
def test_bad_input_in_space_is_one_line_naming_its_key(table: dict[str, Any], sets: list[str], key: str) -> None:
    with pytest.raises(config.ConfigError) as e:
        config.resolve(table, sets)
    msg = str(e.value)
    assert key in msg and "\n" not in msg


def test_a_planar_position_in_a_run_in_space_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text('[scenario]\nname = "custom"\ndimensions = 3\npositions = [[0, 0, 30], [5, 0]]\n')
    assert main(["run", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "scenario.positions" in err[0]
    assert not (tmp_path / "o").exists()


def test_faults_are_refused_in_space() -> None:
    cfg = config.resolve({"scenario": {"name": "custom", "positions": [[0, 0, 10], [5, 0, 10]], "dimensions": 3},
                          "faults": [{"kind": "crash", "agent": 1, "start": 0.1}]}, ["sim.duration=0.2"])
    with pytest.raises(config.ConfigError, match="faults"):
        Simulation(cfg)
