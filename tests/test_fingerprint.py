"""Results are a contract: hashes of the outputs of a set of configurations.

Each case's fingerprint is a SHA-256 over ``summary.json`` without the keys that
measure the machine (:data:`cosim.testing.WALL_KEYS`) and over every array of
``timeseries.npz`` (name, dtype, shape, bytes). The cases cover every J source,
neighbour rule, scenario, delay preset, burst loss, correlated fading (both models), every fault
kind, both MACs (csma with capture and shadowing, tdma), the zenoh transport and a
3-process deployment with a crash.

A change meant to alter results updates ``tests/fingerprints.json`` in a commit of
its own, saying why::

    python3 -m pytest tests/test_fingerprint.py --update-fingerprints            # every case
    python3 -m pytest tests/test_fingerprint.py --update-fingerprints -k paper   # some
"""

from __future__ import annotations

import copy
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cosim import config
from cosim.sim.kernel import Result, Simulation
from cosim.testing import WALL_KEYS

STORE = Path(__file__).with_name("fingerprints.json")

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


def _canonical(obj: Any) -> bytes:
    return json.dumps(obj, sort_keys=True, allow_nan=True, separators=(",", ":")).encode()


def fingerprint(res: Result) -> str:
    """SHA-256 of the summary (machine-dependent keys aside) and of every time-series array."""
    h = hashlib.sha256()
    summary = {k: v for k, v in res.summary.items() if k not in WALL_KEYS}
    h.update(_canonical(summary))
    for name in sorted(res.timeseries):
        a = np.ascontiguousarray(res.timeseries[name])
        h.update(f"{name}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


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


def _stored() -> dict[str, str]:
    data: dict[str, str] = json.loads(STORE.read_text()) if STORE.exists() else {}
    return data


@pytest.mark.parametrize("name", sorted(CASES))
def test_fingerprint(name: str, tmp_path: Path, request: pytest.FixtureRequest) -> None:
    got = fingerprint(run_case(name, tmp_path))
    if request.config.getoption("--update-fingerprints"):
        store = _stored()
        store[name] = got
        STORE.write_text(json.dumps(dict(sorted(store.items())), indent=2) + "\n")
        return
    want = _stored().get(name)
    assert want is not None, f"no stored fingerprint for {name}: run with --update-fingerprints"
    assert got == want, (f"results of {name!r} changed; if that is meant, update the fingerprint in a commit "
                         f"of its own saying why (--update-fingerprints -k {name})")


def test_inproc_and_other_layouts_share_fingerprints() -> None:
    """The zenoh and deployed cases equal their in-process runs: the fingerprint does
    not depend on the transport or the process layout."""
    for name in ("zenoh_transport", "deploy3_crash"):
        table, sets, _ = CASES[name]
        cfg = config.resolve(copy.deepcopy(table), [*sets, 'sim.transport="inproc"'])
        assert fingerprint(Simulation(cfg).run()) == _stored()[name], name
