"""Compiling the kernels (numba), which the first run of a fresh install does: what a
first call compiles, the time kept apart from the run's wall time, what ``cosim run``
and a deployment's zygote say while it happens (and that they say nothing when
numba's cache holds everything), and what the default run compiles, from an empty
cache in a process of its own."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
import time
import uuid
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from cosim import config
from cosim.cli import main
from cosim.deploy import zygote as Z
from cosim.sim.kernel import Simulation
from radios import kernels as E

pytestmark = pytest.mark.skipif(not E.HAVE_NUMBA, reason="without numba nothing compiles")

USER = """
import numpy as np
from radios.kernels import jit

@jit
def inner(x):
    return x + 1.0

@jit
def outer(x):
    return inner(x) * 2.0

class Still:
    '''A compiled controller that does not move (compiled at its first call).'''
    jit = True
    def __init__(self):
        self.p = np.zeros(1)
    @staticmethod
    def law(t, own, nbrs, p):
        return p[0], p[0]
"""


@pytest.fixture
def user(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> ModuleType:
    """A fresh module of :data:`USER` (its own file: nothing of it compiled or cached),
    importable here and by the processes this test starts."""
    import importlib

    name = f"user_{uuid.uuid4().hex[:8]}"
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(USER))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    return importlib.import_module(name)


def test_a_first_call_compiles_what_its_source_calls_and_says_so_once(user: ModuleType) -> None:
    assert E.pending(user.outer) == {user.outer, user.inner}
    shown: list[tuple[int, int, str]] = []
    before = E.compile_seconds()
    with E.compiling(lambda *a: shown.append(a)):
        assert user.outer(1.0) == 4.0
    assert shown[0] == (0, 2, "outer") and shown[-1][:2] == (2, 2)
    assert {name for _, _, name in shown} == {"outer", "inner"}
    assert E.compile_seconds() > before
    assert E.pending(user.outer) == set()  # compiled now: a second call compiles nothing, says nothing
    with E.compiling(lambda *a: shown.append(a)):
        user.outer(2.0)
    assert len(shown) == 3


def test_a_kernel_compiled_during_a_run_is_not_the_runs_wall_time(user: ModuleType) -> None:
    sim = Simulation(config.resolve({}, ["sim.duration=0.05", f"agent.controller={user.__name__}:Still"]))
    t0 = time.perf_counter()
    try:
        s = sim.run().summary
    finally:
        sim.close()
    elapsed = time.perf_counter() - t0
    assert sim.compile_s > 0 and s["compile_s"] == sim.compile_s
    assert s["wall_time_s"] == sim.wall_s <= elapsed - sim.compile_s
    assert s["rtf"] == s["sim_time_s"] / s["wall_time_s"]


def test_cosim_run_says_when_it_compiles_and_reports_it_apart(user: ModuleType, tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    sets = ["--set", "sim.duration=0.05", "--set", f"agent.controller={user.__name__}:Still", "--no-figures"]
    assert main(["run", *sets, "--out", str(tmp_path / "a")]) == 0
    first = capsys.readouterr()
    assert "cosim run: compiling the kernels, once" in first.err
    assert re.search(r"cosim run: compiled \d+ kernels? in", first.err)
    assert "kernels loaded or compiled" in first.out
    s = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert s["compile_s"] > 0
    assert main(["run", *sets, "--out", str(tmp_path / "b")]) == 0
    assert "compil" not in capsys.readouterr().err  # compiled: nothing more to say


def test_the_zygote_tells_the_launcher_what_it_compiles(user: ModuleType, tmp_path: Path) -> None:
    cfg = config.resolve({}, ["sim.duration=0.05", f"agent.controller={user.__name__}:Still"])
    shown: list[tuple[int, int, str]] = []
    z = Z.Zygote(b"\0" * 32, cfg, tmp_path / "zygote.log", lambda *a: shown.append(a))
    try:
        z.wait_ready(120.0)
    finally:
        z.close()
    assert "law" in {name for _, _, name in shown} and shown[-1][0] >= 1
    assert z.compile_s > 0


def test_a_compiling_zygote_is_waited_for_past_the_timeout(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each kernel it compiles is progress: the deadline moves (on a loaded machine, all of
    them take longer than the deployment's start-up timeout)."""
    now = [0.0]
    monkeypatch.setattr(Z.time, "monotonic", lambda: now[0])
    z = Z.Zygote.__new__(Z.Zygote)
    z._ready, z._compiled = False, 0

    def pump(timeout: float) -> bool:  # each message 0.9 timeouts after the one before
        now[0] += 9.0
        z._compiled += 1
        z._ready = z._compiled == 5
        return True

    monkeypatch.setattr(z, "pump", pump)
    z.wait_ready(10.0)
    assert now[0] == 45.0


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


def _cosim_run(tmp: Path, out: str, cache: Path) -> tuple[str, dict[str, Any], dict[str, Any]]:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "RECORD": str(tmp / f"{out}.json")}
    p = subprocess.run([sys.executable, "-c", RECORD, "run", "--set", "sim.duration=0.05", "--no-figures",
                        "--out", str(tmp / out)], env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    return (p.stderr, json.loads((tmp / out / "summary.json").read_text()),
            json.loads((tmp / f"{out}.json").read_text()))


@pytest.fixture(scope="module")
def fresh_install(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """``cosim run`` twice with a cache of its own, empty the first time."""
    tmp = tmp_path_factory.mktemp("fresh")
    cold = _cosim_run(tmp, "cold", tmp / "numba-cache")
    warm = _cosim_run(tmp, "warm", tmp / "numba-cache")
    return {"cold": cold, "warm": warm}


def test_the_first_run_says_it_compiles_and_the_next_one_says_nothing(fresh_install: dict[str, Any]) -> None:
    err, s, rec = fresh_install["cold"]
    assert "cosim run: compiling the kernels, once" in err and "cosim run: compiled" in err
    assert s["compile_s"] > 0 and sum(rec["compiled"].values()) > 20
    err, s2, rec = fresh_install["warm"]
    assert "compil" not in err and rec["compiled"] == {}
    assert s2["compile_s"] < s["compile_s"]


def test_the_default_run_compiles_no_sort_no_shape_error_and_each_estimator_twice(
        fresh_install: dict[str, Any]) -> None:
    """What costs seconds to compile and the default run does without: NumPy's argsort (a
    counting sort by receiver instead), the shape checks of an array copied by slice (a
    loop instead), copies of every estimator's update inlined at each place a sample is
    taken (two places: a packet, a silence)."""
    _, _, rec = fresh_install["cold"]
    heavy = [k for k in rec["compiled"] if "mergesort" in k or "raise_with_shape_context" in k]
    assert heavy == []
    assert rec["inlined"]["_sample"] == 2


def test_a_run_and_a_deployed_process_give_the_medium_one_layout() -> None:
    """Positions as a C-contiguous block: the in-process state's columns are not, a
    process's window is, and numba compiles the medium's kernels once per layout."""
    from cosim.deploy import warm
    from cosim.net import _medium_kernel as MK

    warm.warm_up(config.resolve({}, ["sim.duration=0.05"]))  # a run's ticks, then a process's window
    assert {sig[2].layout for sig in MK.deliver.signatures} == {"C"}
