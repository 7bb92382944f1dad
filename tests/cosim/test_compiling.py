"""Compiling the kernels (numba), which the first run of a fresh install does: what the
default run compiles, from an empty cache in a process of its own."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from radios import kernels as E

pytestmark = pytest.mark.skipif(not E.HAVE_NUMBA, reason="without numba nothing compiles")


# -- from an empty cache, in a process of its own -----------------------------------------------
RECORD = """
import collections, json, os, sys
from numba.core import event as ev
compiled, inlined = collections.Counter(), collections.Counter()
class Listener(ev.Listener):
    def on_start(self, e):
        if e.kind == "numba:compile":
            compiled[e.data["dispatcher"].py_func.__qualname__] += 1
        elif e.data["name"].startswith("translate_bytecode"):  # a pipeline: a function compiled or inlined
            inlined[e.data["qualname"]] += 1
    def on_end(self, e):
        pass
listener = Listener()
ev.register("numba:compile", listener)
ev.register("numba:run_pass", listener)
from cosim.cli import main
code = main(sys.argv[1:])
with open(os.environ["RECORD"], "w") as f:
    json.dump({"compiled": compiled, "inlined": inlined}, f)
sys.exit(code)
"""


def _cosim_run(tmp: Path, out: str, cache: Path) -> dict[str, Any]:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "RECORD": str(tmp / f"{out}.json")}
    p = subprocess.run([sys.executable, "-c", RECORD, "run", "--set", "sim.duration=0.05", "--no-figures",
                        "--out", str(tmp / out)], env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    return json.loads((tmp / f"{out}.json").read_text())  # type: ignore[no-any-return]


@pytest.fixture(scope="module")
def fresh_install(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """``cosim run`` with a cache of its own, empty."""
    tmp = tmp_path_factory.mktemp("fresh")
    return {"cold": _cosim_run(tmp, "cold", tmp / "numba-cache")}


def test_the_default_run_compiles_no_sort_no_shape_error_and_each_estimator_twice(
        fresh_install: dict[str, Any]) -> None:
    """What costs seconds to compile and the default run does without: NumPy's argsort (a
    counting sort by receiver instead), the shape checks of an array copied by slice (a
    loop instead), copies of every estimator's update inlined at each place a sample is
    taken (two places: a packet, a silence)."""
    rec = fresh_install["cold"]
    heavy = [k for k in rec["compiled"] if "mergesort" in k or "raise_with_shape_context" in k]
    assert heavy == []
    assert rec["inlined"]["_sample"] == 2


def test_a_run_and_a_deployed_process_give_the_medium_one_layout() -> None:
    """Positions as a C-contiguous block: the in-process state's columns are not, a
    process's window is, and numba compiles the medium's kernels once per layout."""
    from cosim import config
    from cosim.deploy import warm
    from cosim.net import _medium_kernel as MK

    warm.warm_up(config.resolve({}, ["sim.duration=0.05"]))  # a run's ticks, then a process's window
    assert {sig[2].layout for sig in MK.deliver.signatures} == {"C"}
