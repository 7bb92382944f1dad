"""``radio.mac.send_jitter_us``: each frame is offered to the MAC a keyed draw after its
beacon's tick, below the jitter (uniform), the same in every process; 0 keeps the grid."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from cosim import config
from cosim.config import ConfigError, build
from cosim.model.beacon import WIDTH, Col
from cosim.sim.kernel import Simulation
from radios.kernels import send_jitter_ns

SETS = ["sim.duration=0.01", 'radio.mac.preset="wifi-adhoc"', 'radio.mac.profile="802.11g-adhoc"']


def _offer_times(jitter_us: float, ticks: int = 40) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every agent's beacon at each of ``ticks`` ticks offered to the MAC of a run with the
    jitter: the frames' (sender, seq, tick, offer time in ns)."""
    cfg = config.resolve({}, [*SETS, f"radio.mac.send_jitter_us={jitter_us}"])
    acc = Simulation(cfg).medium.access
    assert acc is not None
    n, dt = acc.n, acc.dt
    rows = np.zeros((n * ticks, WIDTH))
    for t in range(ticks):
        for i in range(n):
            r = rows[t * n + i]
            r[Col.SENDER] = r[Col.ORIGIN] = i
            r[[Col.SEQ, Col.TICK, Col.T_SEND]] = t, t, t * dt
            r[[Col.X, Col.Y]] = r[[Col.TX, Col.TY]] = (40.0 * i, 0.0)
    acc.offer(rows, 0, ticks, np.ones(n, dtype=bool), {})
    tr = acc.mac.advance(1.0)  # long after the last frame: every frame final
    t_ns = np.round(tr.t_offer * 1e9).astype(np.int64)
    return tr.sender, tr.seq, tr.seq * round(dt * 1e9), t_ns


def test_no_jitter_offers_at_the_tick() -> None:
    _, _, tick_ns, t_ns = _offer_times(0.0)
    assert np.array_equal(t_ns, tick_ns)


def test_the_jitter_is_the_keyed_draw_below_its_bound_and_uniform() -> None:
    """Offer time - tick time = send_jitter_ns(seed, sender, seq, J), in [0, J); over 400
    frames the offsets are uniform on [0, J) (Kolmogorov-Smirnov, p > 1e-4: a false alarm
    one run in 10,000 for a correct draw, and the draws are a fixed function of the seed)."""
    snd, seq, tick_ns, t_ns = _offer_times(700.0)
    off = t_ns - tick_ns
    seed = int(config.resolve({}, SETS)["run"]["seed"])
    want = np.array([send_jitter_ns(seed, int(s), int(q), 700_000) for s, q in zip(snd, seq, strict=True)])
    assert np.array_equal(off, want)
    assert off.min() >= 0 and off.max() < 700_000 and np.unique(off).size > 390
    assert stats.kstest(off / 700_000, "uniform").pvalue > 1e-4


def test_the_draw_is_keyed_by_seed_sender_and_seq() -> None:
    a = send_jitter_ns(1, 3, 5, 10**6)
    assert a == send_jitter_ns(1, 3, 5, 10**6)
    assert len({a, send_jitter_ns(2, 3, 5, 10**6), send_jitter_ns(1, 4, 5, 10**6), send_jitter_ns(1, 3, 6, 10**6)}) == 4
    assert send_jitter_ns(1, 3, 5, 0) == 0


def test_a_jitter_of_a_tick_or_more_is_refused_naming_the_key() -> None:
    with pytest.raises(ConfigError, match=r"radio\.mac\.send_jitter_us = 1000.* below a tick"):
        build.validate(config.resolve({}, [*SETS, "radio.mac.send_jitter_us=1000"]))
