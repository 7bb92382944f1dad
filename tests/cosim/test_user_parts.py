"""User seekers and estimators (``esc.variant`` / ``estimator.kind`` = "module:attr"):
the built-in ones rewritten as user code equal them bit for bit, a bad name is a
configuration error naming the key, and failing user code a ComponentError."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cosim import config
from cosim.cli import main
from cosim.config import ConfigError, build, tuning
from cosim.sim.kernel import Simulation
from tests.cosim import user_parts
from tests.zenoh.zhelpers import assert_identical

MOD = "tests.cosim.user_parts"


def _resolve(sets: list[str], table: dict[str, Any] | None = None) -> Any:
    return config.resolve(table or {}, ["sim.duration=0.3", *sets])


def _run(sets: list[str], table: dict[str, Any] | None = None) -> Any:
    sim = Simulation(_resolve(sets, table))
    try:
        return sim.run()
    finally:
        sim.close()


@pytest.mark.parametrize("attr", ["classic", "Classic", "CompiledClassic"])
def test_the_classic_seeker_as_user_code_equals_the_built_in_one(attr: str) -> None:
    sets = ['esc.j_source="packets"']
    builtin = _run(sets)
    user_parts._CLASSIC[:] = build.agent(_resolve(sets)).esc.array()  # the run's esc.* (tuned)
    user = _run([*sets, f'esc.variant="{MOD}:{attr}"'])
    assert user.summary["complete"] and user.summary["links_born"] > 0
    assert_identical(builtin, user)


_FRESH = """
import sys
from cosim import config
from cosim.config import build
from cosim.sim.kernel import Simulation
from tests.cosim import user_parts
sets = ["sim.duration=0.1", 'esc.j_source="packets"']
p = build.agent(config.resolve({}, sets)).esc.array()
user_parts._CLASSIC[:] = p * float(sys.argv[1])  # the step's global, set before it is compiled
r = [Simulation(config.resolve({}, [*sets, f'esc.variant="tests.cosim.user_parts:{a}"'])).run() for a in sys.argv[2:]]
print(repr([x.timeseries["r_hat"].tolist() for x in r]))
"""


def _fresh(scale: float, *attrs: str) -> list[list[float]]:
    """The r_hat series of runs of the seekers ``attrs`` in a fresh process, their step's
    parameters the run's scaled by ``scale``."""
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, "-c", _FRESH, str(scale), *attrs], capture_output=True, text=True,
                         check=True, timeout=600, cwd=root, env={**os.environ, "PYTHONPATH": str(root)})
    return ast.literal_eval(out.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def test_a_compiled_seeker_reads_its_process_globals_not_another_process_compiled_ones() -> None:
    """A ``jit = True`` step is compiled in each process with the globals it has there (not
    loaded from numba's disk cache, which would hold another process's)."""
    _fresh(0.5, "CompiledClassic")  # another process compiles it with other globals
    compiled, plain = _fresh(1.0, "CompiledClassic", "Classic")
    assert compiled == plain


@pytest.mark.parametrize("attr", ["Counting", "CompiledCounting"])
def test_a_counting_estimator_as_user_code_equals_the_built_in_one(attr: str) -> None:
    sets = ['esc.j_source="packets"', 'esc.tuning="paper"']  # tuning "auto" would follow the window's lag
    table = {"estimator": {"kind": "window", "window": 1000}}  # longer than the run: every sample counts
    builtin = _run(sets, table)
    user = _run(sets, {"estimator": {"kind": f"{MOD}:{attr}"}})
    assert user.summary["complete"]
    assert_identical(builtin, user)


def test_a_compiled_seeker_is_stepped_from_compiled_code_and_user_seekers_stay_in_the_team() -> None:
    for attr, compiled in (("CompiledClassic", True), ("Classic", False)):
        sim = Simulation(_resolve([f'esc.variant="{MOD}:{attr}"']))
        try:
            assert all((a._seek_loop is not None) == compiled for a in sim.agents)
            assert sim.team.size == len(sim.agents)  # the team engine runs them
        finally:
            sim.close()
    sim = Simulation(_resolve([f'estimator.kind="{MOD}:Counting"']))
    try:
        assert sim.team.size == 0  # a user estimator runs between the tick's steps: in the agents' own processes
    finally:
        sim.close()


def test_the_team_steps_all_its_members_user_seekers_in_one_call_per_tick(monkeypatch: pytest.MonkeyPatch) -> None:
    """One call into user code per tick for every member's links (not one per agent)."""
    sim = Simulation(_resolve([f'esc.variant="{MOD}:Classic"']))
    calls: list[str] = []
    call = sim.user.call

    def counted(key: str, *rest: Any) -> Any:
        calls.append(key)
        return call(key, *rest)

    monkeypatch.setattr(sim.user, "call", counted)
    try:
        res = sim.run()
    finally:
        sim.close()
    assert res.summary["complete"] and sim.team.size == len(sim.agents) == 10
    assert 0 < calls.count("esc.variant") <= sim.total_ticks


def test_a_seeker_failing_in_a_batch_names_its_own_agent() -> None:
    cfg = _resolve([f'esc.variant="{MOD}:FailsInAgent3"'])  # builds one to check it
    user_parts.FailsInAgent3.made = 0
    sim = Simulation(cfg)
    try:
        res = sim.run()
    finally:
        sim.close()
    assert res.summary["complete"] is False
    assert f"esc.variant '{MOD}:FailsInAgent3' of agent 3 failed at t = 0.051 s: ZeroDivisionError" \
        in res.summary["error"]


def test_a_user_seeker_registered_as_an_entry_point(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    dist = tmp_path / "myseekers-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: myseekers\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(f"[cosim.components]\nmy-classic = {MOD}:Classic\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert_identical(_run(['esc.variant="my-classic"']), _run([f'esc.variant="{MOD}:Classic"']))


def test_user_parts_change_the_run() -> None:
    """The equalities above are not vacuous: the user code's output is what the run uses."""
    sets = ['esc.j_source="packets"']
    a = _run([*sets, f'esc.variant="{MOD}:classic"'])
    b = _run([*sets, 'esc.variant="regress"'])
    assert (a.timeseries["positions"] != b.timeseries["positions"]).any()


def test_a_user_estimators_declared_lag_is_what_the_tuning_and_the_lag_match_use() -> None:
    sets = ['esc.j_source="packets"', f'estimator.kind="{MOD}:Lagging"']
    none, lagged = _resolve(sets), _resolve([*sets, "estimator.params={lag=0.5}"])
    assert build.agent(none).j_lag == 0.0 and build.agent(lagged).j_lag == 0.5  # esc.lag_match
    assert none["esc"]["omega0"] == tuning.OMEGA_MAX
    assert lagged["esc"]["omega0"] == tuning.ATTENUATION / 0.5  # the dither below the estimator's corner


@pytest.mark.parametrize(("sets", "says"), [
    (['esc.variant="no_such_module_y:Seek"'], "esc.variant = 'no_such_module_y:Seek': cannot import"),
    ([f'esc.variant="{MOD}:Missing"'], "has no attribute 'Missing'"),
    ([f'esc.variant="{MOD}:Counting"'], f"esc.variant = '{MOD}:Counting' is not a seeker: it has no method step"),
    (['esc.variant="a b"'], "esc.variant must be one of"),
    ([f'estimator.kind="{MOD}:NoValue"'], f"estimator.kind = '{MOD}:NoValue' is not an outage estimator: it has no method value"),
    (['estimator.kind="warp"'], "estimator.kind must be one of ['beta', 'ewma', 'ewma_time', 'raw', 'snr', 'window']"),
    ([f'esc.variant="{MOD}:Classic"', "esc.params={gain=2.0}"],
     f"esc.variant = '{MOD}:Classic': building it with esc.params = {{'gain': 2.0}} raised TypeError"),
    ([f'esc.variant="{MOD}:classic"', "esc.params={gain=2.0}"], "is a function: it takes no parameters, got esc.params"),
    ([f'esc.variant="{MOD}:CompiledClassic"', "esc.params={gain=2.0}"], "sets jit = True, whose static step takes no"),
    (["esc.params={gain=2.0}"], "esc.params = {'gain': 2.0} is for user code; esc.variant = 'classic' is built in"),
    (["esc.params={1=2.0}"], "esc.params"),
    ([f'estimator.kind="{MOD}:Lagging"', "estimator.params={lag=1, q=2}"], "estimator.params = {'lag': 1, 'q': 2}"),
    ([f'estimator.kind="{MOD}:Lagging"', "estimator.params={lag=-1.0}"],
     f"estimator.kind = '{MOD}:Lagging': its lag = -1.0 must be a finite number of seconds >= 0"),
    (['esc.j_source="packets"', f'estimator.kind="{MOD}:Lagging"', 'estimator.params={lag="a"}'], "its lag = 'a'"),
    ([f'estimator.kind="{MOD}:CompiledWidthless"'], "sets jit = True but has no int attribute width >= 1"),
    (["estimator.params={q=2.0}"], "estimator.params = {'q': 2.0} is for user code; estimator.kind = 'ewma' is"),
])
def test_a_bad_seeker_or_estimator_is_a_config_error_naming_the_key(sets: list[str], says: str) -> None:
    with pytest.raises(ConfigError) as e:
        config.resolve({}, sets)
    assert says in str(e.value)


@pytest.mark.parametrize("bad", [f'esc.variant="{MOD}:Classic"', f'estimator.kind="{MOD}:Lagging"'])
def test_cosim_run_refuses_a_parameter_the_user_part_does_not_take_in_one_line_exit_2(
        bad: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    table = "esc.params" if bad.startswith("esc") else "estimator.params"
    out = tmp_path / "never"
    assert main(["run", "--set", bad, "--set", f"{table}={{gain=2.0}}", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{table} = {{'gain': 2.0}}" in err and "gain" in err
    assert not out.exists()


@pytest.mark.parametrize(("sets", "says"), [
    ([f'esc.variant="{MOD}:raises"'], f"esc.variant '{MOD}:raises' of agent 0 failed at t = 0.051 s: "
                                     "ZeroDivisionError: boom"),
    ([f'esc.variant="{MOD}:short"'], "expected the link's state, 10 finite real numbers"),
    ([f'esc.variant="{MOD}:CompiledShort"'], "ValueError: a seeker's step returned a state of the wrong length"),
    ([f'estimator.kind="{MOD}:Unsure"', 'esc.j_source="packets"'], "expected an outage probability in [0, 1]"),
    ([f'estimator.kind="{MOD}:CompiledUnsure"', 'esc.j_source="packets"'],
     f"estimator.kind '{MOD}:CompiledUnsure' of agent 0 returned 1.5 at t = 0"),
])
def test_failing_user_seekers_and_estimators_stop_the_run_naming_them(sets: list[str], says: str) -> None:
    res = _run(sets)
    assert res.summary["complete"] is False
    assert says in res.summary["error"]


# -- the tutorial of cosim/docs/agents.md ----------------------------------------------
TUTORIAL = Path(__file__).resolve().parents[2] / "experiments" / "agents"
DOC = Path(__file__).resolve().parents[2] / "cosim" / "docs" / "agents.md"


@pytest.fixture
def tutorial(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(TUTORIAL))


@pytest.mark.parametrize("name", ["newton_seeker.py", "kalman_outage.py"])
def test_the_tutorials_code_is_the_docs_and_about_30_lines(name: str) -> None:
    code = (TUTORIAL / name).read_text()
    assert code in re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert 25 <= len(code.strip().splitlines()) <= 35


def test_the_tutorials_newton_seeker_equals_the_built_in_newton(tutorial: None) -> None:
    """The tutorial's seeker is the built-in ``newton`` (with its defaults) in plain Python."""
    builtin = _run(['esc.variant="newton"'])
    user = _run(['esc.variant="newton_seeker:Newton"'])
    assert user.summary["complete"] and user.summary["links_born"] > 0
    assert_identical(builtin, user)
    classic = _run([])
    assert not np.array_equal(classic.timeseries["r_hat"], user.timeseries["r_hat"])


def test_the_tutorials_newton_seeker_takes_its_parameters_from_esc_params(tutorial: None) -> None:
    user = _run(['esc.variant="newton_seeker:Newton"', "esc.params={k=3.0}"])
    assert_identical(_run(['esc.variant="newton"', "esc.k_newton=3.0"]), user)
    assert not np.array_equal(user.timeseries["r_hat"], _run(['esc.variant="newton"']).timeseries["r_hat"])


def test_the_tutorials_kalman_estimator_tracks_the_outage_better_than_one_beacon(tutorial: None) -> None:
    sets = ['esc.j_source="packets"', "sim.duration=1.0"]
    kalman = _run([*sets, 'estimator.kind="kalman_outage:Kalman"'])
    raw = _run([*sets, 'estimator.kind="raw"'])
    assert kalman.summary["complete"]
    assert 0.0 < kalman.summary["outage_estimate_rms"] < 0.5 * raw.summary["outage_estimate_rms"]
    cfg = _resolve([*sets, 'estimator.kind="kalman_outage:Kalman"', "estimator.params={q=0.5, lag=0.02}"])
    assert build.agent(cfg).j_lag == 0.02  # its lag as it declares it, from its parameters
