"""Agents made of components: controllers in isolation, user code named in the
configuration (a module or an entry point), the observation contract, and how a bad
name or failing user code ends."""

from __future__ import annotations

import gc
import itertools
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cosim import config
from cosim.config import ConfigError
from cosim.model import components as CP
from cosim.model.controllers import potential_pull
from cosim.model.observe import Nbr, Observation, observe
from cosim.model.tick import Own, Slot
from cosim.sim.kernel import Simulation
from tests.zenoh.zhelpers import assert_identical

USER = """
import math
import numpy as np

SEEN = []

class Half:
    '''Eq. (10) at a fraction of the gain, in plain Python.'''
    def __init__(self, mu=50.0, fraction=0.5):
        self.g = mu * fraction
    def command(self, obs):
        xi, yi = obs.own[0], obs.own[1]
        ux = uy = 0.0
        links = obs.links
        for row in links:
            dx, dy = row[6] - xi, row[7] - yi
            r = max(math.sqrt(dx * dx + dy * dy), 1e-9)
            w = 1.0 - row[13] / r
            ux += w * dx
            uy += w * dy
        g = self.g / (1.0 + links.shape[0])
        return g * ux, g * uy

class HalfJit:
    jit = True
    def __init__(self, mu=50.0, fraction=0.5):
        self.p = np.array([mu * fraction])
    @staticmethod
    def law(t, own, nbrs, p):
        ux = 0.0
        uy = 0.0
        n = 0
        for q in range(nbrs.shape[0]):
            if nbrs[q, 9] == 0.0:
                continue
            n += 1
            dx = nbrs[q, 6] - own[0]
            dy = nbrs[q, 7] - own[1]
            r = max(math.sqrt(dx * dx + dy * dy), 1e-9)
            w = 1.0 - nbrs[q, 13] / r
            ux += w * dx
            uy += w * dy
        g = p[0] / (1.0 + n)
        return g * ux, g * uy

def still(obs):
    return 0.0, 0.0

def spy(obs):
    SEEN.append(obs)
    return 0.0, 0.0

class Boom:
    def command(self, obs):
        if obs.t >= 0.02 and obs.agent == 3:
            raise ZeroDivisionError("my law divided by zero")
        return 0.0, 0.0

class NaN:
    def command(self, obs):
        return float("nan"), 0.0

class NoCommand:
    pass
"""


@pytest.fixture
def user(user_module: Callable[[str], str]) -> str:
    """The name of a fresh module holding :data:`USER`, importable from ``tmp_path``."""
    return user_module(USER)


def _run(sets: list[str], table: dict[str, Any] | None = None) -> Any:
    sim = Simulation(config.resolve(table or {}, ["sim.duration=0.3", *sets]))
    try:
        return sim.run()
    finally:
        sim.close()


# -- controllers in isolation ----------------------------------------------------------
def test_potential_pulls_like_eq10_near_the_command_and_holds_the_link_near_the_range() -> None:
    r_c, delta = 60.0, 100.0
    for r in (59.0, 60.5, 61.0):  # V'(r) = (r - r_c) (1 + O((r - r_c) / (Delta - r_c)))
        assert potential_pull(r, r_c, delta) == pytest.approx(r - r_c, rel=0.05)
    pulls = [potential_pull(r, r_c, delta) for r in (65.0, 70.0, 75.0, 80.0)]
    assert all(b > a for a, b in itertools.pairwise(pulls))  # stiffer as the link stretches
    assert pulls[-1] > 2.5 * (80.0 - r_c)  # well above eq. 10's (r - r_c) on the way to the range
    assert potential_pull(99.99, r_c, delta) == delta and potential_pull(150.0, r_c, delta) == delta  # cut
    assert potential_pull(30.0, r_c, delta) < 0  # repulsive inside the command


def _obs(own: list[float], links: list[tuple[float, float, float]]) -> Observation:
    """A hand-made observation: neighbours at (x, y) with commanded spacing r_c, all links."""
    nb = np.zeros((len(links), len(Nbr)))
    for q, (x, y, rc) in enumerate(links):
        nb[q, [Nbr.SENDER, Nbr.X, Nbr.Y, Nbr.PX, Nbr.PY, Nbr.LINK, Nbr.R_CMD]] = [q + 1, x, y, x, y, 1.0, rc]
    return Observation(t=0.0, agent=0, own=np.array(own), state=np.array(own[:2]), nbrs=nb)


