"""PettingZoo's own checks on the environment: the parallel API, seeding, rendering."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pytest

from tests.env.conftest import RANDOM, SHORT, SKIP

pytestmark = SKIP


@pytest.mark.parametrize("action", ["velocity", "rhat_bias"])
def test_parallel_api(action: str) -> None:
    from pettingzoo.test import parallel_api_test

    from cosim import env

    e = env.parallel_env(sets=SHORT, action=action, ticks_per_step=5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the test reports what it finds wrong as warnings
        parallel_api_test(e, num_cycles=1000)  # 10 steps: to the horizon, where every agent is truncated
    assert e.agents == [] and e.sim is not None and e.sim.complete


@pytest.mark.parametrize("action", ["velocity", "rhat_bias"])
def test_parallel_seed(action: str) -> None:
    from pettingzoo.test import parallel_seed_test

    from cosim import env

    parallel_seed_test(lambda: env.parallel_env(sets=RANDOM, action=action, ticks_per_step=5), num_cycles=100)


def test_render() -> None:
    """render_test steps the environment through PettingZoo's AEC wrapper and checks each
    rgb_array frame. It first builds one with render_mode="human" only to read the modes
    the metadata lists; "human" is not one of them, so that probe gets no render mode."""
    from pettingzoo.test import render_test
    from pettingzoo.utils.conversions import parallel_to_aec

    from cosim import env
    from cosim.env.parallel import RENDER_MODES

    def env_fn(render_mode: str | None = None) -> Any:
        mode = render_mode if render_mode in RENDER_MODES else None
        return parallel_to_aec(env.parallel_env(sets=SHORT, ticks_per_step=5, render_mode=mode))

    render_test(env_fn, custom_tests={"rgb_array": lambda img: img.shape == (400, 480, 3)})


def test_a_frame_shows_the_formation() -> None:
    """The frame is not blank: the agents' blue dots and coloured links are drawn, and it
    changes as they move."""
    from cosim import env

    e = env.parallel_env(sets=SHORT, action="velocity", ticks_per_step=25, render_mode="rgb_array")
    e.reset(seed=1)
    first = e.render()
    e.step({a: np.array([20.0, 20.0 if a == "agent_9" else 0.0]) for a in e.agents})
    second = e.render()
    assert first is not None and second is not None
    blue = (np.abs(first.astype(int) - (31, 119, 180)).sum(axis=2) < 40).sum()  # matplotlib's tab:blue
    assert blue > 50
    assert not np.array_equal(first, second)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.parallel_env(sets=SHORT).render() is None  # no render mode: nothing drawn
