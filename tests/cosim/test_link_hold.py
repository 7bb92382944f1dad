"""Links that survive a fade (issue 14): ``neighbours.hold`` keeps a link through a
silence longer than the neighbour timeout, its seeker standing still; ``esc.resume``
lets a link born again soon after it died keep its estimate."""

from __future__ import annotations

from typing import Any

import numpy as np

from cosim.testing import run_sets

#: two agents 80 m apart, J at the true spacing; nothing reaches link 0-1 from 3.0 to 3.4 s
BLACKOUT = {"faults": [{"kind": "blackout", "link": [0, 1], "start": 3.0, "end": 3.4}]}
PAIR = ['scenario.name="custom"', "scenario.positions=[[0.0, 0.0], [80.0, 0.0]]", 'esc.j_source="oracle"',
        "sim.duration=5.0", "neighbours.timeout=0.1"]


def _run(sets: list[str], table: dict[str, Any] | None = None) -> Any:
    return run_sets([*PAIR, *sets], table or BLACKOUT)


def _r_hat(res: Any, i: int = 0) -> tuple[np.ndarray, np.ndarray]:
    ts = res.timeseries
    m = ts["link_i"] == i
    return ts["t"][ts["link_sample"][m]], ts["r_hat"][m]


def test_a_silence_longer_than_the_timeout_kills_the_link_without_a_hold() -> None:
    res = _run(["neighbours.hold=0.0"])
    assert res.summary["links_died"] == 2 and res.summary["links_born"] == 4
    t, _ = _r_hat(res)
    assert not ((t > 3.15) & (t < 3.4)).any()  # no link while silent beyond the timeout


def test_the_hold_keeps_the_link_and_its_seeker_stands_still() -> None:
    res = _run(["neighbours.hold=1.0"])
    assert res.summary["links_died"] == 0 and res.summary["links_born"] == 2
    t, r = _r_hat(res)
    held = (t > 3.12) & (t < 3.4)  # silent beyond the timeout: held
    assert held.sum() >= 25 and np.ptp(r[held]) == 0.0  # the estimate does not move
    assert np.ptp(r[(t > 3.5) & (t < 5.0)]) > 0.0  # and moves again once beacons are back


def test_a_hold_shorter_than_the_silence_does_not_keep_the_link() -> None:
    assert _run(["neighbours.hold=0.3"]).summary["links_died"] == 2


def test_a_link_born_again_soon_resumes_its_estimate() -> None:
    """After the blackout the link is born again at t = 3.4 s: with ``esc.resume`` its
    estimate is the one it died with, without it the spacing at birth (SPEC 2.3), which
    carries the dither (no gain, no tracking: nothing else moves the estimate)."""
    ends = []
    for resume in (0.0, 1.0):
        t, r = _r_hat(_run(["neighbours.hold=0.0", f"esc.resume={resume}", "esc.k=1e-9", "esc.track=0.0"]))
        before, after = r[t < 3.11][-1], r[t > 3.35][0]
        ends.append(abs(after - before))
    assert ends[1] < 1e-6 < 0.1 < ends[0], ends


def test_a_restarted_sender_is_a_new_link_even_with_resume() -> None:
    """A crash and a restart: the sender's new life starts a new link (its beacons carry a
    new epoch), never the old estimate."""
    crash = {"faults": [{"kind": "crash", "agent": 1, "start": 3.0, "restart": 3.2}]}
    res = _run(["esc.resume=5.0", "esc.k=1e-9", "esc.a=0.0"], crash)
    t, r = _r_hat(res)
    assert res.summary["links_died"] >= 1
    sp = res.timeseries["spacing"][res.timeseries["link_i"] == 0]
    reborn = t > 3.25
    assert np.allclose(r[reborn][0], sp[reborn][0], atol=1e-6)


NO_OUTAGE = ['radio.outage="none"']  #: no packet lost but in the blackouts
#: five silences of 50 ms on link 0-1 (1.0 to 2.2 s), then one of 300 ms (3.0 to 3.3 s)
FADES = {"faults": [{"kind": "blackout", "link": [0, 1], "start": 1.0 + 0.3 * k, "end": 1.05 + 0.3 * k}
                    for k in range(5)] + [{"kind": "blackout", "link": [0, 1], "start": 3.0, "end": 3.3}]}


