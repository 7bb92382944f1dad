"""pytest-benchmark of the radio's per-packet decisions (run with ``pytest -m bench``).

The workloads are those of ``experiments/bench/bench_radio.py``: one broadcast of the
paper's ten agents to its nine receivers per ``Radio.decide`` call.
"""

from __future__ import annotations

from typing import Any

import pytest

from tests.radios.experiment_module import load

pytestmark = pytest.mark.bench

CALLS = 2000  #: broadcasts per timed round


B = load("experiments/bench/bench_radio.py", "bench_radio")


@pytest.mark.parametrize("case", [c for c in B.CASES if c not in B.REFERENCE])
def test_decisions_per_second(benchmark: Any, case: str) -> None:
    w = B.Workload(B.CASES[case])
    w.run(200)  # compile / load the numba cache, fill the per-link state
    calls = CALLS
    benchmark.pedantic(w.run, args=(calls,), rounds=10, iterations=1, warmup_rounds=1)
    best = calls * w.fanout / benchmark.stats.stats.min
    benchmark.extra_info["decisions_per_s"] = best
    benchmark.extra_info["fanout"] = w.fanout
    # the radio still does its job while being timed: delivery as the outage model says
    assert 0.3 < w.delivered_ratio(500) < 1.0
    if case == B.DEFAULT_CASE:
        assert best >= B.TARGET, f"{best:,.0f} decisions/s < {B.TARGET:,.0f}"
