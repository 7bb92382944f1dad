"""PettingZoo's own checks on the environment: the parallel API, seeding, rendering."""

from __future__ import annotations

import warnings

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
    """PettingZoo's render_test called as a user calls it, with the environment's AEC
    constructor: it builds one with render_mode="human" (this machine has no display, so
    its frames are drawn off screen, said once at construction), then one for each mode
    the metadata lists, steps each and checks what render() gives (None in human mode)."""
    import matplotlib

    matplotlib.use("Agg")  # as on a machine without a display (this one has none)
    from pettingzoo.test import render_test

    from cosim import env

    with pytest.warns(UserWarning, match="render_mode='human' has no window"):
        render_test(env.env, custom_tests={"rgb_array": lambda img: img.shape == (400, 480, 3)})


def test_human_mode_draws_every_step() -> None:
    """human: reset and every step draw the formation (off screen here), render() too, and
    all of them give None."""
    import matplotlib

    matplotlib.use("Agg")
    from cosim import env

    with pytest.warns(UserWarning, match="no window"):
        e = env.parallel_env(sets=SHORT, ticks_per_step=25, render_mode="human")
    e.reset(seed=1)
    assert e._renderer is not None and "t =   0.000 s" in e._renderer.stamp.get_text()
    e.step({a: np.zeros(2) for a in e.agents})
    assert "t =   0.025 s" in e._renderer.stamp.get_text()
    assert e.render() is None
    e.close()
    assert e._renderer is None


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
