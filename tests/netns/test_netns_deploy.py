"""A deployment across four network stacks: three machines (Linux network namespaces, each
with its own zenoh router and two agent processes) and the coordinator in a fourth, joined
by veth pairs and a bridge, with and without a bandwidth limit on every link; each run is
bit-identical to ``cosim run`` of the same configuration and seed.

Needs root, ``ip netns``, veth pairs and bridges (and tbf for the limited run): skipped
with the reason where they cannot be made. The namespaces are named per test session and
deleted (what runs in them killed) however the tests end; every process is started
through the command line (``ip netns exec NS python -m cosim ...``)."""

from __future__ import annotations

import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.netns.modules import netns_deploy as N

SETS = ["sim.duration=0.5"]  # the paper's ten agents over 500 windows of 1 ms
SEED = 3
RATE = "2mbit"  # a window's three aggregates (about 3.6 kB) take about 15 ms to leave the coordinator


def _interrupted(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


@pytest.fixture(scope="module")
def topo() -> Iterator[Any]:
    """The namespaces, for the module's tests; deleted at its end, also when the tests
    fail or the test run is interrupted (SIGTERM too: it becomes a KeyboardInterrupt
    meanwhile, so that the clean-up in ``finally`` blocks runs)."""
    why = N.unavailable()
    if why is not None:
        pytest.skip(why)
    before = signal.signal(signal.SIGTERM, _interrupted)
    try:
        with N.namespaces(machines=3) as t:
            yield t
    finally:
        signal.signal(signal.SIGTERM, before)
    assert not any(line.startswith(f"{t.prefix}-") for line in _netns_list()), "namespaces left behind"


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory, topo: Any) -> Path:
    """The in-process run (it also fills numba's cache before six processes need it)."""
    return N.run_inproc(tmp_path_factory.mktemp("inproc") / "out", sets=SETS, seed=SEED)


def _netns_list() -> list[str]:
    import subprocess

    return subprocess.run(["ip", "netns", "list"], capture_output=True, text=True, check=True).stdout.splitlines()


def _deploy(topo: Any, work: Path, reference: Path) -> Any:
    dep = N.run_deployment(topo, work, sets=SETS, seed=SEED, per_machine=2, timeout_s=240)
    assert dep.code == 0, dep.log_tail()
    assert set(dep.agent_codes.values()) == {0}, (dep.agent_codes, dep.log_tail())
    s = dep.summary
    assert s["complete"] is True and s["sim_time_s"] == 0.5
    d = s["deploy"]
    assert d["processes"] == 6 and d["lost_agents"] == [] and d["windows"] == 500
    assert d["assignment"] == {"0": [0, 1], "2": [2, 3], "4": [4, 5], "6": [6, 7], "8": [8], "9": [9]}
    assert N.differences(reference, dep.out) is None
    # the windows crossed the coordinator's link: each of them an aggregate of the
    # ten agents' beacons (more than 1000 bytes) to each of the three machines
    assert dep.link.tx_bytes > 500 * 3 * 1000, dep.link
    print(f"\n3 namespaces x 2 agent processes{', ' + RATE if dep.link.overlimits else ''}: "
          f"wall {s['wall_time_s']:.2f} s, RTF {s['rtf']:.3f} ({dep.elapsed_s:.1f} s with start-up), {dep.link}")
    return dep


def test_six_agent_processes_on_three_machines_are_identical_to_one_process(
        topo: Any, reference: Path, tmp_path: Path) -> None:
    dep = _deploy(topo, tmp_path, reference)
    assert dep.link.qdisc_bytes == 0  # no limit on the links


def test_a_bandwidth_limit_slows_the_links_and_changes_nothing(topo: Any, reference: Path, tmp_path: Path) -> None:
    why = N.unavailable(limit=True)
    if why is not None:
        pytest.skip(why)
    topo.limit(RATE)
    try:
        dep = _deploy(topo, tmp_path, reference)
    finally:
        topo.unlimit()
    # the limit was binding: packets waited for tokens at the coordinator's link, and
    # everything it sent went through the limit
    assert dep.link.overlimits > 0, dep.link
    assert dep.link.qdisc_bytes >= 0.99 * dep.link.tx_bytes > 0, dep.link


def test_where_namespaces_cannot_be_made_the_reason_is_given(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(N.sys, "platform", "linux")
    monkeypatch.setattr(N.os, "geteuid", lambda: 1000)
    assert N.unavailable() == "making network namespaces needs root"
    monkeypatch.setattr(N.os, "geteuid", lambda: 0)
    monkeypatch.setattr(N.shutil, "which", lambda tool: None if tool == "ip" else f"/bin/{tool}")
    assert N.unavailable() == "no ip command (iproute2)"
    monkeypatch.setattr(N.shutil, "which", lambda tool: f"/bin/{tool}")

    def refused(*args: str) -> str:
        raise RuntimeError("netns.sh up: mount --make-shared /run/netns failed: Operation not permitted")

    monkeypatch.setattr(N, "_netns", refused)
    why = N.unavailable()
    assert why is not None and why.startswith("cannot make the namespaces") and "Operation not permitted" in why


def test_the_documented_router_configuration_is_the_topology() -> None:
    """The README's ``router.json5`` loads in zenoh and says what ``zrouter.py`` is given."""
    import json
    import re

    import zenoh

    text = (N.HERE / "README.md").read_text()
    (block,) = re.findall(r"```json5\n(.*?)```", text, flags=re.S)
    conf = zenoh.Config.from_json5(block)
    assert json.loads(conf.get_json("mode")) == "router"
    assert json.loads(conf.get_json("listen/endpoints")) == [f"tcp/127.0.0.1:{N.PORT}"]
    assert json.loads(conf.get_json("connect/endpoints")) == [N.Topology("x").coordinator_endpoint]
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
