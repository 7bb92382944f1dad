"""Results are a contract: the outputs of a set of configurations, kept in ``tests/fingerprints.json``.

Each case's :class:`cosim.testing.Fingerprint` holds, exactly, every ``summary.json``
figure the project computes (:data:`cosim.testing.WALL_KEYS`, which measure the machine,
aside) and a SHA-256 of every array of ``timeseries.npz``; the few figures that library
numerics compute (:data:`cosim.sim.metrics.LIBRARY_FIGURES`: eigenvalues, hulls, a
root finder) are compared within :data:`cosim.testing.LIBRARY_RTOL`. The cases cover every
J source, neighbour rule, scenario, delay preset, burst loss, correlated fading (both models),
every fault kind, both MACs (csma with capture and shadowing, tdma), the zenoh transport and
a 3-process deployment with a crash. The store names the library versions it was made
with (``made_with``, also in ``cosim/docs/reproducibility.md``); a failure names the
outputs that changed and the installed libraries that differ from those.

A change meant to alter results updates ``tests/fingerprints.json`` in a commit of
its own, saying why::

    python3 -m pytest tests/test_fingerprint.py --update-fingerprints            # every case
    python3 -m pytest tests/test_fingerprint.py --update-fingerprints -k paper   # some
"""

from __future__ import annotations

import copy
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cosim import config
from cosim.sim.kernel import Result, Simulation
from cosim.sim.metrics import LIBRARY_FIGURES
from cosim.testing import LIBRARY_RTOL, Fingerprint
from tests.versions import differing, library_versions

STORE = Path(__file__).with_name("fingerprints.json")
DOC = Path(__file__).parents[1] / "cosim" / "docs" / "reproducibility.md"

_ALL_FAULTS: list[dict[str, Any]] = [
    {"kind": "blackout", "link": [0, 4], "start": 0.1, "end": 0.3},
    {"kind": "blackout", "agent": 7, "start": 0.2, "end": 0.25},
    {"kind": "partition", "groups": [[0, 1, 2, 3, 4], [5, 6, 7, 8, 9]], "start": 0.3, "end": 0.4},
    {"kind": "burst_loss", "link": [5, 9], "p_gb": 0.1, "p_bg": 0.3, "loss_bad": 0.9, "start": 0.0},
    {"kind": "corrupt", "fraction": 0.05, "start": 0.05, "end": 0.5},
    {"kind": "duplicate", "fraction": 0.05, "agent": 2, "start": 0.0},
    {"kind": "reorder", "fraction": 0.1, "extra_ms": 3.0, "agent": 3, "start": 0.0},
    {"kind": "clock_offset", "agent": 6, "offset_ms": 5.0, "start": 0.1, "end": 0.2},
    {"kind": "spoof", "agent": 8, "as_agent": 9, "position": [200.0, 0.0], "start": 0.15, "end": 0.3},
]