def test_paper_and_potential_on_a_hand_made_observation() -> None:
    from cosim.model.control import ControlParams, velocity
    from cosim.model.controllers import Paper, Potential

    links = [(30.0, 40.0, 60.0), (-80.0, 0.0, 70.0), (0.0, -65.0, 65.0)]
    obs = _obs([0.0, 0.0, 0.0, 0.0], links)
    want = velocity(np.zeros(2), np.array([[x, y] for x, y, _ in links]), np.array([rc for *_, rc in links]),
                    ControlParams(mu=50.0))
    assert Paper(mu=50.0).command(obs) == pytest.approx(tuple(want), rel=1e-12)
    one = _obs([0.0, 0.0, 0.0, 0.0], [(90.0, 0.0, 60.0)])  # one link, stretched to 90 m of a 100 m range
    ux, uy = Potential(mu=50.0, range=100.0).command(one)
    assert uy == 0.0 and ux == pytest.approx(50.0 / 2 * potential_pull(90.0, 60.0, 100.0))
    assert ux > Paper(mu=50.0).command(one)[0] > 0  # both attract; the potential harder near the range
    assert Potential(mu=50.0, range=100.0).command(_obs([0.0, 0.0, 0.0, 0.0], [])) == (0.0, 0.0)


def test_the_registry_lists_every_built_in_component() -> None:
    assert CP.BUILTIN["agent.dynamics"] == ("single", "double", "unicycle", "3d")
    assert CP.BUILTIN["agent.controller"] == ("paper", "potential")
    assert "classic" in CP.BUILTIN["esc.variant"] and "gabriel" in CP.BUILTIN["neighbours.rule"]
    assert "snr" in CP.BUILTIN["estimator.kind"]


# -- user code -----------------------------------------------------------------------
@pytest.mark.parametrize("sets", [[], ['esc.j_source="packets"', 'neighbours.rule="gabriel"',
                                       "control.extrapolate=true"]])
def test_eq10_written_in_python_against_the_observation_equals_the_compiled_one(sets: list[str]) -> None:
    """The observation holds exactly what eq. 10 uses: the same law in plain Python
    gives the same run, bit for bit."""
    assert_identical(_run(sets), _run([*sets, 'agent.controller="cosim.model.controllers:Paper"']))


def test_a_user_controller_from_a_module_runs_and_its_compiled_twin_equals_it(user: str) -> None:
    half = _run([f'agent.controller="{user}:Half"', "agent.controller_params={fraction=0.5}"])
    twin = _run([f'agent.controller="{user}:HalfJit"', "agent.controller_params={fraction=0.5}"])
    assert half.summary["complete"]
    assert_identical(half, twin)
    paper = _run([])
    assert not np.array_equal(half.timeseries["positions"], paper.timeseries["positions"])
    still = _run([f'agent.controller="{user}:still"'])  # a function; nobody moves
    p = still.timeseries["positions"]
    assert np.array_equal(p[0], p[-1])


def test_a_user_controller_registered_as_an_entry_point(user: str, tmp_path: Path) -> None:
    dist = tmp_path / "mycomponents-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: mycomponents\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(f"[cosim.components]\nhalf-law = {user}:Half\n")
    assert_identical(_run(['agent.controller="half-law"']), _run([f'agent.controller="{user}:Half"']))


@pytest.mark.parametrize(("sets", "says"), [
    (['agent.controller="no_such_module_x:Law"'], "agent.controller = 'no_such_module_x:Law': cannot import"),
    (['agent.controller="{user}:Missing"'], "has no attribute 'Missing'"),
    (['agent.controller="{user}:NoCommand"'], "agent.controller = '{user}:NoCommand' is not a controller"),
    (['agent.dynamics="{user}:Half"'], "agent.dynamics = '{user}:Half' is not a dynamics: it has no method initial"),
    (['agent.controller="{user}:Half"', "agent.controller_params={gain=2.0}"], "unexpected keyword argument 'gain'"),
    (['agent.controller="{user}:still"', "agent.controller_params={gain=2.0}"], "is a function"),
    (["agent.controller_params={gain=2.0}"], "agent.controller_params"),
    (['agent.dynamics="warp"'], "agent.dynamics must be one of ['3d', 'double', 'single', 'unicycle']"),
    (['agent.controller="a b"'], "agent.controller must be one of"),
    (["agent.unicycle.turn_max=0"], "agent.unicycle.turn_max must be > 0"),
    (["agent.double.accel_max=-1"], "agent.double.accel_max must be > 0"),
])
def test_a_bad_component_is_a_config_error_naming_the_key(user: str, sets: list[str], says: str) -> None:
    with pytest.raises(ConfigError, match=None) as e:
        config.resolve({}, [s.replace("{user}", user) for s in sets])
    assert says.replace("{user}", user) in str(e.value)


