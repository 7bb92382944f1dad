"""The public API of ``import cosim``: five names, loaded on first use."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import cosim


def test_import_cosim_loads_nothing_heavy() -> None:
    code = ("import sys, cosim; heavy = [m for m in ('simpy', 'numba', 'zenoh', 'matplotlib', 'cosim.sim.kernel') "
            "if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_the_names_are_those_of_their_modules() -> None:
    import importlib

    errors, resolve = (importlib.import_module(f"cosim.config.{m}") for m in ("errors", "resolve"))
    kernel = importlib.import_module("cosim.sim.kernel")

    assert cosim.Simulation is kernel.Simulation and cosim.Result is kernel.Result
    assert cosim.load is resolve.load and cosim.resolve is resolve.resolve
    assert cosim.ConfigError is errors.ConfigError
    assert set(cosim.__all__) <= set(dir(cosim))


def test_an_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="telepathy"):
        cosim.telepathy  # noqa: B018


def test_a_run_through_the_api_is_the_run_of_the_command(tmp_path) -> None:  # type: ignore[no-untyped-def]
    sets = ["sim.duration=0.3", "channel.r_min=50"]
    res = cosim.Simulation(cosim.resolve({}, sets, seed=4)).run()
    assert isinstance(res, cosim.Result) and res.summary["seed"] == 4
    out = tmp_path / "run"
    args = [sys.executable, "-m", "cosim", "run", "--quiet", "--no-figures", "--seed", "4", "--out", str(out)]
    subprocess.run(args + [a for s in sets for a in ("--set", s)], check=True, capture_output=True)
    with np.load(out / "timeseries.npz") as ts:
        assert np.array_equal(ts["positions"], res.timeseries["positions"])


def test_bad_input_names_the_key() -> None:
    with pytest.raises(cosim.ConfigError, match=r"sim\.dt"):
        cosim.resolve({}, ["sim.dt=-1"])
