"""A MAC couples the team's transmitters: every process runs the MAC of the whole team
on every beacon of every window, so the same seed gives the same results in process,
over zenoh and in a deployment whose windows keep the MAC's lookahead."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest

from cosim import config
from cosim.config import ConfigError
from cosim.deploy.coordinator import Coordinator
from cosim.deploy.launch import deploy
from cosim.net import zsession
from tests.zenoh.zhelpers import FAULTS, assert_identical, run_closed, with_transport

CSMA = ["sim.duration=0.2", 'esc.j_source="packets"', 'radio.mac.preset="wifi-adhoc"', "radio.extra_loss=0.05"]
TDMA = ["sim.duration=0.3", 'esc.j_source="packets"', 'radio.mac.preset="wirelesshart"', "radio.beacon_hz=100",
        "radio.shadowing.sigma_db=6", 'radio.beacon_phase="random"']




def test_csma_over_zenoh_equals_inproc() -> None:
    cfg = config.resolve({}, CSMA)
    a = run_closed(with_transport(cfg, "inproc"))
    assert a.summary["packets"]["lost_by_cause"]["collided"] > 0 and a.summary["medium"]["frames_queue_dropped"] > 0
    assert_identical(a, run_closed(with_transport(cfg, "zenoh")))


def test_csma_in_two_processes_equals_inproc(tmp_path: Path) -> None:
    """One-tick windows (csma's lookahead): each process's MAC finalises the same frames;
    the frame counters of each process's own senders add up to the team's."""
    cfg = config.resolve({}, CSMA)
    b = deploy(cfg, 2, log_dir=tmp_path)
    assert b.summary["deploy"]["window_ticks"] == 1
    assert_identical(run_closed(cfg), b)


def test_the_ns3_profile_in_two_processes_equals_inproc(tmp_path: Path) -> None:
    """``radio.mac.profile = "802.11g-adhoc"`` (the standard's freezing, EIFS, access at
    once on an idle medium, whose backoffs are drawn after every transmission) and frames
    offered off the tick grid (``radio.mac.send_jitter_us``): the same frames in each
    process's MAC as in one."""
    cfg = config.resolve({}, [*CSMA, 'radio.mac.profile="802.11g-adhoc"', "radio.mac.send_jitter_us=400"])
    a = run_closed(cfg)
    assert a.summary["packets"]["lost_by_cause"]["collided"] > 0
    assert_identical(a, deploy(cfg, 2, log_dir=tmp_path))


def test_reception_by_sinr_in_two_processes_equals_inproc(tmp_path: Path) -> None:
    """``radio.reception = "sinr"`` (summed interference, the first preamble held, ns-3's
    51.5 m of range) over tdma with shadowing, three agents or four to a slot: each process
    decides its own agents' pairs from the same transmissions, with their start times, as
    one process does."""
    cfg = config.resolve({}, [*TDMA, 'radio.reception="sinr"', "radio.mac.n_slots=3"])
    a = run_closed(cfg)
    lost = a.summary["packets"]["lost_by_cause"]
    assert lost["outage"] > 0 and lost["collided"] > 0 and a.summary["packets"]["delivered"] > 0
    assert_identical(a, deploy(cfg, 2, log_dir=tmp_path))


def test_csma_in_three_processes_under_faults_equals_inproc(tmp_path: Path) -> None:
    """Spoofed senders, offset clocks, corrupted, duplicated and held-back packets, a
    blackout, and a crash with a restart (the new life replays the windows before it:
    its MAC sees every frame again): still the in-process run."""
    cfg = config.resolve(copy.deepcopy(FAULTS), ['radio.mac.preset="wifi-adhoc"'])
    b = deploy(cfg, 3, log_dir=tmp_path)
    a = run_closed(cfg)
    assert a.summary["faults"]["events"] and a.summary["packets"]["lost_by_cause"]["collided"] > 0
    assert_identical(a, b)


def test_tdma_in_three_processes_with_six_tick_windows_equals_inproc(tmp_path: Path) -> None:
    """WirelessHART's lookahead is 6 ticks of 1 ms (tx offset + airtime = 5.48 ms): the
    window the deployment takes by default, with shadowing on every link and the
    beacons of each agent starting at a tick of its own."""
    cfg = config.resolve({}, TDMA)
    b = deploy(cfg, 3, log_dir=tmp_path)
    assert b.summary["deploy"]["window_ticks"] == 6
    a = run_closed(cfg)
    assert a.summary["medium"]["frames_sent"] > 0 and a.summary["medium"]["shadowing_db"] == 6.0
    assert_identical(a, b)


def test_a_window_longer_than_the_mac_allows_is_refused() -> None:
    spec = zsession.SessionSpec(mode="router", listen=(zsession.loopback(zsession.free_port()),))
    with pytest.raises(ConfigError, match=r"radio.mac.kind = 'csma' guarantees \(1 tick"):
        Coordinator(config.resolve({}, CSMA), "x", spec, lookahead_ms=2)
    with pytest.raises(ConfigError, match=r"radio.mac.kind = 'tdma' guarantees \(6 tick"):
        Coordinator(config.resolve({}, TDMA), "x", spec, lookahead_ms=7)
    assert Coordinator(config.resolve({}, TDMA), "x", spec, lookahead_ms=3).window_ticks == 3
