"""User code that raises what is not an Exception, or returns what is not a number: an
error of the component (summary.error naming it, the agent and the time; ``cosim run``
exits 1 with what was done written, complete: false), never a silent exit."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cosim import config
from cosim.cli import main
from cosim.model.components import ComponentError
from cosim.sim.kernel import Simulation

USER = """
import numpy as np

class Raises:
    def __init__(self, what="SystemExit", arg=0):
        self.exc = {"SystemExit": SystemExit, "GeneratorExit": GeneratorExit,
                    "KeyboardInterrupt": KeyboardInterrupt, "BaseException": BaseException}[what]
        self.arg = arg
    def command(self, obs):
        if obs.t >= 0.02 and obs.agent == 3:
            raise self.exc(self.arg)
        return 0.0, 0.0

class Returns:
    def __init__(self, what="strings"):
        self.value = {"strings": ("1.0", "2.0"), "bools": (True, False), "complex": (1 + 2j, 0.0),
                      "three": (0.0, 0.0, 0.0), "one": (0.0,), "none": None, "array-of-strings": np.array(["1", "2"]),
                      "inf": (float("inf"), 0.0)}[what]
    def command(self, obs):
        return self.value

def fine(obs):
    return np.float32(0.5), np.int64(0)

class BadBody:
    '''A dynamics whose output() is strings.'''
    def initial(self, x0):
        return np.asarray(x0, dtype=float)
    def update(self, t, x, u, dt):
        return x
    def output(self, x):
        return ("0", "0", "0", "0")
"""


@pytest.fixture
def user(user_module: Callable[[str], str]) -> str:
    return user_module(USER)


def _run(sets: list[str], table: dict[str, Any] | None = None) -> Any:
    sim = Simulation(config.resolve(table or {}, ["sim.duration=0.1", *sets]))
    try:
        return sim.run()
    finally:
        sim.close()


@pytest.mark.parametrize("what, arg", [("SystemExit", 0), ("SystemExit", 3), ("GeneratorExit", "bye"),
                                       ("BaseException", "base")])
def test_a_base_exception_out_of_user_code_is_the_components_error(user: str, what: str, arg: Any) -> None:
    res = _run([f'agent.controller="{user}:Raises"'],
               {"agent": {"controller_params": {"what": what, "arg": arg}}})
    s = res.summary
    assert s["complete"] is False
    assert s["error"] == f"agent.controller '{user}:Raises' of agent 3 failed at t = 0.02 s: {what}: {arg}"
    assert s["sim_time_s"] == pytest.approx(0.02)


@pytest.mark.parametrize("what, arg", [("SystemExit", 0), ("SystemExit", 3), ("GeneratorExit", "bye"),
                                       ("KeyboardInterrupt", "mine")])
def test_cosim_run_exits_1_on_a_base_exception_with_the_outputs_written(user: str, what: str, arg: Any,
                                                                        tmp_path: Path,
                                                                        capsys: pytest.CaptureFixture[str]) -> None:
    """Under ``cosim run`` (its own SIGINT handler) a KeyboardInterrupt that user code raises
    is its own error too, told apart from Ctrl-C."""
    f = tmp_path / "c.toml"
    value = f"{arg}" if isinstance(arg, int) else f'"{arg}"'
    f.write_text(f'[agent]\ncontroller = "{user}:Raises"\ncontroller_params = {{what = "{what}", arg = {value}}}\n')
    out = tmp_path / "X"
    assert main(["run", str(f), "--set", "sim.duration=0.1", "--quiet", "--no-figures", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.strip() == f"cosim run: agent.controller '{user}:Raises' of agent 3 failed at t = 0.02 s: {what}: {arg}"
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and s["error"] in err and s["sim_time_s"] == pytest.approx(0.02)
    assert (out / "timeseries.npz").exists() and (out / "digest.json").exists()


@pytest.mark.parametrize("what, says", [
    ("strings", "('1.0', '2.0')"), ("bools", "(True, False)"), ("complex", "((1+2j), 0.0)"),
    ("three", "(0.0, 0.0, 0.0)"), ("one", "(0.0,)"), ("none", "None"), ("array-of-strings", "array(['1', '2']"),
])
def test_a_command_that_is_not_two_real_numbers_is_the_components_error(user: str, what: str, says: str) -> None:
    res = _run([f'agent.controller="{user}:Returns"'], {"agent": {"controller_params": {"what": what}}})
    s = res.summary
    assert s["complete"] is False
    assert s["error"].startswith(f"agent.controller '{user}:Returns' of agent 0 returned {says}"), s["error"]
    assert s["error"].endswith("at t = 0 s: expected two real numbers (ux, uy), m/s"), s["error"]


def test_a_command_not_finite_and_numpy_numbers(user: str) -> None:
    bad = _run([f'agent.controller="{user}:Returns"'], {"agent": {"controller_params": {"what": "inf"}}})
    assert bad.summary["error"].endswith("returned (inf, 0.0) at t = 0 s: not finite")
    ok = _run([f'agent.controller="{user}:fine"'])  # numpy's numbers are real numbers
    assert ok.summary["complete"] is True and "error" not in ok.summary
    assert np.isfinite(ok.timeseries["positions"]).all()


def test_a_dynamics_output_that_is_not_numbers_is_the_components_error(user: str, tmp_path: Path,
                                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """Its first output() is read when the agents are built: ``cosim run`` exits 1 with
    one line and leaves no folder."""
    want = f"agent.dynamics '{user}:BadBody' of agent 0: output() at t = 0 s gave ('0', '0', '0', '0'): " \
           f"expected four real numbers (px, py, vx, vy)"
    with pytest.raises(ComponentError, match=None) as e:
        _run([f'agent.dynamics="{user}:BadBody"'])
    assert str(e.value) == want
    out = tmp_path / "X"
    assert main(["run", "--set", f'agent.dynamics="{user}:BadBody"', "--quiet", "--out", str(out)]) == 1
    assert capsys.readouterr().err.strip() == f"cosim run: {want}"
    assert not out.exists()
