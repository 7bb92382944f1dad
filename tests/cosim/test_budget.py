"""cosim.config.budget: a run's memory and time, estimated before anything is allocated."""

from __future__ import annotations

import math
import tracemalloc

import pytest

from cosim import config
from cosim.config import budget
from cosim.sim.kernel import Simulation


def _cfg(*sets: str) -> dict:
    return config.resolve({}, list(sets))


def test_the_tables_grow_as_n_squared_and_the_series_with_duration_over_the_sample_interval() -> None:
    a = budget.estimate(_cfg("scenario.name=grid", "scenario.n=100"))
    b = budget.estimate(_cfg("scenario.name=grid", "scenario.n=200"))
    pairs = (b.fixed_bytes - a.fixed_bytes - budget.AGENT_BYTES * 100) / (200**2 - 100**2)
    assert pairs == pytest.approx(budget.PAIR_BYTES)
    short, long = budget.estimate(_cfg("sim.duration=10")), budget.estimate(_cfg("sim.duration=40"))
    assert long.series_bytes == pytest.approx(4 * short.series_bytes, rel=1e-3)
    assert long.ticks == 40_000 and long.samples == 4001 and long.wall_s > 3 * short.wall_s
    fine = budget.estimate(_cfg("sim.duration=10", "sim.sample_interval=0.001"))
    assert fine.series_bytes == pytest.approx(10 * short.series_bytes, rel=1e-2)
    # a deployment holds a radio in every agent process and in the coordinator
    one, four = budget.estimate(_cfg()).fixed_bytes, budget.estimate(_cfg(), processes=4).fixed_bytes
    agents = budget.AGENT_BYTES * 10
    assert four - agents == pytest.approx(5 * (one - agents))


def test_links_follow_the_rule() -> None:
    assert budget.estimate(_cfg()).links == 90  # ten agents: at most 9 neighbours each
    chain = budget.estimate(_cfg("scenario.name=chain", "scenario.n=50"))
    assert chain.links == 2 * 49  # the fixed rule's links, both ways
    knn = budget.estimate(_cfg("scenario.name=grid", "scenario.n=100", "neighbours.rule=knn", "neighbours.k=3"))
    assert knn.links == 300


def test_check_refuses_beyond_the_limit_naming_the_keys() -> None:
    cfg = _cfg("scenario.name=grid", "scenario.n=400")
    est = budget.check(cfg, limit=math.inf)
    with pytest.raises(config.ConfigError, match=r"scenario.n = 400 agents .* sim.duration = 30.0 s .*"
                                                 r"sim.sample_interval = 0.01 s .* COSIM_MEMORY_LIMIT_GB"):
        budget.check(cfg, limit=est.total_bytes * 0.99)
    assert budget.check(cfg, limit=est.total_bytes * 1.01) == est


def test_memory_limit_reads_the_machine_or_the_variable(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(budget.LIMIT_ENV, raising=False)
    assert budget.memory_limit() > 0
    monkeypatch.setenv(budget.LIMIT_ENV, "2.5")
    assert budget.memory_limit() == 2.5 * 2**30
    monkeypatch.setenv(budget.LIMIT_ENV, "inf")
    assert budget.memory_limit() == math.inf
    for bad in ("0", "-3", "nan", "lots", ""):
        monkeypatch.setenv(budget.LIMIT_ENV, bad)
        with pytest.raises(config.ConfigError, match=budget.LIMIT_ENV):
            budget.memory_limit()


def test_the_constants_cover_what_the_kernel_allocates_at_the_start() -> None:
    """PAIR_BYTES per pair and AGENT_BYTES per agent must stay an upper bound of what
    building a run allocates (and not a wild one): update them with the kernel's data
    structures (tracemalloc sees numpy's buffers)."""
    Simulation(_cfg("sim.duration=0.01")).close()  # imports and compiled code loaded outside the count
    for n in (300, 600):
        cfg = _cfg("scenario.name=grid", f"scenario.n={n}", "sim.duration=0.01")
        tracemalloc.start()
        try:
            sim = Simulation(cfg)
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        sim.close()
        bound = budget.PAIR_BYTES * n**2 + budget.AGENT_BYTES * n
        assert 0.5 * bound < peak <= bound, (n, peak, bound)


def test_sizes_and_durations_read_well() -> None:
    assert budget.size(512) == "512 B" and budget.size(3 * 2**30) == "3 GiB" and budget.size(1.5 * 2**50) == "1.5 PiB"
    assert budget.duration(30) == "30 s" and budget.duration(7200) == "2 h" and budget.duration(86400 * 70) == "70 days"