def test_failing_user_code_stops_the_run_naming_the_component_and_the_agent(user: str) -> None:
    res = _run([f'agent.controller="{user}:Boom"'])
    assert res.summary["complete"] is False
    assert res.summary["error"] == (f"agent.controller '{user}:Boom' of agent 3 failed at t = 0.02 s: "
                                    "ZeroDivisionError: my law divided by zero")
    assert res.summary["sim_time_s"] == pytest.approx(0.02) and res.timeseries["t"][-1] == pytest.approx(0.02)
    bad = _run([f'agent.controller="{user}:NaN"'])
    assert bad.summary["complete"] is False and "returned (nan, 0.0) at t = 0 s: not finite" in bad.summary["error"]


# -- the observation contract --------------------------------------------------------
def _reachable(obj: Any, depth: int = 3) -> list[Any]:
    out, todo = [obj], [obj]
    for _ in range(depth):
        todo = [r for o in todo for r in gc.get_referents(o) if not isinstance(r, type)]
        out += todo
    return out


def test_an_observation_holds_no_true_position_of_another_agent() -> None:
    """True positions that beacons carry for the emulation (Slot.TX, TY) are set apart
    from the reported ones; nothing the observation holds or refers to has them."""
    sim = Simulation(config.resolve({}, ["sim.duration=0.01"]))
    sim.run()
    a = sim.agents[0]
    ns = int(a.G[Own.SLOTS])
    assert ns > 0
    a.S[:ns, Slot.TX] = 123456.75
    a.S[:ns, Slot.TY] = -654321.25
    obs = observe(a.id, a.G, a.S, a.O, a._pa, a._ep, 0.01, (1.0, 2.0, 0.0, 0.0), np.array([1.0, 2.0]))
    for o in _reachable(obs):
        if isinstance(o, np.ndarray):
            assert not np.isin([123456.75, -654321.25], o).any()
            assert not o.flags.writeable and not np.shares_memory(o, a.S)
        assert o is not a and o is not sim and not isinstance(o, type(sim.medium))
    assert {f for f in Observation.__slots__} == {"t", "agent", "own", "state", "nbrs"}  # type: ignore[attr-defined]
    with pytest.raises(AttributeError):
        obs.t = 5.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        obs.nbrs[0, Nbr.X] = 0.0
    np.testing.assert_array_equal(obs.nbrs[:, Nbr.X], a.S[:ns, Slot.X][a.S[:ns, Slot.CANDIDATE] > 0])


def test_a_controller_sees_a_spoofed_position_as_reported_never_the_true_one(user: str) -> None:
    """Agent 8 reports (200, 0) while it is elsewhere: its neighbours' observations have
    what it reported, and no coordinate of where it truly was."""
    import importlib

    spy = importlib.import_module(user).SEEN
    spoof = {"faults": [{"kind": "spoof", "agent": 8, "position": [200.0, 0.0], "start": 0.0}]}
    res = _run([f'agent.controller="{user}:spy"', "sim.duration=0.02"], spoof)
    true8 = {float(c) for c in res.timeseries["positions"][:, 8, :].ravel()}  # it never moves: one point
    assert len(true8) == 2
    rows = [o.nbrs[o.nbrs[:, Nbr.SENDER] == 8] for o in spy if o.agent != 8]
    rows = [r for r in rows if r.shape[0]]
    assert rows, "nobody heard agent 8"
    for r in rows:
        assert (r[:, Nbr.X] == 200.0).all() and (r[:, Nbr.Y] == 0.0).all()
        assert not np.isin(list(true8), r).any()
