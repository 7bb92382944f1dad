"""The co-simulation kernel: determinism, packet accounting, the visibility rule,
interruption, and a cross-check against the direct integration."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from cosim import config, testing
from cosim.sim import direct
from cosim.sim.kernel import Simulation


def run(cfg: dict) -> testing.Result:
    return Simulation(copy.deepcopy(cfg)).run()


def test_same_seed_same_result_packets() -> None:
    cfg = config.resolve({}, ["sim.duration=0.4", 'esc.j_source="packets"', 'radio.preset="wifi-adhoc"'])
    st = testing.seed_test(cfg)
    assert st.same_seed.identical, str(st.same_seed)
    assert st.other_seed is not None and not st.other_seed.identical
    assert "timeseries.r_hat" in str(st.other_seed)


def test_same_seed_same_result_model(short_paper: dict) -> None:
    a, b = run(short_paper), run(short_paper)
    assert testing.compare(a, b).identical
    assert a.summary["wall_time_s"] > 0


@pytest.mark.parametrize("sets", [
    [],
    ['radio.preset="wifi-adhoc"'],
    ['radio.preset="wirelesshart"', "radio.extra_loss=0.2"],
    ["radio.burst_p_gb=0.05", "radio.burst_p_bg=0.3", "radio.fifo=false", "radio.jitter_ms=5",
     'radio.delay_kind="uniform"'],
    ['radio.outage="correlated"', "radio.beacon_hz=500"],
])
def test_packet_accounting(sets: list[str]) -> None:
    """sent x receivers within the cutoff (+ duplicates) = delivered + lost + rejected + in flight."""
    cfg = config.resolve({}, ["sim.duration=0.3", *sets])
    p = run(cfg).summary["packets"]
    assert p["sent"] > 0
    assert p["sent"] + p["duplicated"] == p["delivered"] + p["lost"] + p["rejected"] + p["in_flight"]
    assert p["lost"] == sum(p["lost_by_cause"].values())


def test_extra_loss_is_counted_by_cause() -> None:
    cfg = config.resolve({}, ["sim.duration=0.3", "radio.extra_loss=0.3", 'radio.outage="none"'])
    p = run(cfg).summary["packets"]
    assert p["lost_by_cause"]["outage"] == 0
    # 30 % of what is sent, within 6 sigma of a binomial over p["sent"] pairs
    frac = p["lost_by_cause"]["extra"] / p["sent"]
    assert abs(frac - 0.3) < 6 * np.sqrt(0.3 * 0.7 / p["sent"])


def test_visibility_one_tick_after_sending() -> None:
    """A beacon sent at t is first visible at the first tick strictly after t."""
    cfg = config.resolve({}, ["sim.duration=0.01", "sim.sample_interval=0.001", 'radio.outage="none"'])
    ts = run(cfg).timeseries
    first = ts["t"][ts["link_sample"].min()]
    assert first == pytest.approx(0.001)  # beacons of t = 0 seen at t = dt


def test_visibility_waits_for_latency() -> None:
    cfg = config.resolve({}, ["sim.duration=0.02", "sim.sample_interval=0.001", 'radio.outage="none"',
                              "radio.latency_ms=5"])
    ts = run(cfg).timeseries
    assert ts["t"][ts["link_sample"].min()] == pytest.approx(0.005)


def test_interrupted_run_is_marked_incomplete(short_paper: dict) -> None:
    sim = Simulation(short_paper)

    def interrupt(tick: int, total: int, wall: float) -> None:
        if tick >= 100:
            raise KeyboardInterrupt

    r = sim.run(interrupt, chunk=50)
    assert r.summary["complete"] is False
    assert 0 < r.summary["sim_time_s"] < 0.4
    assert len(r.timeseries["t"]) >= 2


def test_an_interrupt_inside_a_sample_leaves_the_series_whole(short_paper: dict,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C or SIGTERM (raised as KeyboardInterrupt) can land part-way through the
    recorder's sample, some agents' links taken: the outputs still end with one whole
    sample at the end time, the same as a sample never interrupted."""
    from cosim.sim.agent import Agent

    sim, plain = Simulation(copy.deepcopy(short_paper)), Simulation(copy.deepcopy(short_paper))
    sim.advance(100)
    plain.advance(100)
    real, calls = Agent.links, []

    def links_then_interrupt(self: Agent) -> np.ndarray:
        calls.append(self.id)
        if len(calls) == 4:  # three agents' links taken
            raise KeyboardInterrupt
        return real(self)

    monkeypatch.setattr(Agent, "links", links_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        sim.recorder.sample(100)
    r = sim.result()
    ts = r.timeseries
    assert ts["t"][-1] == pytest.approx(100 * sim.dt) == pytest.approx(r.summary["sim_time_s"])
    assert len(calls) == 4 + 10  # the interrupted sample taken again, whole, once
    monkeypatch.undo()
    c = testing.compare(r, plain.result())
    assert c.identical, str(c)


def test_advancing_in_any_steps_is_the_run_in_one_go() -> None:
    """Simulation.advance pauses between ticks without changing anything: a run advanced
    in uneven steps (with a hook called after every control tick that changes nothing)
    is the run of Simulation.run, bit for bit, crash and restart included."""
    cfg = config.resolve({"faults": [{"kind": "crash", "agent": 4, "start": 0.05, "restart": 0.12}]},
                         ["sim.duration=0.2", 'esc.j_source="packets"', "radio.extra_loss=0.1"])
    calls: list[tuple[int, int]] = []
    sim = Simulation(copy.deepcopy(cfg), override=lambda agent, tick: calls.append((agent.id, tick)))
    steps = [1, 3, 7, 250, 13]
    now, k = 0, 0
    while now < sim.total_ticks:
        assert sim.advance(now + steps[k % len(steps)]) == min(now + steps[k % len(steps)], sim.total_ticks)
        now, k = int(sim.env.now), k + 1
        assert sim.complete == (now == sim.total_ticks)
    c = testing.compare(sim.result(), run(cfg))
    assert c.identical, str(c)
    # every agent's every control tick, less agent 4's while it was down: the crash at tick
    # 50 and the restart at 120 come after that tick's control steps (NORMAL priority)
    assert len(calls) == 10 * sim.total_ticks - 69
    assert (4, 50) in calls and (4, 51) not in calls and (4, 119) not in calls and (4, 120) in calls


def test_override_sets_the_velocity_that_is_integrated() -> None:
    cfg = config.resolve({}, ["sim.duration=0.1"])

    def hold(agent, tick: int) -> None:  # type: ignore[no-untyped-def]
        if agent.id == 0:
            agent.velocity[:] = (2.0, -1.0)

    ts = Simulation(cfg, override=hold).run().timeseries
    x0 = np.array(cfg["scenario"]["positions"][0])
    k = ts["t"] < 0.1  # the final sample is taken before the last tick moves the agents
    assert np.allclose(ts["positions"][k, 0] - x0, np.outer(ts["t"][k], [2.0, -1.0]), atol=1e-9)
    assert not np.allclose(ts["positions"][:, 1], ts["positions"][0, 1])  # the others follow their law


def test_cross_check_with_direct_integration() -> None:
    """J from the model, no loss, no delay, a beacon every tick: the kernel follows the
    paper's own simulation. The kernel sees each neighbour one tick late (a beacon sent
    at t is seen at t + dt), so positions differ by about |u| dt (~5 cm at 50 m/s) and
    estimates by as much. Over 3 s we require 0.1 m on every estimate and position
    (measured: 0.022 m and 0.048 m)."""
    cfg = config.resolve({}, ["sim.duration=3", "sim.sample_interval=0.1", 'radio.outage="none"'])
    d = direct.integrate(cfg)
    ts = run(cfg).timeseries
    assert np.allclose(ts["t"], d["t"])
    for k in range(1, len(ts["t"])):  # at t = 0 the kernel has heard nobody yet
        m = ts["link_sample"] == k
        i, j = ts["link_i"][m], ts["link_j"][m]
        assert m.sum() == d["link"][k].sum() and d["link"][k][i, j].all()
        assert np.max(np.abs(ts["r_hat"][m] - d["r_hat"][k][i, j])) < 0.1
    assert np.max(np.abs(ts["positions"] - d["positions"])) < 0.1


def test_paper_reading_b_converges_quickly() -> None:
    """Fig. 5 (J in percent, J from the model): estimates within 2 % of r* within 10 s.

    The run goes on to 12 s so that a convergence after 10 s, or a median that leaves
    the 2 % band again before the end, fails."""
    cfg = config.resolve({}, ["sim.duration=12", "sim.sample_interval=0.05"])
    s = run(cfg).summary
    assert s["r_star"] == pytest.approx(68.11, abs=0.01)
    assert s["convergence_time_s"] is not None, "the median estimate error never stayed within 2 %"
    assert 1.0 < s["convergence_time_s"] <= 10.0  # not at once (estimates start at the spacings)
    assert s["estimate_error_median"] < 0.02


def test_printed_gains_do_not_converge_in_time() -> None:
    """SPEC 2.1: with the printed k = 55 (J not scaled) the estimate moves < 0.2 m/s."""
    cfg = config.resolve({}, ["sim.duration=3", "channel.j_scale=1", "sim.sample_interval=0.05"])
    r = run(cfg)
    ts = r.timeseries
    first = ts["link_sample"] == 1
    last = ts["link_sample"] == ts["link_sample"].max()
    assert r.summary["estimate_error_median"] > 0.1
    # every link's estimate moves by less than 0.2 m/s * 3 s
    key0 = dict(zip(zip(ts["link_i"][first], ts["link_j"][first], strict=True), ts["r_hat"][first], strict=True))
    moved = [abs(rh - key0[(i, j)]) for i, j, rh in
             zip(ts["link_i"][last], ts["link_j"][last], ts["r_hat"][last], strict=True) if (i, j) in key0]
    assert moved and max(moved) < 0.6
