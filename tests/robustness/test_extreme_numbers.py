"""Every numeric key of the configuration, one at a time, set through ``--set`` to extreme
floats (subnormals, +-1e308, +-inf, nan, 0, -0.0, tiny negatives, and whatever hypothesis
draws): either bad input (exit 2, one line on stderr naming the key, nothing written) or a
configuration that resolves, passes every check and builds its simulation. Never a
traceback, never exit 1.

The oracle is ``cosim config --set KEY=VALUE`` through the CLI entry point in process
(it resolves and checks everything ``cosim run`` checks before it claims a folder, the
memory budget included, without running), then, when it accepts, the simulation built as
``cosim run`` builds it before claiming its folder (:class:`cosim.sim.kernel.Simulation`).
"""

from __future__ import annotations

import contextlib
import io
import math
import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cosim import config
from cosim.cli import main
from cosim.sim.kernel import Simulation

#: every key whose value is a number (floats and ints; an int key refuses a float by its type)
NUMERIC = sorted(f"{sec}.{key}" for sec, fields in config.SCHEMA.items() for key, f in fields.items()
                 if f.type in (config.NUM, int))

EXTREMES = [5e-324, 2.2250738585072014e-308, 1e-300, 1e-13, 1e308, -1e308, 1.7976931348623157e308, math.inf,
            -math.inf, math.nan, 0.0, -0.0, -5e-324, -1e-300, -1e-9, 1e13, 1e-12, 1e12]
VALUES = st.one_of(st.sampled_from(EXTREMES), st.floats(allow_nan=True, allow_infinity=True))


def _toml(x: float) -> str:
    """``x`` as a TOML float (what ``--set`` reads): ``inf``, ``-inf``, ``nan``, or its repr."""
    if math.isnan(x):
        return "nan"
    return repr(x)


def test_the_keys_are_the_schemas_numbers() -> None:
    assert len(NUMERIC) >= 80 and {"sim.dt", "sim.duration", "radio.beacon_hz", "channel.r_x",
                                   "scenario.spacing", "radio.mac.slot_ms", "estimator.window"} <= set(NUMERIC)


@pytest.fixture(scope="module")
def cwd(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("cwd")


@pytest.mark.parametrize("key", NUMERIC)
@settings(max_examples=30, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(value=VALUES)
def test_an_extreme_number_is_bad_input_or_a_good_configuration(key: str, value: float, cwd: Path) -> None:
    err = io.StringIO()
    setting = f"{key}={_toml(value)}"
    with contextlib.chdir(cwd), contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["config", "--set", setting])
    text = err.getvalue()
    assert "Traceback" not in text, text
    assert not os.listdir(cwd), os.listdir(cwd)
    if code == 2:
        lines = text.splitlines()
        assert len(lines) == 1, text
        assert lines[0].startswith("cosim config: ") and key in lines[0], (setting, lines[0])
        return
    assert code == 0, (setting, text)
    cfg = config.resolve({}, [setting])  # what cosim config accepted, as a run resolves it
    sim = Simulation(cfg)  # what cosim run builds before it claims its folder
    sim.close()


@pytest.mark.filterwarnings("error::RuntimeWarning")  # an overflow in numpy, too
@pytest.mark.parametrize("key", NUMERIC)
def test_every_extreme_number_accepted_runs_its_first_ticks(key: str) -> None:
    """Each of :data:`EXTREMES` that the checks accept for ``key``: its first 40 ticks run
    and give a result, nothing overflows (the radio's powers of ten and two). (Some keys
    accept none of them: a probability, a gain in (0, 1).)"""
    for value in EXTREMES:
        setting = f"{key}={_toml(value)}"
        try:
            cfg = config.resolve({}, [setting] if key.startswith("sim.") else [setting, "sim.duration=0.05"])
        except config.ConfigError:
            continue
        sim = Simulation(cfg)
        try:
            sim.advance(40)
            r = sim.result()
        finally:
            sim.close()
        assert r.timeseries["t"][-1] == pytest.approx(sim.dt * int(sim.env.now)), setting
