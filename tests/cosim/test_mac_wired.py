"""``radio.mac`` and ``radio.shadowing`` wired into the co-simulation (cosim/net/access.py):
what the MAC does to the team's beacons, and what the summary says about it."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from cosim import config
from cosim.config import build
from cosim.net.access import lookahead_ticks, worst_delay
from cosim.sim.kernel import Result, Simulation
from radios import Csma
from radios.mac import bianchi


def _ring(n: int, radius: float = 20.0) -> list[list[float]]:
    """``n`` agents on a circle: every one within sensing range of every other."""
    return [[radius * math.cos(2 * math.pi * i / n), radius * math.sin(2 * math.pi * i / n)] for i in range(n)]


def _run(positions: list[list[float]] | None, sets: list[str]) -> Result:
    table = {"scenario": {"name": "custom", "positions": positions}} if positions is not None else {}
    return Simulation(config.resolve(table, sets)).run()


def _balanced(s: dict[str, Any]) -> bool:
    p = s["packets"]
    return bool(p["sent"] + p["duplicated"] == p["delivered"] + p["lost"] + p["rejected"] + p["in_flight"])


@pytest.mark.parametrize(("n", "seconds", "airtime_us"), [(5, 5.0, 400.0), (10, 3.0, 0.0)])
def test_csma_reproduces_bianchi_for_saturated_broadcast(n: int, seconds: float, airtime_us: float) -> None:
    """n agents in range, each offered a beacon every 1 ms (more than the channel carries
    per agent: the queues stay full, Bianchi's saturation). The collision probability
    (frames on the air with another / frames sent) and the normalised throughput
    (frames alone on the air x payload time / time) match his closed form within 5 %.
    With N frames sent, p's relative standard error is sqrt((1 - p) / (p N)) and S's
    sqrt(p / ((1 - p) N)): n = 5 (400 us frames, 5 s, ~14,000 frames): 1.0 % and 0.7 %;
    n = 10 (802.11g's 192 us, 3 s, ~21,000 frames): 0.5 % and 1.0 %. The 5 % band is
    at least 4.8 standard errors wide (the radio side alone is within 0.5 %)."""
    r = _run(_ring(n), [f"sim.duration={seconds}", 'radio.mac.kind="csma"', f"radio.mac.airtime_us={airtime_us}",
                        'radio.outage="none"'])
    m = r.summary["medium"]
    sent, hit = m["frames_sent"], m["frames_overlapped"]["sensed"]
    assert m["frames_overlapped"]["hidden"] == 0 and m["frames_queue_dropped"] > 0.2 * m["frames_offered"]
    params = Csma(airtime_s=airtime_us * 1e-6 if airtime_us else None)
    _, p, s = bianchi(params, n)
    assert hit / sent == pytest.approx(p, rel=0.05)
    assert (sent - hit) * 8 * 88 / 6e6 / seconds == pytest.approx(s, rel=0.05)


def test_ten_agents_at_1_khz_saturate_6_mbit_csma() -> None:
    """Issue 13's arithmetic: ten agents at 1 kHz would need ~3 s of airtime per second.
    The channel is then busy as much as a saturated 802.11g channel can be (Bianchi:
    P_tr airtime / ((1 - P_tr) slot + P_tr (airtime + DIFS)) = 0.836, the rest being
    DIFS and backoff slots), and most beacons are lost or late: a third of them never
    leave their queue, two thirds of what goes out collides, and what is delivered
    waited ~10 ms (ten beacon periods) for the air."""
    r = _run(None, ["sim.duration=1.0", 'radio.mac.preset="wifi-adhoc"'])
    s, m = r.summary, r.summary["medium"]
    ph = Csma().phy
    tau, _, _ = bianchi(Csma(), 10)
    p_tr = 1 - (1 - tau) ** 10
    air = Csma().airtime
    busy = p_tr * air / ((1 - p_tr) * ph.slot + p_tr * (air + ph.difs))
    assert m["busy_fraction"] == pytest.approx(busy, rel=0.02)
    assert m["frames_queue_dropped"] > 0.25 * m["frames_offered"]
    assert s["packets"]["delivered"] < 0.25 * s["packets"]["sent"]
    assert s["packets"]["lost_by_cause"]["collided"] > 0.3 * s["packets"]["sent"]
    assert m["mac_delay_mean_ms"] > 5.0
    assert m["frames_expired"] == 0 and m["mac_delay_max_ms"] * 1e-3 <= build.lifetime(r.cfg)
    assert sum(m["airtime_ns_by_agent"]) == m["frames_sent"] * round(air * 1e9)
    assert m["frames_sent"] + m["frames_queue_dropped"] + m["frames_in_queue"] == m["frames_offered"]
    assert _balanced(s)


def _own_slot_starts(schedule: list[list[int]], agent: int, slot_s: float, horizon: float) -> int:
    """How many of ``agent``'s slots start in [0, horizon)."""
    starts = [k for k, agents in enumerate(schedule) if agent in agents]
    frames = math.ceil(horizon / (len(schedule) * slot_s) - 1e-9)
    return sum(1 for m in range(frames) for k in starts if (m * len(schedule) + k) * slot_s < horizon - 1e-12)


def test_tdma_gives_each_agent_exactly_its_slot_share() -> None:
    """A schedule with agent 0 in two of five slots: offered a beacon every 1 ms (more
    than any slot share), each agent sends exactly one frame in each of its slots, so
    its airtime is its number of slots times the frame's airtime, to the nanosecond."""
    schedule = [[0], [1], [2], [0], [3]]
    r = _run(_ring(4), ["sim.duration=1.0", 'radio.mac.preset="wirelesshart"', f"radio.mac.schedule={schedule}",
                        'radio.outage="none"'])
    m = r.summary["medium"]
    air_ns = round(build.mac(r.cfg).airtime * 1e9)  # type: ignore[union-attr]
    want = [_own_slot_starts(schedule, i, 0.010, 1.0) for i in range(4)]
    assert want == [40, 20, 20, 20]
    assert m["airtime_ns_by_agent"] == [k * air_ns for k in want]
    assert m["frames_sent"] == sum(want) and m["frames_overlapped"]["slot"] == 0
    assert m["utilisation_by_agent"] == pytest.approx([k * air_ns * 1e-9 for k in want])
    assert r.summary["packets"]["lost_by_cause"]["collided"] == 0 and _balanced(r.summary)


def test_tdma_agents_sharing_a_slot_always_collide() -> None:
    """Agents 0 and 1 (in range) share slot 0: at agent 2 every one of their frames is
    lost (collided), and neither hears the other (it transmits at the same time); agent
    2's own frames all arrive. The radio adds no loss (outage off)."""
    r = _run(_ring(3), ["sim.duration=0.5", 'radio.mac.kind="tdma"', "radio.mac.schedule=[[0, 1], [2]]",
                        'radio.outage="none"', "radio.beacon_hz=50"])
    s, m = r.summary, r.summary["medium"]
    shared = 2 * 25  # agents 0 and 1, one frame per 20 ms superframe each over 0.5 s
    assert m["frames_overlapped"]["slot"] == shared
    lost = s["packets"]["lost_by_cause"]
    assert lost["collided"] == shared and lost["half_duplex"] == shared
    assert s["packets"]["delivered"] + s["packets"]["in_flight"] == 2 * 25  # agent 2's, at 0 and 1
    assert _balanced(s)


def test_random_beacon_phases_spread_the_beacons_and_their_contention() -> None:
    """radio.beacon_phase = "random": each agent starts beaconing at a tick of its first
    period drawn from the seed (the same in every layout, another for another seed).
    Ten agents at 100 Hz over csma: in phase, every beacon contends with nine others at
    the same instant and nearly half the pairs collide; spread over the 10 ticks of a
    period, only agents drawn to the same tick contend."""
    base = ["sim.duration=0.5", 'radio.mac.preset="wifi-adhoc"', "radio.beacon_hz=100", 'radio.outage="none"']
    c = config.resolve({}, [*base, 'radio.beacon_phase="random"'])
    offsets = build.agent(c).beacon_offsets
    assert len(offsets) == 10 and all(0 <= k < 10 for k in offsets) and len(set(offsets)) > 3
    assert offsets == build.agent(config.resolve({}, [*base, 'radio.beacon_phase="random"'])).beacon_offsets
    assert offsets != build.agent(config.resolve({}, [*base, 'radio.beacon_phase="random"', "run.seed=2"])).beacon_offsets
    assert build.agent(config.resolve({}, base)).beacon_offsets == ()
    aligned = _run(None, base).summary["packets"]
    spread = Simulation(c).run().summary["packets"]
    assert aligned["lost_by_cause"]["collided"] > 0.3 * aligned["sent"]
    assert spread["lost_by_cause"]["collided"] < 0.5 * aligned["lost_by_cause"]["collided"]


def test_a_short_lifetime_expires_what_waited_longer() -> None:
    """With radio.mac.lifetime_ms = 3 ms the receivers drop the saturated channel's late
    frames as ``expired`` (none is rejected by the time check: the bound covers the rest)."""
    r = _run(_ring(6), ["sim.duration=0.3", 'radio.mac.kind="csma"', "radio.mac.lifetime_ms=3"])
    m, pk = r.summary["medium"], r.summary["packets"]
    assert m["frames_expired"] > 0 and pk["lost_by_cause"]["expired"] > 0
    assert pk["rejected"] == 0 and _balanced(r.summary)


def test_the_worst_case_delay_and_the_lookahead() -> None:
    """The lifetime by default: csma ``q ((CW + 2)(airtime + slot + DIFS) + airtime)``,
    33.5 ms on 802.11g; tdma ``q gap + offset + airtime``. The windows a deployment may
    use: one tick for csma (plus whole ticks of extra latency), 6 ticks of 1 ms for
    WirelessHART."""
    c = config.resolve({}, ['radio.mac.kind="csma"'])
    assert build.lifetime(c) == pytest.approx(8 * (17 * (192e-6 + 9e-6 + 34e-6) + 192e-6))
    assert build.medium(c).lookahead_ticks() == 1
    assert lookahead_ticks(build.mac(c), 1e-3, 2.5e-3) == 3  # type: ignore[arg-type]
    t = config.resolve({}, ['radio.mac.preset="wirelesshart"', "radio.mac.queue_len=2"])
    assert build.lifetime(t) == pytest.approx(2 * 0.100 + 2.12e-3 + 3.36e-3)
    assert build.medium(t).lookahead_ticks() == 6
    # agent 0 in slots 0 and 2 of 3 (gaps of 2 and 1 slots), the others once (3): the largest gap is 3 slots
    p = build.mac(config.resolve({}, ['radio.mac.kind="tdma"',
                                      "radio.mac.schedule=[[0, 1], [2, 3, 4, 5, 6, 7, 8, 9], [0]]"]))
    assert worst_delay(p, 10) == pytest.approx(8 * 0.030 + 2.12e-3 + 3.36e-3)  # type: ignore[arg-type]
    every = list(range(10))
    p1 = build.mac(config.resolve({}, ['radio.mac.kind="tdma"', f"radio.mac.schedule=[{every}, {every}, [0]]"]))
    assert worst_delay(p1, 10) == pytest.approx(8 * 0.020 + 2.12e-3 + 3.36e-3)  # type: ignore[arg-type]
    # agents without a MAC keep their delay bound; with one, it includes the lifetime
    assert build.agent(config.resolve({})).max_delay == 0.0
    assert build.agent(c).max_delay == pytest.approx(build.lifetime(c))


def test_no_mac_and_no_shadowing_leave_the_summary_as_it_was() -> None:
    r = _run(None, ["sim.duration=0.05"])
    assert "medium" not in r.summary
    assert set(r.summary["packets"]["lost_by_cause"]) == {"outage", "extra", "burst", "blackout", "fault"}


def test_shadowing_moves_the_outage_link_by_link() -> None:
    """Off: no medium section; on: the outage the agents faced is reported, differs from
    the run without, and each link's shadowing is the same both ways."""
    base = _run(None, ["sim.duration=0.2"])
    sh = _run(None, ["sim.duration=0.2", "radio.shadowing.sigma_db=8"])
    m = sh.summary["medium"]
    assert m["mac"] == "none" and m["shadowing_db"] == 8.0
    assert m["pairs_decided"] == sh.summary["packets"]["sent"]
    assert m["outage_faced"] == m["pairs_outage"] / m["pairs_decided"]
    assert sh.summary["packets"]["lost_by_cause"]["outage"] != base.summary["packets"]["lost_by_cause"]["outage"]
    medium = build.medium(config.resolve({}, ["radio.shadowing.sigma_db=8"]))
    a, b = np.array([[0.0, 0.0]]), np.array([[70.0, 20.0]])
    rows = np.zeros((2, 11))
    rows[0, 8:10], rows[0, 10] = a[0], 2
    rows[1, 8:10], rows[1, 10] = b[0], 7
    d = np.array([math.hypot(70.0, 20.0)] * 2)
    cand = np.array([2, 7])
    pos3 = np.array([[a[0], b[0]]])
    there = medium.shadowed_distance(rows, np.array([0]), np.array([7]), d[:1], cand, pos3, np.array([0, 0]))
    back = medium.shadowed_distance(rows, np.array([1]), np.array([2]), d[:1], cand, pos3, np.array([0, 0]))
    assert there[0] == back[0] != d[0]


BAD = [
    (['radio.mac.kind="aloha"'], "radio.mac.kind"),
    (["radio.mac=3"], "radio.mac.kind"),
    (["radio.mac.slot_ms=0"], "radio.mac.slot_ms"),
    (["radio.mac.cw=-1"], "radio.mac.cw"),
    (["radio.mac.queue_len=0"], "radio.mac.queue_len"),
    (["radio.mac.airtime_us=-5"], "radio.mac.airtime_us"),
    (["radio.mac.sensing_range=0"], "radio.mac.sensing_range"),
    (['radio.mac.phy="802.11b"'], "radio.mac.phy"),
    (["radio.mac.unknown=1"], "radio.mac.unknown"),
    (['radio.mac.kind="tdma"', "radio.mac.slot_ms=4"], "radio.mac.slot_ms"),
    (['radio.mac.kind="tdma"', "radio.mac.schedule=[[0], [12]]"], "radio.mac.schedule slot 1 names agent 12"),
    (['radio.mac.kind="tdma"', "radio.mac.schedule=[[0, 1, 2, 3, 4, 5, 6, 7, 8]]"], "gives agent 9 no slot"),
    (['radio.mac.kind="tdma"', "radio.mac.schedule=[[0, 1, 2, 3, 4, 5, 6, 7, 8, 9]]", "radio.mac.n_slots=2"],
     "radio.mac.n_slots"),
    (['radio.mac.kind="tdma"', "radio.mac.schedule=[0, 1]"], "radio.mac.schedule"),
    (['radio.mac.kind="tdma"', "radio.mac.payload_bytes=200"], "radio.mac.payload_bytes = 200"),
    (["radio.shadowing.sigma_db=-1"], "radio.shadowing.sigma_db"),
    (["radio.shadowing.d_corr=0"], "radio.shadowing.d_corr"),
]


@pytest.mark.parametrize(("sets", "needle"), BAD)
def test_bad_mac_values_are_refused_naming_the_key(sets: list[str], needle: str) -> None:
    with pytest.raises(config.ConfigError, match=needle.replace("[", r"\[")) as e:
        build.validate(config.resolve({}, sets))
    assert "\n" not in str(e.value)


def test_mac_keys_resolve_from_presets_files_and_shorthand() -> None:
    import tomllib

    c = config.resolve({"radio": {"mac": {"preset": "wirelesshart", "queue_len": 2}}})
    assert (c["radio"]["mac"]["kind"], c["radio"]["mac"]["phy"], c["radio"]["mac"]["queue_len"]) == \
        ("tdma", "802.15.4", 2)
    assert config.resolve({"radio": {"mac": "csma"}})["radio"]["mac"]["kind"] == "csma"
    s = config.resolve({}, ['radio.mac="csma"', "radio.mac.cw=31", "radio.shadowing.sigma_db=4"])
    assert (s["radio"]["mac"]["kind"], s["radio"]["mac"]["cw"], s["radio"]["shadowing"]["sigma_db"]) == \
        ("csma", 31, 4.0)
    assert config.resolve(tomllib.loads(config.dumps(s))) == s
    assert "[radio.mac]" in config.dumps(s)
    assert build.mac(s) == Csma(cw=31, reception=build.mac(s).reception)  # type: ignore[union-attr]
    w = config.warnings_for(config.resolve({}, ['radio.preset="wifi-adhoc"', 'radio.mac.kind="csma"']))
    assert any("comes on top of the MAC" in x for x in w)
