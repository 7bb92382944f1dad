"""The paper's controller wrapped as a policy (experiments/env/paper_policy.py) reproduces
``cosim run`` exactly: the same summary and the same time series, bit for bit, whatever
the step length; and a policy that does act changes the run (so the comparison can fail)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cosim.testing import WALL_KEYS
from tests.env.conftest import SKIP
from tests.radios.experiment_module import load

pytestmark = SKIP

CASES = {
    # the paper's scenario, one control tick per step (the default)
    "paper": (["sim.duration=0.2"], None),
    # J from the packets with loss and a crash, 7 ticks a step (neither the 250-tick chunks
    # of cosim run nor the 10-tick sampling interval divide it)
    "packets_crash": (["sim.duration=0.3", "esc.j_source=packets", "radio.extra_loss=0.1"], 7),
}
CRASH = {"faults": [{"kind": "crash", "agent": 2, "start": 0.1, "restart": 0.2}]}


def cosim_run(tmp: Path, table: dict, sets: list[str], seed: int) -> Path:
    """``cosim run`` of the configuration: its run folder."""
    import tomli_w

    from cosim.cli import main

    cfg = tmp / "cfg.toml"
    cfg.write_text(tomli_w.dumps(table))
    out = tmp / "cosim-run"
    args = ["run", str(cfg), "--quiet", "--no-figures", "--seed", str(seed), "--out", str(out)]
    assert main([*args, *(x for s in sets for x in ("--set", s))]) == 0
    return out


def files(d: Path) -> tuple[str, dict, dict]:
    """A run folder's config.toml, summary.json and timeseries.npz."""
    from cosim.outputs.run_folder import load_timeseries

    return (d / "config.toml").read_text(), json.loads((d / "summary.json").read_text()), \
        load_timeseries(d / "timeseries.npz")


@pytest.mark.parametrize("case", CASES)
def test_paper_policy_is_cosim_run(case: str, tmp_path: Path) -> None:
    from cosim import env
    from cosim.env.rollout import rollout
    from cosim.outputs.run_folder import write_run

    pp = load("experiments/env/paper_policy.py", "paper_policy")
    sets, ticks = CASES[case]
    table = CRASH if "crash" in case else {}
    e = env.parallel_env(table, sets=sets, action=pp.ACTION, ticks_per_step=ticks)
    r = rollout(e, pp.paper_policy, seed=3)
    assert e.sim is not None and r.steps == -(-e.sim.total_ticks // e.ticks_per_step)
    got_cfg, got_summary, got_ts = files(write_run(tmp_path / "env", r.result, figures=False))
    want_cfg, want_summary, want_ts = files(cosim_run(tmp_path, table, sets, seed=3))
    assert got_cfg == want_cfg
    assert sorted(got_ts) == sorted(want_ts)
    for k, v in want_ts.items():
        assert got_ts[k].dtype == v.dtype and got_ts[k].shape == v.shape, k
        assert np.array_equal(got_ts[k], v, equal_nan=True), f"timeseries.{k} differs"
    assert {k for k in got_summary if k not in WALL_KEYS} == {k for k in want_summary if k not in WALL_KEYS}
    for k in want_summary:
        if k not in WALL_KEYS:
            assert got_summary[k] == want_summary[k], f"summary.{k}"
    assert want_summary["links_final"] > 0 and want_summary["complete"]
    if table:
        assert [ev["event"] for ev in got_summary["faults"]["events"]] == ["crash", "restart"]


def test_an_acting_policy_changes_the_run() -> None:
    from cosim import env
    from cosim.env.rollout import rollout

    sets = ["sim.duration=0.2"]
    runs = [rollout(env.parallel_env(sets=sets, action="rhat_bias", ticks_per_step=10),
                    lambda obs, b=b: {a: np.array([b]) for a in obs}, seed=3) for b in (0.0, 5.0)]
    assert not np.array_equal(runs[0].result.timeseries["positions"], runs[1].result.timeseries["positions"])