def test_the_fade_hold_keeps_a_link_through_a_silence_ten_times_its_mean_fade() -> None:
    """Issue 29: ``neighbours.fade_hold`` holds a link for that many of the silences its
    sender has shown (here 50 ms: a 0.5 s hold), so the 300 ms silence, three times the
    timeout, does not kill it; its seeker stands still meanwhile."""
    res = _run([*NO_OUTAGE, "neighbours.hold=0.0", "neighbours.fade_hold=10.0"], FADES)
    assert res.summary["links_died"] == 0 and res.summary["links_born"] == 2
    t, r = _r_hat(res)
    held = (t > 3.12) & (t < 3.3)
    assert held.sum() >= 15 and np.ptp(r[held]) == 0.0


def test_the_fade_hold_learns_from_the_packets_and_is_bounded() -> None:
    assert _run([*NO_OUTAGE, "neighbours.hold=0.0", "neighbours.fade_hold=0.0"], FADES).summary["links_died"] == 2
    # a silence of 0.4 s with no shorter one heard before it: nothing to learn from, the timeout
    assert _run([*NO_OUTAGE, "neighbours.hold=0.0", "neighbours.fade_hold=10.0"]).summary["links_died"] == 2
    # a 0.5 s fade hold cut to hold_max = 0.2 s
    assert _run([*NO_OUTAGE, "neighbours.hold=0.0", "neighbours.fade_hold=10.0", "neighbours.hold_max=0.2"],
                FADES).summary["links_died"] == 2
    # where packets are lost one at a time (Rayleigh fading at 80 m, 1 kHz: a mean silence of
    # 2 ms), the same fade hold is 20 ms, under the timeout: the 300 ms silence kills the link
    assert _run(["neighbours.hold=0.0", "neighbours.fade_hold=10.0"], FADES).summary["links_died"] == 2


def _auto_fade_hold() -> float:
    """The fade hold ``esc.tuning = "auto"`` sets under Clarke fading (1 Hz Doppler)."""
    from cosim import config

    cfg = config.resolve({}, ['radio.outage="correlated"', "radio.doppler_hz=1.0", 'esc.j_source="packets"'])
    return float(cfg["neighbours"]["fade_hold"])


#: five silences of 50 ms on link 0-1 (1.0 to 2.2 s), then one of 750 ms (3.0 to 3.75 s): 15 of its mean
LONG_FADE = {"faults": [*FADES["faults"][:5], {"kind": "blackout", "link": [0, 1], "start": 3.0, "end": 3.75}]}


def test_auto_holds_a_link_through_a_fade_fifteen_times_the_mean_it_learnt() -> None:
    """Issue 29, 1 Hz Doppler: a chain link lost to a fade of 11 and of 12 times the mean silence
    it had learnt (seeds 14 and 11; the mean learnt at a shorter spacing, where fades are
    shorter). Auto's fade hold (20 mean silences: 1.0 s here) keeps such a link."""
    hold = _auto_fade_hold()
    res = _run([*NO_OUTAGE, "neighbours.hold=0.0", f"neighbours.fade_hold={hold}", "sim.duration=5.0"], LONG_FADE)
    assert res.summary["links_died"] == 0, hold


def test_a_link_whose_sender_stopped_still_dies_under_auto_at_1_hz() -> None:
    """The fade hold is bounded: agent 1 crashes for good at 2 s, and agent 0's link to it dies
    within ``neighbours.hold_max`` (10 s) and the timeout, under auto's tuning at 1 Hz Doppler."""
    crash = {"faults": [{"kind": "crash", "agent": 1, "start": 2.0}]}
    res = run_sets(['scenario.name="custom"', "scenario.positions=[[0.0, 0.0], [60.0, 0.0]]",
                    'radio.outage="correlated"', "radio.doppler_hz=1.0", 'esc.j_source="packets"',
                    "sim.duration=13.0"], crash)
    t, _ = _r_hat(res)
    assert res.summary["links_died"] >= 1
    assert t.max() <= 2.0 + 10.0 + 0.2, t.max()
    assert (t > 2.5).any()  # held past the timeout first (silent, not dead)
