"""Loss: outage at the true distance, independent extra loss, Gilbert-Elliott bursts,
correlated fading and blackouts, each against its closed form.

Statistical checks use tolerances of 6 standard errors (a false alarm has probability
~2e-9 per check under the normal approximation); the draws are fixed by the seeds,
so the tests are deterministic anyway. Where packets of a link are correlated, the
standard error comes from the known variance inflation of the chain or from the
spread over independent links.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from radios import (
    Blackout,
    ChannelParams,
    CorrelatedFading,
    DelayModel,
    GilbertElliott,
    Radio,
    RadioParams,
    outage,
)
from radios import _kernels as K

Z = 6.0  # standard errors


def causes(radio: Radio, n_links: int, n_seq: int, distance: float,
           sender: int = 0, t0: float = 0.0, dt: float = 1e-2) -> np.ndarray:
    """Cause matrix [link, seq] of n_seq broadcasts from ``sender`` to n_links
    receivers, all at the same distance."""
    rx = np.array([r for r in range(n_links + 1) if r != sender], dtype=np.int64)
    d = np.full(rx.size, distance)
    out = np.empty((rx.size, n_seq), dtype=np.int8)
    for s in range(n_seq):
        out[:, s] = radio.decide(sender, s, t0 + s * dt, rx, d).cause
    return out


def run_lengths(lost: np.ndarray) -> np.ndarray:
    """Lengths of the runs of losses of each row that do not touch either end."""
    lengths = []
    for row in lost:
        x = np.concatenate([[0], row.astype(np.int8), [0]])
        starts = np.flatnonzero(np.diff(x) == 1)
        ends = np.flatnonzero(np.diff(x) == -1)
        keep = (starts > 0) & (ends < row.size)
        lengths.append(ends[keep] - starts[keep])
    return np.concatenate(lengths)


@pytest.mark.parametrize("distance", [50.0, 100.0, 130.0, 200.0])
def test_delivery_ratio_is_one_minus_outage(distance: float) -> None:
    """200k independent packets: sd of the ratio sqrt(p(1-p)/n) <= 1.1e-3."""
    radio = Radio(RadioParams(), seed=11, n_agents=1001)
    c = causes(radio, 1000, 200, distance)
    n = c.size
    p = float(outage(distance, ChannelParams()))
    got = float(np.mean(c == K.DELIVERED))
    assert abs(got - (1 - p)) < Z * math.sqrt(p * (1 - p) / n)
    assert set(np.unique(c)) <= {K.DELIVERED, K.OUTAGE}


def test_no_outage_model_delivers_everything() -> None:
    radio = Radio(RadioParams(outage="none"), seed=1, n_agents=101)
    assert np.all(causes(radio, 100, 50, 400.0) == K.DELIVERED)


def test_extra_loss_combines_independently() -> None:
    """Outage p and extra loss e: delivered (1-p)(1-e), and extra hits a fraction e of
    the packets outage spared. n = 3e5 independent packets."""
    e, d = 0.2, 100.0
    radio = Radio(RadioParams(extra_loss=e), seed=5, n_agents=1001)
    c = causes(radio, 1000, 300, d)
    n = c.size
    p = float(outage(d, ChannelParams()))
    q = (1 - p) * (1 - e)
    assert abs(np.mean(c == K.DELIVERED) - q) < Z * math.sqrt(q * (1 - q) / n)
    assert abs(np.mean(c == K.OUTAGE) - p) < Z * math.sqrt(p * (1 - p) / n)
    spared = c != K.OUTAGE
    m = int(spared.sum())
    assert abs(np.mean(c[spared] == K.EXTRA) - e) < Z * math.sqrt(e * (1 - e) / m)


def test_extra_loss_and_bursts_stack() -> None:
    """Outage, burst and extra loss together: delivery is the product of the three
    survival probabilities. Bursts correlate a link's packets, so the standard error
    comes from the spread of the 1000 independent links' delivery ratios."""
    ge = GilbertElliott(p_gb=0.05, p_bg=0.5)
    e, d = 0.1, 80.0
    radio = Radio(RadioParams(extra_loss=e, burst=ge), seed=8, n_agents=1001)
    c = causes(radio, 1000, 200, d)
    p = float(outage(d, ChannelParams()))
    q = (1 - ge.mean_loss) * (1 - p) * (1 - e)
    per_link = np.mean(c == K.DELIVERED, axis=1)
    se = per_link.std(ddof=1) / math.sqrt(per_link.size)
    assert se < 3e-3
    assert abs(per_link.mean() - q) < Z * se
    assert abs(np.mean(c == K.BURST) - ge.mean_loss) < Z * 2 * se


