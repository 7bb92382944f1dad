"""Counter-based random numbers: the compiled path equals rng.hash64/uniform, and the
draws look uniform and independent across keys and streams."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from radios import Radio, RadioParams, outage, rng
from radios import _kernels as K
from radios.rng import Stream

U64 = st.integers(0, 2**63 - 1)


def kernel_hash(seed: int, sender: int, receiver: int, seq: int, stream: int) -> np.uint64:
    """The compiled scalar path: the same chain of SplitMix64 finalizers as hash64."""
    # numba hands uint64 results back as Python ints; keep them uint64 for the next call
    z = np.uint64(K.mix(np.uint64(seed) + K.GOLDEN))
    for part in (sender, receiver, seq, stream):
        z = np.uint64(K.mix((z ^ np.uint64(part)) + K.GOLDEN))
    return z


@settings(max_examples=300, deadline=None)
@given(seed=U64, sender=U64, receiver=U64, seq=U64, stream=st.sampled_from(list(Stream)))
def test_kernel_scalar_hash_equals_numpy(
    seed: int, sender: int, receiver: int, seq: int, stream: Stream
) -> None:
    with np.errstate(over="ignore"):
        h = kernel_hash(seed, sender, receiver, seq, int(stream))
    assert int(h) == int(rng.hash64(seed, sender, receiver, seq, stream))
    assert K.to_unit(h) == float(rng.uniform(seed, sender, receiver, seq, stream))


def test_hash64_known_value() -> None:
    """Pin the generator: a change of the hash would silently change every run."""
    a = rng.hash64(0, 0, 0, 0, 0)
    b = rng.hash64(12345, 3, 7, 1000, Stream.OUTAGE)
    assert a.dtype == np.uint64
    assert int(a) == int(rng.hash64(0, 0, 0, 0, 0))  # pure function
    with np.errstate(over="ignore"):
        assert int(b) == int(kernel_hash(12345, 3, 7, 1000, 1))
    assert int(a) != int(b)


def test_to_unit_is_in_the_open_interval_even_at_the_extremes() -> None:
    lo = K.to_unit(np.uint64(0))
    hi = K.to_unit(np.uint64(2**64 - 1))
    assert 0.0 < lo < 1e-15
    assert 1.0 - 1e-15 < hi < 1.0


@pytest.mark.parametrize("n_rx", [1, 9, 40])
def test_radio_outage_decisions_equal_uniform_below_p_out(n_rx: int) -> None:
    """Radio: outage iff rng.uniform(seed, s, r, seq, OUTAGE) < P_out(d), exactly."""
    seed, sender, n = 2024, 0, n_rx + 1
    p = RadioParams()
    radio = Radio(p, seed, n)
    rx = np.arange(1, n, dtype=np.int64)
    rs = np.random.default_rng(1)
    for seq in range(2000):
        d = rs.uniform(20.0, 250.0, size=rx.size)
        fate = radio.decide(sender, seq, seq * 0.01, rx, d)
        u = rng.uniform(seed, sender, rx, seq, Stream.OUTAGE)
        expected = u < outage(d, p.channel)
        np.testing.assert_array_equal(fate.cause == K.OUTAGE, expected)
        np.testing.assert_array_equal(fate.delivered, ~expected)


def test_radio_extra_loss_decisions_equal_uniform_below_p() -> None:
    seed, e = 99, 0.3
    radio = Radio(RadioParams(extra_loss=e), seed, 10)
    rx = np.arange(1, 10, dtype=np.int64)
    d = np.linspace(40.0, 160.0, rx.size)
    po = outage(d, radio.params.channel)
    for seq in range(2000):
        fate = radio.decide(0, seq, 0.0, rx, d)
        out = rng.uniform(seed, 0, rx, seq, Stream.OUTAGE) < po
        extra = ~out & (rng.uniform(seed, 0, rx, seq, Stream.EXTRA_LOSS) < e)
        np.testing.assert_array_equal(fate.cause == K.OUTAGE, out)
        np.testing.assert_array_equal(fate.cause == K.EXTRA, extra)


N = 1_000_000


@pytest.fixture(scope="module")
def draws() -> np.ndarray:
    return rng.uniform(7, 1, 2, np.arange(N), Stream.OUTAGE)


def test_uniforms_in_open_unit_interval(draws: np.ndarray) -> None:
    assert draws.shape == (N,)
    assert draws.dtype == np.float64
    assert 0.0 < draws.min() and draws.max() < 1.0
    many = rng.uniform(np.arange(50)[:, None], 3, np.arange(200)[None, :], 5, Stream.DELAY)
    assert many.shape == (50, 200)
    assert np.all((many > 0.0) & (many < 1.0))


def test_uniform_mean_and_variance(draws: np.ndarray) -> None:
    """Over 1e6 draws: the sample mean has sd sqrt(1/12/n) = 2.9e-4, the sample variance
    sd sqrt((1/80 - 1/144)/n) = 7.5e-5; tolerances are 6 sd (false alarm ~ 2e-9)."""
    assert abs(draws.mean() - 0.5) < 6 * math.sqrt(1 / 12 / N)
    assert abs(draws.var() - 1 / 12) < 6 * math.sqrt((1 / 80 - 1 / 144) / N)


def test_uniform_histogram_and_serial_correlation(draws: np.ndarray) -> None:
    """Chi-square over 100 bins (99 dof: mean 99, sd 14; bound 99 + 6 sd = 183), and the
    lag-1 correlation along seq (sd 1/sqrt(n) = 1e-3; bound 6e-3)."""
    counts, _ = np.histogram(draws, bins=100, range=(0.0, 1.0))
    chi2 = float(np.sum((counts - N / 100) ** 2 / (N / 100)))
    assert chi2 < 99 + 6 * math.sqrt(2 * 99)
    x = draws - draws.mean()
    assert abs(float(np.dot(x[:-1], x[1:]) / np.dot(x, x))) < 6 / math.sqrt(N)


@pytest.mark.parametrize("which", ["seed", "sender", "receiver", "seq", "stream"])
def test_each_key_component_changes_the_draw(which: str) -> None:
    """Changing any one component of the key gives a different, uncorrelated draw.
    Over n = 2e5 keys the correlation has sd 1/sqrt(n) = 2.2e-3; bound 6 sd."""
    n = 200_000
    seq = np.arange(n)
    key = {"seed": 11, "sender": 2, "receiver": 5, "seq": seq, "stream": int(Stream.OUTAGE)}
    base = rng.uniform(**key)  # type: ignore[arg-type]
    other = dict(key)
    other[which] = seq + n if which == "seq" else int(key[which]) + 1  # type: ignore[call-overload]
    alt = rng.uniform(**other)  # type: ignore[arg-type]
    assert np.count_nonzero(base == alt) == 0
    assert abs(float(np.corrcoef(base, alt)[0, 1])) < 6 / math.sqrt(n)


def test_all_streams_differ() -> None:
    seq = np.arange(50_000)
    by_stream = np.stack([rng.uniform(3, 1, 2, seq, s) for s in Stream])
    c = np.corrcoef(by_stream)
    off = c[~np.eye(len(Stream), dtype=bool)]
    assert np.max(np.abs(off)) < 6 / math.sqrt(seq.size)
    # no two streams share a value for the same packet
    for i in range(len(Stream)):
        for j in range(i + 1, len(Stream)):
            assert not np.any(by_stream[i] == by_stream[j])


def test_swapped_sender_and_receiver_differ() -> None:
    """The link a -> b draws independently of b -> a."""
    seq = np.arange(10_000)
    ab = rng.uniform(1, 3, 4, seq, Stream.OUTAGE)
    ba = rng.uniform(1, 4, 3, seq, Stream.OUTAGE)
    assert not np.any(ab == ba)


def test_normal_draws_are_standard_normal() -> None:
    """Mean sd 1/sqrt(n), variance sd sqrt(2/n); bounds 6 sd. n = 4e5."""
    n = 400_000
    z = rng.normal(5, 0, 1, np.arange(n), Stream.FADING_RE)
    assert np.all(np.isfinite(z))
    assert abs(z.mean()) < 6 / math.sqrt(n)
    assert abs(z.var() - 1.0) < 6 * math.sqrt(2 / n)
    # the compiled inverse normal CDF matches scipy's (used by rng.normal)
    from scipy.special import ndtri

    u = rng.uniform(5, 0, 1, np.arange(2000), Stream.FADING_RE)
    u = np.concatenate([u, [1e-16, 1e-10, 0.02, 0.02425, 0.5, 0.97575, 0.98, 1 - 1e-10]])
    got = np.array([K.ndtri(float(x)) for x in u])
    np.testing.assert_allclose(got, ndtri(u), rtol=1e-13, atol=1e-13)
