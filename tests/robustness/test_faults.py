"""One test per fault kind, asserting the outcome (in process; SPEC 3, issue 6).

The scenario is the paper's (J from the model, J in percent), 3 s unless said:
long enough for the estimates to converge (they do within ~4 s from the start
spacings; the check uses the median over links)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.robustness.rhelpers import conserved, links_at, run


def test_clean_run_conserves_packets(clean) -> None:
    assert conserved(clean.summary)
    assert clean.summary["packets"]["rejected"] == 0


def test_blackout_of_a_link_cuts_it_and_it_comes_back(clean) -> None:
    r = run([{"kind": "blackout", "link": [0, 4], "start": 1.0, "end": 2.0}])
    s = r.summary
    assert s["packets"]["lost_by_cause"]["blackout"] > 0 and conserved(s)
    during, after = links_at(r, 1.5), links_at(r, 2.5)
    assert (0, 4) not in during and (4, 0) not in during  # timed out (0.1 s) after the cut
    assert (0, 4) in after and (4, 0) in after  # heard again, re-formed
    assert (0, 4) in links_at(clean, 1.5)


def test_blackout_of_an_agent_radio() -> None:
    r = run([{"kind": "blackout", "agent": 9, "start": 1.0, "end": 2.0}])
    during = links_at(r, 1.6)
    assert not any(9 in pair for pair in during)
    assert any(9 in pair for pair in links_at(r, 2.6))
    assert conserved(r.summary)


def test_partition_then_heal() -> None:
    """During the partition no link crosses it; 0.2 s after it heals the team is one
    connected graph again (measured: links re-form one beacon plus one tick later)."""
    groups = [[0, 1, 2, 3, 4], [5, 6, 7, 8, 9]]
    r = run([{"kind": "partition", "groups": groups, "start": 1.0, "end": 2.0}])
    side = {a: g for g, members in enumerate(groups) for a in members}
    during = links_at(r, 1.5)
    assert during and not any(side[i] != side[j] for i, j in during)
    after = links_at(r, 2.2)
    assert any(side[i] != side[j] for i, j in after)
    ts = r.timeseries
    from cosim.sim.metrics import lambda2

    k = int(np.argmin(np.abs(ts["t"] - 2.2)))
    m = ts["link_sample"] == k
    assert lambda2(10, ts["link_i"][m], ts["link_j"][m]) > 1e-6
    assert r.summary["faults"]["injected"][0]["effects"]["dropped"] > 0
    assert conserved(r.summary)


def test_burst_loss_on_a_link() -> None:
    r = run([{"kind": "burst_loss", "link": [0, 4], "p_gb": 0.05, "p_bg": 0.2, "start": 0.5}])
    eff = r.summary["faults"]["injected"][0]["effects"]
    assert eff["dropped"] > 0 and r.summary["packets"]["lost_by_cause"]["fault"] == eff["dropped"]
    # bursts of ~5 packets (5 ms) never outlast the 0.1 s neighbour timeout
    assert (0, 4) in links_at(r, 2.9)
    assert conserved(r.summary)


def test_corrupt_frames_fail_the_check_sequence() -> None:
    r = run([{"kind": "corrupt", "fraction": 0.2, "start": 0.0}])
    s = r.summary
    assert conserved(s)
    rej = s["packets"]["rejected_by_reason"]
    assert rej["checksum"] == s["faults"]["injected"][0]["effects"]["corrupted"] > 0
    assert s["estimate_error_median"] < 0.05 and s["connected_throughout"]


def test_corrupt_beacons_without_a_checksum_are_caught_or_counted() -> None:
    """With no frame check, a flipped bit in the sender, sequence number, tick, time,
    or a high bit of a coordinate is caught by the plausibility checks; one deep in a
    mantissa gets through (a wrong position by less than the noise). Nothing raises,
    every rejection has a reason, the packets balance, the team stays connected."""
    r = run([{"kind": "corrupt", "fraction": 0.02, "start": 0.0}], ("defence.checksum=false",))
    s = r.summary
    assert conserved(s)
    rej = s["packets"]["rejected_by_reason"]
    assert sum(rej.values()) == s["packets"]["rejected"] > 0
    assert set(rej) <= {"nonfinite", "arena", "sender", "time", "seq", "stale"}
    corrupted = s["faults"]["injected"][0]["effects"]["corrupted"]
    assert 0 < s["packets"]["rejected"] < corrupted  # some were caught, some got through
    assert s["connected_throughout"]


def test_duplicates_change_nothing_but_the_counters(clean) -> None:
    r = run([{"kind": "duplicate", "fraction": 0.3}])
    s = r.summary
    assert s["packets"]["duplicated"] > 0
    # a copy is dropped as stale, or as later than the delay model allows
    rej = s["packets"]["rejected_by_reason"]
    assert set(rej) <= {"stale", "time"}
    # every copy was dropped, but those still in flight at the end
    assert 0 <= s["packets"]["duplicated"] - s["packets"]["rejected"] <= s["packets"]["in_flight"]
    assert conserved(s)
    for k in clean.timeseries:
        assert np.array_equal(clean.timeseries[k], r.timeseries[k], equal_nan=True), k


def test_reordered_packets_arrive_late_and_are_dropped_as_stale() -> None:
    r = run([{"kind": "reorder", "fraction": 0.2, "extra_ms": 5.0}],
            ('esc.j_source="packets"',), duration=1.0)
    s = r.summary
    assert s["packets"]["rejected_by_reason"].get("stale", 0) > 0
    assert s["packets"]["rejected_by_reason"].get("time", 0) == 0  # within the allowed delay
    assert conserved(s)


def _others_error(r, agent: int) -> float:
    """Median |r_hat - r*|/r* at the end over links not touching ``agent``."""
    ts = r.timeseries
    last = ts["link_sample"] == ts["link_sample"].max()
    others = last & (ts["link_i"] != agent) & (ts["link_j"] != agent)
    return float(np.median(np.abs(ts["r_hat"][others] - r.summary["r_star"]) / r.summary["r_star"]))


def test_crash_and_restart_rejoins_as_a_new_life(clean) -> None:
    r = run([{"kind": "crash", "agent": 9, "start": 1.0, "restart": 2.0}])
    s = r.summary
    ev = s["faults"]["events"]
    assert [e["event"] for e in ev] == ["crash", "restart"]
    assert not any(9 in pair for pair in links_at(r, 1.8))
    back = links_at(r, 2.9)
    assert any(i == 9 for i, _ in back) and any(j == 9 for _, j in back)
    ts = r.timeseries
    k = int(np.argmin(np.abs(ts["t"] - 1.5)))
    assert not ts["alive"][k, 9] and ts["alive"][-1, 9]
    # the crashed agent stood still while down
    k2 = int(np.argmin(np.abs(ts["t"] - 1.9)))
    assert np.allclose(ts["positions"][k, 9], ts["positions"][k2, 9])
    assert conserved(s)
    # the others kept converging: their links (not those of the new life) are where
    # they are in a run without the crash
    assert _others_error(r, 9) <= 1.2 * _others_error(clean, 9) + 0.005


def test_clock_offset_beyond_tolerance_is_rejected() -> None:
    r = run([{"kind": "clock_offset", "agent": 3, "offset_ms": 50.0, "start": 1.0, "end": 2.0}])
    s = r.summary
    assert s["packets"]["rejected_by_reason"]["time"] > 0
    assert not any(j == 3 for _, j in links_at(r, 1.5))  # nobody believes agent 3 then
    assert any(j == 3 for _, j in links_at(r, 2.5))
    assert conserved(s)


def test_small_clock_offset_within_tolerance_is_accepted(clean) -> None:
    r = run([{"kind": "clock_offset", "agent": 3, "offset_ms": 0.5}])
    assert r.summary["packets"]["rejected"] == 0


def test_spoofed_identity_is_rejected() -> None:
    r = run([{"kind": "spoof", "agent": 5, "as_agent": 2, "start": 1.0, "end": 2.0}])
    s = r.summary
    rej = s["packets"]["rejected_by_reason"]
    assert rej["sender"] > 0
    assert s["faults"]["injected"][0]["effects"]["spoofed beacons"] == 1000
    assert conserved(s)


def test_absurd_positions_are_rejected() -> None:
    r = run([{"kind": "spoof", "agent": 5, "position": [1e7, 0.0], "start": 1.0, "end": 2.0}])
    assert r.summary["packets"]["rejected_by_reason"]["arena"] > 0
    assert conserved(r.summary)


BAD_FAULTS = [
    ({"kind": "meteor"}, "faults[0].kind"),
    ({"kind": "blackout"}, "exactly one of 'link' or 'agent'"),
    ({"kind": "blackout", "agent": 3, "link": [0, 1]}, "exactly one of 'link' or 'agent'"),
    ({"kind": "blackout", "agent": 42}, "faults[0].agent"),
    ({"kind": "blackout", "link": [2, 2]}, "faults[0].link"),
    ({"kind": "partition", "groups": [[0, 1, 2]]}, "faults[0].groups"),
    ({"kind": "partition", "groups": [[0, 1], [1, 2]]}, "faults[0].groups"),
    ({"kind": "corrupt", "fraction": 1.5}, "faults[0].fraction"),
    ({"kind": "duplicate"}, "needs 'fraction'"),
    ({"kind": "crash", "agent": 1, "start": 0.05, "restart": 0.01}, "faults[0].restart"),
    ({"kind": "crash", "agent": 1, "speed": 3}, "faults[0].'speed'"),
    ({"kind": "clock_offset", "agent": 1, "offset_ms": "late"}, "faults[0].offset_ms"),
    ({"kind": "spoof", "agent": 1}, "spoof"),
    ({"kind": "blackout", "agent": 1, "start": 2.0, "end": 1.0}, "start < end"),
    ({"kind": "reorder", "fraction": 0.1, "extra_ms": -5}, "faults[0].extra_ms"),
]


@pytest.mark.parametrize(("fault", "needle"), BAD_FAULTS, ids=[f"{f['kind']}-{k}" for k, (f, _) in enumerate(BAD_FAULTS)])
def test_bad_fault_is_refused_before_anything_runs(tmp_path, capsys, fault, needle) -> None:
    import tomli_w

    from cosim.cli import main

    cfg = tmp_path / "bad.toml"
    cfg.write_text(tomli_w.dumps({"sim": {"duration": 0.1}, "faults": [fault]}))
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out), "--quiet"]) == 2
    assert needle in capsys.readouterr().err
    assert not out.exists()