GE = GilbertElliott(p_gb=0.02, p_bg=0.2)


@pytest.fixture(scope="module")
def ge_losses() -> np.ndarray:
    radio = Radio(RadioParams(outage="none", burst=GE), seed=21, n_agents=501)
    c = causes(radio, 500, 1000, 100.0)
    assert set(np.unique(c)) <= {K.DELIVERED, K.BURST}
    return np.asarray(c == K.BURST)


def test_gilbert_elliott_stationary_loss(ge_losses: np.ndarray) -> None:
    """Loss = state (loss_good 0, loss_bad 1), so the loss rate of one link over N
    packets has variance pi(1-pi)(1+lam)/((1-lam) N), lam = 1 - p_gb - p_bg."""
    pi = GE.mean_loss
    assert pi == pytest.approx(GE.p_gb / (GE.p_gb + GE.p_bg))
    lam = 1 - GE.p_gb - GE.p_bg
    se = math.sqrt(pi * (1 - pi) * (1 + lam) / (1 - lam) / ge_losses.size)
    assert abs(ge_losses.mean() - pi) < Z * se


def test_gilbert_elliott_mean_burst_length(ge_losses: np.ndarray) -> None:
    """Bursts are geometric with mean 1/p_bg (variance (1-p_bg)/p_bg^2); ~9000
    complete bursts give sd 0.047 for the mean, and sd ~0.004 for P(length 1) = p_bg."""
    runs = run_lengths(ge_losses)
    assert runs.size > 5000
    m = GE.mean_bad_run
    assert m == pytest.approx(5.0)
    assert abs(runs.mean() - m) < Z * math.sqrt((1 - GE.p_bg) / GE.p_bg**2 / runs.size)
    p1 = float(np.mean(runs == 1))
    assert abs(p1 - GE.p_bg) < Z * math.sqrt(GE.p_bg * (1 - GE.p_bg) / runs.size)


def test_gilbert_elliott_with_partial_losses() -> None:
    """loss_good and loss_bad in (0, 1): the stationary loss is the mixture."""
    ge = GilbertElliott(p_gb=0.1, p_bg=0.3, loss_good=0.05, loss_bad=0.6)
    assert ge.mean_loss == pytest.approx(0.75 * 0.05 + 0.25 * 0.6)
    radio = Radio(RadioParams(outage="none", burst=ge), seed=2, n_agents=501)
    lost = causes(radio, 500, 400, 10.0) == K.BURST
    per_link = lost.mean(axis=1)
    se = per_link.std(ddof=1) / math.sqrt(per_link.size)
    assert se < 3e-3
    assert abs(lost.mean() - ge.mean_loss) < Z * se


@pytest.mark.parametrize(("loss", "burst"), [(0.1, 4.0), (0.5, 1.0), (0.9, 9.0), (0.01, 1.0)])
def test_gilbert_with_mean_loss(loss: float, burst: float) -> None:
    ge = GilbertElliott.with_mean_loss(loss, burst)
    assert ge.mean_loss == pytest.approx(loss)
    assert ge.mean_bad_run == pytest.approx(burst)
    assert (ge.loss_good, ge.loss_bad) == (0.0, 1.0)


