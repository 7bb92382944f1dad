"""Property tests: order and batching independence, estimator convergence, FIFO order."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from radios import (
    Blackout,
    CorrelatedFading,
    DelayModel,
    GilbertElliott,
    Radio,
    RadioParams,
    rng,
)
from radios import _kernels as K
from radios.estimators import EstimatorParams
from radios.rng import Stream

CONFIGS: dict[str, RadioParams] = {
    "rayleigh": RadioParams(extra_loss=0.1, delay=DelayModel("uniform", 1e-3, 2e-2), fifo=False),
    "burst+correlated": RadioParams(
        outage="correlated",
        fading=CorrelatedFading(doppler_hz=5.0, interval_s=1e-2),
        burst=GilbertElliott(p_gb=0.1, p_bg=0.3, loss_good=0.02, loss_bad=0.8),
        extra_loss=0.05,
        delay=DelayModel("normal", 1e-3, 3e-2, jitter_mean=1e-2, jitter_std=8e-3),
        fifo=False,
    ),
    "burst+gauss-markov": RadioParams(
        outage="correlated",
        fading=CorrelatedFading(doppler_hz=5.0, interval_s=1e-2, model="gauss-markov"),
        burst=GilbertElliott(p_gb=0.1, p_bg=0.3, loss_good=0.02, loss_bad=0.8),
        extra_loss=0.05,
        fifo=False,
    ),
    "burst+blackout": RadioParams(
        burst=GilbertElliott.with_mean_loss(0.2, 3.0),
        blackouts=(Blackout(0.05, 0.12, agent=1), Blackout(0.0, 0.03, link=(0, 2))),
        delay=DelayModel("exponential", 2e-3, 5e-2, jitter_mean=1e-2),
        fifo=False,
    ),
}


@settings(max_examples=30, deadline=None)
@given(
    config=st.sampled_from(sorted(CONFIGS)),
    seed=st.integers(0, 2**62),
    n_agents=st.integers(2, 5),
    n_seq=st.integers(1, 14),
    layout=st.integers(0, 2**32 - 1),
    fresh=st.booleans(),
)
def test_fate_does_not_depend_on_order_or_batching(
    config: str, seed: int, n_agents: int, n_seq: int, layout: int, fresh: bool
) -> None:
    """Deciding each broadcast for random subsets of its receivers, in a random global
    order (and, if ``fresh``, each subset on a new Radio instance) gives exactly the
    causes and arrival times of the canonical in-order evaluation."""
    p = CONFIGS[config]
    r = np.random.default_rng(layout)
    dist = r.uniform(10.0, 220.0, size=(n_agents, n_agents, n_seq))

    def t_send(s: int, seq: int) -> float:
        return seq * 0.01 + s * 1e-4

    ref = Radio(p, seed, n_agents)
    want: dict[tuple[int, int, int], tuple[int, float]] = {}
    for seq in range(n_seq):
        for s in range(n_agents):
            rx = np.array([x for x in range(n_agents) if x != s], dtype=np.int64)
            f = ref.decide(s, seq, t_send(s, seq), rx, dist[s, rx, seq])
            for k, x in enumerate(rx):
                want[s, int(x), seq] = (int(f.cause[k]), float(f.arrival[k]))

    tasks = []
    for seq in range(n_seq):
        for s in range(n_agents):
            rx = r.permutation([x for x in range(n_agents) if x != s])
            cuts = np.sort(r.choice(np.arange(1, rx.size), size=r.integers(0, rx.size),
                                    replace=False)) if rx.size > 1 else []
            tasks += [(s, seq, part) for part in np.split(rx, cuts) if part.size]
    r.shuffle(tasks)  # type: ignore[arg-type]

    radio = Radio(p, seed, n_agents)
    for s, seq, part in tasks:
        rx = np.asarray(part, dtype=np.int64)
        rad = Radio(p, seed, n_agents) if fresh else radio
        f = rad.decide(s, seq, t_send(s, seq), rx, dist[s, rx, seq])
        for k, x in enumerate(rx):
            assert (int(f.cause[k]), float(f.arrival[k])) == want[s, int(x), seq]


@settings(max_examples=30, deadline=None)
@given(
    config=st.sampled_from(sorted(CONFIGS)),
    seed=st.integers(0, 2**62),
    n_agents=st.integers(2, 5),
    n_seq=st.integers(1, 12),
    layout=st.integers(0, 2**32 - 1),
    fifo=st.booleans(),
)
def test_decide_pairs_equals_decide(
    config: str, seed: int, n_agents: int, n_seq: int, layout: int, fifo: bool
) -> None:
    """Radio.decide_pairs over batches of (packet, receiver) pairs mixing many broadcasts
    gives the fates Radio.decide gives one broadcast at a time. With FIFO off the pairs
    come in any order; with FIFO on, each link's packets in sequence order (its
    documented contract), interleaved at random across links."""
    p = replace(CONFIGS[config], fifo=fifo)
    r = np.random.default_rng(layout)
    dist = r.uniform(10.0, 220.0, size=(n_agents, n_agents, n_seq))
    ref = Radio(p, seed, n_agents)
    want = {}
    for seq in range(n_seq):
        for s in range(n_agents):
            rx = np.array([x for x in range(n_agents) if x != s], dtype=np.int64)
            f = ref.decide(s, seq, seq * 0.01 + s * 1e-4, rx, dist[s, rx, seq])
            for k, x in enumerate(rx):
                want[s, int(x), seq] = (int(f.cause[k]), float(f.arrival[k]))
    keys = list(want)
    if fifo:  # random interleaving of the links, each link in sequence order
        links = {(s, x): list(range(n_seq)) for s, x, _ in keys}
        order = []
        while links:
            lk = list(links)[int(r.integers(len(links)))]
            order.append((*lk, links[lk].pop(0)))
            if not links[lk]:
                del links[lk]
        keys = order
    else:
        keys = [keys[i] for i in r.permutation(len(keys))]
    radio = Radio(p, seed, n_agents)
    cuts = np.sort(r.choice(np.arange(1, len(keys)), size=min(5, len(keys) - 1),
                            replace=False)) if len(keys) > 1 else []
    for batch in np.split(np.array(keys, dtype=np.int64), cuts):
        s, x, q = batch[:, 0], batch[:, 1], batch[:, 2]
        f = radio.decide_pairs(s, q, q * 0.01 + s * 1e-4, x, dist[s, x, q])
        for k in range(batch.shape[0]):
            key = (int(s[k]), int(x[k]), int(q[k]))
            assert (int(f.cause[k]), float(f.arrival[k])) == want[key]


def bernoulli_losses(p: float, n: int, seed: int) -> np.ndarray:
    """1 = received, 0 = missed, with P(missed) = p, from the counter-based generator."""
    u = rng.uniform(seed, 0, 1, np.arange(n), Stream.OUTAGE)
    return (u >= p).astype(np.float64)


KIND_PARAMS = st.one_of(
    st.builds(EstimatorParams, kind=st.just("raw")),
    st.builds(EstimatorParams, kind=st.just("ewma"), alpha=st.floats(0.02, 0.2)),
    st.builds(EstimatorParams, kind=st.just("window"), window=st.integers(5, 100)),
    st.builds(EstimatorParams, kind=st.just("beta"), forgetting=st.floats(0.8, 0.98),
              prior_success=st.floats(0.5, 5.0), prior_loss=st.floats(0.0, 5.0)),
)


def memory(ep: EstimatorParams) -> float:
    """Correlation time of the estimate, samples (0 for the raw indicator)."""
    return {"raw": 0.0, "ewma": 1 / ep.alpha, "window": float(ep.window),
            "beta": 1 / (1 - ep.forgetting)}[ep.kind]


# statistical: a fixed set of examples, so that a run is reproducible bit for bit
@settings(max_examples=24, deadline=None, derandomize=True)
@given(ep=KIND_PARAMS, p=st.floats(0.05, 0.95), seed=st.integers(0, 2**40))
def test_estimators_converge_to_the_true_loss(ep: EstimatorParams, p: float, seed: int) -> None:
    """Stationary Bernoulli input with loss p. After a burn-in of 30 memory lengths (the
    initial condition has decayed by e^-30):

    * the time average of the estimate is p: every kind has unit DC gain, so its standard
      error is that of the plain sample mean, sqrt(p(1-p)/n) (6 sd allowed, plus the
      edge effect memory/n);
    * the spread of the estimate is variance_factor * p(1-p): for an estimate with
      correlation time tau the sample variance has a relative sd of about
      sqrt(2 (2 tau + 1)/n) (Bartlett), plus the excess kurtosis of the Bernoulli
      input for the raw indicator; 6 sd allowed, plus the second-order term of the
      mean's own error, (6 sd of the mean)^2 (all that is left for raw at p = 1/2,
      where the first-order term vanishes).

    Over 400 trials offline the largest deviations were 3.1 sd (mean) and 2.8 sd
    (variance), as for normal errors.
    """
    est = ep.make()
    tau = memory(ep)
    burn = int(30 * tau) + 1
    n = 12_000
    x = bernoulli_losses(p, burn + n, seed)
    vals = np.empty(n)
    for k, xk in enumerate(x):
        est.update(float(xk), 0.01 * k)
        if k >= burn:
            vals[k - burn] = est.value
    assert est.n == burn + n
    assert est.t_sample == 0.01 * (burn + n - 1)  # a sample refers to its send time
    assert np.all((vals >= 0.0) & (vals <= 1.0))

    q = p * (1 - p)
    assert abs(vals.mean() - p) < 6 * math.sqrt(q / n) + 2 * tau / n

    var_true = ep.variance_factor() * q
    if ep.kind == "raw":
        mu4 = q * (1 - 3 * q)
        rel_sd = math.sqrt((mu4 - q * q) / n) / q
    else:
        rel_sd = math.sqrt(2 * (2 * tau + 1) / n)
    assert abs(vals.var() / var_true - 1) < 6 * rel_sd + 36 * q / n / var_true


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**62),
    jitter=st.floats(5e-3, 0.5),
    interval=st.floats(1e-3, 2e-2),
    extra=st.floats(0.0, 0.6),
    kind=st.sampled_from(["uniform", "exponential", "normal"]),
)
def test_fifo_links_never_reorder(
    seed: int, jitter: float, interval: float, extra: float, kind: str
) -> None:
    """On a FIFO link, delivered packets arrive in sequence order, each no earlier than
    its own sampled delay allows and exactly when the later of that and the previous
    arrival of the link is."""
    dm = {
        "uniform": DelayModel("uniform", 1e-3, jitter),
        "exponential": DelayModel("exponential", 1e-3, jitter, jitter_mean=jitter / 3),
        "normal": DelayModel("normal", 1e-3, jitter, jitter_mean=jitter / 2,
                             jitter_std=jitter / 4),
    }[kind]
    n, n_seq = 5, 200
    fifo = Radio(RadioParams(extra_loss=extra, delay=dm, fifo=True), seed, n)
    free = Radio(RadioParams(extra_loss=extra, delay=dm, fifo=False), seed, n)
    rx = np.arange(1, n, dtype=np.int64)
    d = np.array([40.0, 80.0, 120.0, 160.0])
    arr = np.full((n_seq, rx.size), np.nan)
    own = np.full((n_seq, rx.size), np.nan)
    for seq in range(n_seq):
        t = seq * interval
        f, g = fifo.decide(0, seq, t, rx, d), free.decide(0, seq, t, rx, d)
        np.testing.assert_array_equal(f.cause, g.cause)  # FIFO changes timing only
        arr[seq, f.delivered] = f.arrival[f.delivered]
        own[seq, g.delivered] = g.arrival[g.delivered]
    reordered = 0
    for k in range(rx.size):
        ok = ~np.isnan(arr[:, k])
        a, o = arr[ok, k], own[ok, k]
        assert np.all(np.diff(a) >= 0.0)
        assert np.all(a >= o)
        np.testing.assert_array_equal(a, np.maximum.accumulate(o))
        reordered += int(np.sum(np.diff(o) < 0))
    if jitter > 10 * interval and extra < 0.5:
        assert reordered > 0  # without FIFO these links would have reordered


def test_fifo_holds_back_behind_the_previous_delivered_packet() -> None:
    """A hand-made case: constant latency would never reorder, but a uniform jitter much
    larger than the interval does, and FIFO turns it into holding."""
    dm = DelayModel("uniform", 0.0, 1.0)
    radio = Radio(RadioParams(outage="none", delay=dm, fifo=True), seed=1, n_agents=2)
    rx = np.array([1], dtype=np.int64)
    arrivals = [float(radio.decide(0, s, s * 1e-3, rx, np.array([10.0])).arrival[0])
                for s in range(100)]
    assert arrivals == sorted(arrivals)
    own = [s * 1e-3 + float(dm.sample(rng.uniform(1, 0, 1, s, Stream.DELAY)))
           for s in range(100)]
    held = sum(a > o for a, o in zip(arrivals, own, strict=True))
    assert held > 50  # most packets wait behind an earlier, slower one
    assert K.DELIVERED == 0
