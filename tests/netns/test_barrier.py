"""The plain zenoh barrier of ``experiments/bench/bench_barrier.py``, run as the library
function another benchmark calls: both layouts complete, a process that passed a step
without another's message of it would fail the run, bad arguments are refused."""

from __future__ import annotations

import pytest

from tests.netns.modules import bench_barrier as B


@pytest.mark.parametrize("mode", B.MODES)
def test_the_barrier_runs_in_both_layouts(mode: str) -> None:
    r = B.barrier(3, 200, mode=mode, warmup=20, payload=64)
    assert (r.n, r.mode, r.steps) == (3, mode, 200)
    assert r.wall_s > 0 and r.steps_per_s == pytest.approx(200 / r.wall_s)
    assert r.rtf_1ms == pytest.approx(r.steps_per_s / 1000)


@pytest.mark.parametrize("kwargs", [{"n": 1}, {"n": 2, "steps": 0}, {"n": 2, "payload": 8},
                                    {"n": 2, "mode": "client"}, {"n": 2, "warmup": -1}])
def test_bad_arguments_are_refused(kwargs: dict[str, object]) -> None:
    with pytest.raises(ValueError, match="barrier needs"):
        B.barrier(**kwargs)  # type: ignore[arg-type]


def test_a_process_that_fails_fails_the_barrier() -> None:
    with pytest.raises(RuntimeError, match=r"failed|did not finish"):
        B.barrier(2, 100, mode="peer", warmup=0, timeout_s=0.0)