def test_gilbert_with_unreachable_mean_loss_raises() -> None:
    """90 % loss in bursts of 1 packet needs P(good -> bad) = 9: impossible. Regression:
    p_gb used to be clipped to 1 silently, giving 50 % loss."""
    with pytest.raises(ValueError, match=r"burst\.mean_loss 0\.9 needs burst\.mean_burst >= 9"):
        GilbertElliott.with_mean_loss(0.9, 1.0)


def lag1_stats(lost: np.ndarray) -> tuple[float, float, int]:
    """(marginal loss, P(loss | previous packet lost), number of conditioning pairs)."""
    prev, cur = lost[:, :-1], lost[:, 1:]
    n_prev = int(prev.sum())
    return float(lost.mean()), float((prev & cur).sum() / n_prev), n_prev


@pytest.mark.parametrize("model", ["clarke", "gauss-markov"])
def test_correlated_fading_keeps_marginal_and_clusters_losses(model: str) -> None:
    """Correlated fading at 8 Hz, packets 10 ms apart (Clarke: correlation J0(2 pi 8 Hz
    10 ms) = 0.94 between successive packets; the Gauss-Markov chain: rho = 0.94)
    against independent Rayleigh draws at 100 m (P_out = 0.259), 1000 links x 400
    packets each. The marginals must
    agree with P_out to 6 standard errors (taken from the spread over the independent
    links); the correlated losses must cluster: P(loss | loss before) at least 0.2 above
    the marginal, and runs at least twice as long."""
    d = 100.0
    fading = CorrelatedFading(doppler_hz=8.0, interval_s=1e-2, model=model)  # type: ignore[arg-type]
    assert 0.9 < fading.rho < 0.95 and 0.9 < float(fading.correlation(1e-2)) < 0.95
    p = float(outage(d, ChannelParams()))
    corr = Radio(RadioParams(outage="correlated", fading=fading), seed=3, n_agents=1001)
    ind = Radio(RadioParams(), seed=3, n_agents=1001)
    lc = causes(corr, 1000, 400, d) == K.OUTAGE
    li = causes(ind, 1000, 400, d) == K.OUTAGE

    for lost in (lc, li):
        per_link = lost.mean(axis=1)
        se = per_link.std(ddof=1) / math.sqrt(per_link.size)
        assert se < 5e-3
        assert abs(lost.mean() - p) < Z * se

    m_c, cond_c, _ = lag1_stats(lc)
    _, cond_i, n_i = lag1_stats(li)
    assert cond_c > m_c + 0.2
    # independent draws: P(loss | loss before) is the marginal (binomial sd over n_i pairs)
    assert abs(cond_i - p) < Z * math.sqrt(p * (1 - p) / n_i)
    run_c, run_i = run_lengths(lc).mean(), run_lengths(li).mean()
    assert run_i == pytest.approx(1 / (1 - p), rel=0.05)  # geometric, ~1e5 runs
    assert run_c > 2 * run_i


@pytest.mark.parametrize("model", ["clarke", "gauss-markov"])
def test_static_fading_is_block_fading(model: str) -> None:
    """Doppler 0: rho = 1, the gain never changes, every packet of a link shares its fate."""
    fading = CorrelatedFading(doppler_hz=0.0, model=model)  # type: ignore[arg-type]
    assert fading.rho == 1.0
    radio = Radio(RadioParams(outage="correlated", fading=fading), seed=4, n_agents=201)
    lost = causes(radio, 200, 30, 120.0) == K.OUTAGE
    assert np.all(lost == lost[:, :1])
    assert 0 < lost[:, 0].sum() < 200


