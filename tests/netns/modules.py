"""The experiment scripts these tests drive, loaded as modules."""

from __future__ import annotations

from tests.radios.experiment_module import load

netns_deploy = load("experiments/deploy/netns_deploy.py", "netns_deploy")
bench_barrier = load("experiments/bench/bench_barrier.py", "bench_barrier")