#: name -> (file table, --set overrides, how it runs: inproc, zenoh or deploy3)
CASES: dict[str, tuple[dict[str, Any], list[str], str]] = {
    "paper_model": ({}, ["sim.duration=1.0"], "inproc"),
    "paper_packets": ({}, ["sim.duration=1.0", 'esc.j_source="packets"'], "inproc"),
    "oracle_knn": ({}, ["sim.duration=0.8", 'esc.j_source="oracle"', 'neighbours.rule="knn"'], "inproc"),
    "gabriel_packets_newton": ({}, ["sim.duration=0.8", 'esc.j_source="packets"', 'neighbours.rule="gabriel"',
                                    'esc.variant="newton"'], "inproc"),
    "chain_fixed_regress": ({}, ["sim.duration=0.8", 'scenario.name="chain"', "scenario.n=6",
                                 'esc.j_source="packets"', 'esc.variant="regress"'], "inproc"),
    "grid_range": ({}, ["sim.duration=0.5", 'scenario.name="grid"', "scenario.n=12", "run.seed=3"], "inproc"),
    "custom_beta": ({}, ["sim.duration=0.6", 'scenario.name="custom"',
                         "scenario.positions=[[0.0, 0.0], [60.0, 0.0], [30.0, 50.0], [90.0, 40.0]]",
                         'esc.j_source="packets"', 'estimator.kind="beta"', "control.extrapolate=true"],
                    "inproc"),
    "wirelesshart_window": ({}, ["sim.duration=0.8", 'radio.preset="wirelesshart"', 'esc.j_source="packets"',
                                 'estimator.kind="window"', "radio.beacon_hz=100.0"], "inproc"),
    "wifi_burst": ({}, ["sim.duration=0.8", 'radio.preset="wifi-adhoc"', "radio.burst_p_gb=0.05",
                        'esc.j_source="packets"', 'estimator.kind="raw"'], "inproc"),
    "ideal_normal_jitter": ({}, ["sim.duration=0.5", 'radio.preset="ideal"', 'radio.delay_kind="normal"',
                                 "radio.latency_ms=2.0", "radio.jitter_ms=4.0", "radio.jitter_std_ms=1.0",
                                 "radio.jitter_mean_ms=1.0", "radio.fifo=false"], "inproc"),
    "exponential_extra_loss": ({}, ["sim.duration=0.5", 'radio.delay_kind="exponential"', "radio.jitter_ms=5.0",
                                    "radio.jitter_mean_ms=1.0", "radio.extra_loss=0.2"], "inproc"),
    "correlated_fading": ({}, ["sim.duration=0.8", 'radio.outage="correlated"', 'esc.j_source="packets"',
                               "esc.birth_clamp=true", 'esc.decay_clock="settled"'], "inproc"),
    # the chain per packet, the default of radio.outage = "correlated" until Clarke fading in time replaced it
    "correlated_gauss_markov": ({}, ["sim.duration=0.8", 'radio.outage="correlated"', 'radio.fading_model="gauss-markov"',
                                     'esc.j_source="packets"', "esc.birth_clamp=true", 'esc.decay_clock="settled"'],
                                "inproc"),
    "every_fault": ({"faults": _ALL_FAULTS}, ["sim.duration=0.6", 'esc.j_source="packets"'], "inproc"),
    "crash_restart": ({"faults": [{"kind": "crash", "agent": 4, "start": 0.2, "restart": 0.35}]},
                      ["sim.duration=0.6", 'esc.j_source="packets"'], "inproc"),
    "csma_capture_shadowing": ({}, ["sim.duration=0.3", 'radio.mac.preset="wifi-adhoc"', 'esc.j_source="packets"',
                                    "radio.mac.capture=true", "radio.shadowing.sigma_db=6"], "inproc"),
    "tdma_wirelesshart": ({}, ["sim.duration=0.5", 'radio.mac.preset="wirelesshart"', "radio.beacon_hz=100",
                               'esc.j_source="packets"', "radio.mac.queue_len=2"], "inproc"),
    "zenoh_transport": ({}, ["sim.duration=0.3", 'esc.j_source="packets"', 'sim.transport="zenoh"',
                             "radio.extra_loss=0.1"], "zenoh"),
    "deploy3_crash": ({"faults": [{"kind": "crash", "agent": 9, "start": 0.1, "restart": 0.2}]},
                      ["sim.duration=0.3", 'esc.j_source="packets"', "deploy.timeout_s=30"], "deploy3"),
}


def run_case(name: str, tmp: Path) -> Result:
    table, sets, how = CASES[name]
    cfg = config.resolve(copy.deepcopy(table), sets)
    if how == "deploy3":
        from cosim.deploy.launch import deploy

        return deploy(cfg, 3, log_dir=tmp / name)
    sim = Simulation(cfg)
    try:
        return sim.run()
    finally:
        sim.close()


def _stored() -> dict[str, Any]:
    data: dict[str, Any] = json.loads(STORE.read_text()) if STORE.exists() else {}
    return data


def _store(name: str, fp: Fingerprint) -> None:
    data = _stored()
    cases = dict(data.get("cases", {}))
    cases[name] = fp.to_json()
    out = {"made_with": library_versions(), "cases": dict(sorted(cases.items()))}
    STORE.write_text(json.dumps(out, indent=1, sort_keys=False) + "\n")


def _broken(name: str, got: Fingerprint) -> list[str]:
    """What breaks the contract for case ``name``, and which libraries differ from the store's."""
    data = _stored()
    want = data.get("cases", {}).get(name)
    if want is None:
        return [f"no stored fingerprint for {name}: run with --update-fingerprints"]
    diff = got.differences(Fingerprint.from_json(want))
    if diff:
        libs = differing(data.get("made_with", {}))
        diff.append("libraries that differ from those the fingerprints were made with: "
                    + ("; ".join(libs) if libs else "none (the change is the code's)"))
    return diff