def test_blackouts_drop_exactly_the_windowed_packets() -> None:
    """A link blackout (both directions) and an agent blackout (all its links), with
    [start, end) windows; nothing else is lost (outage off)."""
    bl = (Blackout(0.1, 0.2, link=(0, 1)), Blackout(0.5, 0.6, agent=3))
    radio = Radio(RadioParams(outage="none", blackouts=bl), seed=0, n_agents=5)
    everyone = np.arange(5, dtype=np.int64)
    n_lost = 0
    for seq in range(100):
        t = seq * 0.01  # 0.1, 0.2, 0.5 and 0.6 are hit exactly (up to rounding)
        t = round(t, 10)
        for s in range(5):
            rx = everyone[everyone != s]
            fate = radio.decide(s, seq, t, rx, np.full(rx.size, 30.0))
            for r, c in zip(rx, fate.cause, strict=True):
                expect = (0.1 <= t < 0.2 and {s, int(r)} == {0, 1}) or (
                    0.5 <= t < 0.6 and 3 in (s, int(r)))
                assert c == (K.BLACKOUT if expect else K.DELIVERED), (s, int(r), t)
                n_lost += bool(expect)
    # link (0, 1): 10 ticks x 2 directions; agent 3: 10 ticks x 8 directed links
    assert n_lost == 10 * 2 + 10 * 8


def test_blackout_wins_over_other_causes() -> None:
    """Causes are reported in order: blackout, burst, outage, extra."""
    bl = (Blackout(0.0, 1.0, agent=0),)
    ge = GilbertElliott(p_gb=1.0, p_bg=0.0)  # always bad
    radio = Radio(RadioParams(blackouts=bl, burst=ge, extra_loss=1.0), seed=0, n_agents=3)
    rx = np.array([1, 2], dtype=np.int64)
    assert np.all(radio.decide(0, 0, 0.5, rx, np.array([400.0, 400.0])).cause == K.BLACKOUT)
    assert np.all(radio.decide(0, 1, 1.5, rx, np.array([400.0, 400.0])).cause == K.BURST)
    radio2 = Radio(RadioParams(extra_loss=1.0), seed=0, n_agents=3)
    c = radio2.decide(0, 0, 0.0, rx, np.array([1.0, 449.0])).cause
    assert c.tolist() == [K.EXTRA, K.OUTAGE]


MEMORY = RadioParams(
    burst=GilbertElliott(p_gb=0.1, p_bg=0.3),
    outage="correlated",
    fading=CorrelatedFading(doppler_hz=5.0, interval_s=1e-2),
    extra_loss=0.1,
    delay=DelayModel("uniform", latency=1e-3, jitter=5e-3),
    fifo=False,
)


@pytest.mark.parametrize("model", ["clarke", "gauss-markov"])
def test_beyond_order_evaluation_gives_the_in_order_fate(model: str) -> None:
    """Asking seq 5 then seq 2 (and any other order) gives what in-order evaluation gives,
    with the memoryful models (bursts, correlated fading of either model) on."""
    params = replace(MEMORY, fading=CorrelatedFading(doppler_hz=5.0, interval_s=1e-2, model=model))  # type: ignore[arg-type]
    n, n_seq = 6, 40
    rx = np.arange(1, n, dtype=np.int64)
    dist = np.linspace(60.0, 140.0, rx.size)

    ref = Radio(params, seed=77, n_agents=n)
    want = {s: ref.decide(0, s, s * 0.01, rx, dist) for s in range(n_seq)}
    assert len({tuple(f.cause) for f in want.values()}) > 3  # the fates do vary

    other = Radio(params, seed=77, n_agents=n)
    order = [5, 2, 39, 0, 1, 3, 4, 20, 6, *range(7, 20), *range(21, 39), 2, 5]
    for s in order:
        got = other.decide(0, s, s * 0.01, rx, dist)
        np.testing.assert_array_equal(got.cause, want[s].cause)
        np.testing.assert_array_equal(got.arrival, want[s].arrival)


def test_memory_is_per_link() -> None:
    """Two links of the same sender evolve independently: their burst states differ."""
    radio = Radio(RadioParams(outage="none", burst=GilbertElliott(0.05, 0.1)), seed=9,
                  n_agents=3)
    rx = np.array([1, 2], dtype=np.int64)
    lost = np.array([radio.decide(0, s, 0.0, rx, np.ones(2)).cause for s in range(3000)])
    a, b = lost[:, 0] == K.BURST, lost[:, 1] == K.BURST
    assert a.any() and b.any() and not np.array_equal(a, b)