@pytest.mark.parametrize("name", sorted(CASES))
def test_fingerprint(name: str, tmp_path: Path, request: pytest.FixtureRequest) -> None:
    got = Fingerprint.of(run_case(name, tmp_path))
    if request.config.getoption("--update-fingerprints"):
        _store(name, got)
        return
    broken = _broken(name, got)
    assert not broken, (f"results of {name!r} changed; if that is meant, update the fingerprint in a commit "
                        f"of its own saying why (--update-fingerprints -k {name}):\n  " + "\n  ".join(broken))


def test_inproc_and_other_layouts_share_fingerprints() -> None:
    """The zenoh and deployed cases equal their in-process runs: the fingerprint does
    not depend on the transport or the process layout."""
    for name in ("zenoh_transport", "deploy3_crash"):
        table, sets, _ = CASES[name]
        cfg = config.resolve(copy.deepcopy(table), [*sets, 'sim.transport="inproc"'])
        broken = _broken(name, Fingerprint.of(Simulation(cfg).run()))
        assert not broken, f"{name}: " + "; ".join(broken)


@pytest.fixture(scope="module")
def paper() -> Result:
    cfg = config.resolve({}, ["sim.duration=0.3", 'esc.j_source="packets"'])
    return Simulation(cfg).run()


def _nudged(res: Result, summary: dict[str, Any] | None = None,
            array: tuple[str, int] | None = None) -> Result:
    ts = {k: v.copy() for k, v in res.timeseries.items()}
    if array is not None:
        name, k = array
        flat = ts[name].reshape(-1)
        flat[k] = np.nextafter(flat[k], np.inf)
    return Result(res.cfg, {**res.summary, **(summary or {})}, ts)


def test_one_ulp_in_any_model_output_breaks_the_contract(paper: Result) -> None:
    """A model output moved in its last bit fails; a library figure moved by far less than
    its tolerance passes, and by more fails."""
    want = Fingerprint.of(paper)
    assert not Fingerprint.of(paper).differences(want)
    for name in ("positions", "r_hat", "outage_est", "spacing", "t"):
        got = Fingerprint.of(_nudged(paper, array=(name, paper.timeseries[name].size // 2)))
        assert got.differences(want) == [f"timeseries {name}: changed (exact)"], name
    s = paper.summary
    for key in ("outage_estimate_rms", "spacing_median", "settle_s"):
        assert isinstance(s[key], float) and key not in LIBRARY_FIGURES
        got = Fingerprint.of(_nudged(paper, summary={key: math.nextafter(s[key], math.inf)}))
        assert [d.split(":")[0] for d in got.differences(want)] == [f"summary {key}"], key
    packets = {**s["packets"], "delivered": s["packets"]["delivered"] + 1}
    diff = Fingerprint.of(_nudged(paper, summary={"packets": packets})).differences(want)
    assert [d.split(":")[0] for d in diff] == ["summary packets.delivered"]
    l2 = s["lambda2_final"]
    assert l2 > 0.0
    near = Fingerprint.of(_nudged(paper, summary={"lambda2_final": l2 * (1 + 1e-12)}))
    assert not near.differences(want)
    far = Fingerprint.of(_nudged(paper, summary={"lambda2_final": l2 * (1 + 10 * LIBRARY_RTOL)}))
    assert [d.split(":")[0] for d in far.differences(want)] == ["summary lambda2_final"]


def test_the_library_figures_are_summary_figures_and_only_those(paper: Result) -> None:
    """Every name in LIBRARY_FIGURES is a figure a run reports (a renamed figure would
    otherwise slip into the exact part unnoticed), and the exact part keeps the rest."""
    cfg = config.resolve({}, ["sim.duration=0.3", 'esc.j_source="packets"', "radio.shadowing.sigma_db=4"])
    keys = set(Simulation(cfg).run().summary)
    assert set(LIBRARY_FIGURES) <= keys, set(LIBRARY_FIGURES) - keys
    fp = Fingerprint.of(paper)
    assert set(fp.library) == set(LIBRARY_FIGURES) & set(paper.summary)
    assert "packets" in fp.summary and "lambda2_min" not in fp.summary


def test_reproducibility_doc_names_the_versions_of_the_store() -> None:
    """cosim/docs/reproducibility.md lists the library versions fingerprints.json was made with."""
    made_with = _stored()["made_with"]
    rows = dict(re.findall(r"^\| `([^`]+)` \| `([^`]+)` \|", DOC.read_text(), re.M))
    assert rows == made_with, "update the table in cosim/docs/reproducibility.md from tests/fingerprints.json"
