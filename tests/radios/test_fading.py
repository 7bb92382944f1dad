"""Clarke fading (radios.fading): autocorrelation J0(2 pi f_D tau) at any lag in seconds
whatever the beacon rate, |h|^2 ~ Exp(1) at every instant and on every link, the outage
probability P_out(r), reciprocity, and the received SNR read from the same gain.

Statistical checks allow 6 standard errors (a false alarm has probability ~2e-9 per
check under the normal approximation; the draws are fixed by the seeds, so the tests
are deterministic anyway). Samples of one link are correlated, so standard errors
come from the spread over independent links, unless stated.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, stats
from scipy.special import j0

from radios import ChannelParams, CorrelatedFading, Radio, RadioParams, outage, r_x_from_zeta
from radios import _fading_kernel as FK
from radios import _kernels as K
from radios.fading import MAP_INTERVALS, FadingField, gaussian_map

Z = 6.0
F_D = 8.0  #: Hz, 1 m/s at 2.4 GHz


def clarke(interval_s: float = 1e-3) -> CorrelatedFading:
    """What ``cosim`` builds for ``radio.outage = "correlated"`` at a beacon interval."""
    return CorrelatedFading(F_D, interval_s, model="clarke")


def all_links(n: int) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = np.triu_indices(n, 1)
    return lo.astype(np.int64), hi.astype(np.int64)


def gains(field: FadingField, a: np.ndarray, b: np.ndarray, t: np.ndarray, fd: tuple | None = None) -> np.ndarray:
    """The gains of ``field`` (or of its prefixes with the kernel arguments ``fd``)."""
    out = np.empty((a.size, 2))
    FK.fading_gains(field.prefix, fd or field.kernel_args, a, b, np.ascontiguousarray(t, dtype=np.float64), out)
    return out[:, 0] + 1j * out[:, 1]


def unmapped(field: FadingField) -> tuple:
    """The field's kernel arguments with the identity in place of the normal map: the
    plain sum of sinusoids, to show what the map is for."""
    par, table, ready, _, buf = field.kernel_args
    ident = np.linspace(0.0, MAP_INTERVALS / par[1], MAP_INTERVALS + 1)
    return par, table, ready, ident, np.empty_like(buf)


# ------------------------------------------------------------------ autocorrelation


@pytest.fixture(scope="module")
def field() -> FadingField:
    return FadingField(F_D, 16, 2024, 301)  # 45,150 links


@pytest.mark.parametrize(("doppler", "rate_hz"), [(8.0, 1000.0), (8.0, 100.0), (1.0, 1000.0), (1.0, 10.0)])
def test_gain_autocorrelation_is_clarke_at_any_beacon_rate(field: FadingField, doppler: float,
                                                           rate_hz: float) -> None:
    """E[h(t + tau) h*(t)] = J0(2 pi f_D tau) at lags of 0 to 3 coherence times, the
    lags whole numbers of beacon intervals (1 kHz and 100 Hz at 8 Hz Doppler, 1 kHz
    and 10 Hz at 1 Hz), from 45,150 links x 8 time origins: the real part within 6
    standard errors (each <= 2e-3), the imaginary part within 6 of 0. A Gauss-Markov
    chain at 1 kHz has correlation 0.97 at 50 ms (J0 at 8 Hz: -0.05), at 100 Hz 0.73."""
    if doppler != F_D:
        field = FadingField(doppler, 16, 2024, 301)
    t_c = 0.423 / doppler
    a, b = all_links(301)
    period = 1.0 / rate_hz
    ks = np.unique(np.round(np.array([0.0, 0.1, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 2.5, 3.0]) * t_c / period))
    lags = ks * period
    g = np.random.default_rng(int(rate_hz))
    re = np.zeros((lags.size, a.size))
    im = np.zeros((lags.size, a.size))
    origins = 8
    for _ in range(origins):
        t0 = np.floor(g.uniform(0.0, 3600.0, a.size) / period) * period  # on the beacon grid
        h0 = gains(field, a, b, t0)
        for i, k in enumerate(ks):
            prod = gains(field, a, b, t0 + k * period) * np.conj(h0)
            re[i] += prod.real / origins
            im[i] += prod.imag / origins
    se_re = re.std(axis=1, ddof=1) / math.sqrt(a.size)
    se_im = im.std(axis=1, ddof=1) / math.sqrt(a.size)
    want = j0(2.0 * math.pi * doppler * lags)
    assert np.all(se_re < 2e-3)
    np.testing.assert_array_less(np.abs(re.mean(axis=1) - want), Z * se_re)
    np.testing.assert_array_less(np.abs(im.mean(axis=1)), Z * se_im)
    assert lags.size >= 8 and lags[-1] >= 2.9 * t_c and want.min() < -0.35  # past J0's first minimum


def test_normal_map_keeps_the_correlation(field: FadingField) -> None:
    """The map to normal quadratures moves E[h(t + tau) h*(t)] by less than 1e-4 at
    every lag (paired on the same 45,150 links and times, plus 6 standard errors of
    the paired difference, ~5e-5): the plain sum of sinusoids has J0 exactly."""
    a, b = all_links(301)
    raw = unmapped(field)
    g = np.random.default_rng(7)
    t0 = g.uniform(0.0, 3600.0, a.size)
    h0, r0 = gains(field, a, b, t0), gains(field, a, b, t0, raw)
    for lag in (0.0, 0.01, 0.03, 0.08, 0.16):
        h, r = gains(field, a, b, t0 + lag), gains(field, a, b, t0 + lag, raw)
        d = (h * np.conj(h0)).real - (r * np.conj(r0)).real
        assert abs(d.mean()) < 1e-4 + Z * d.std(ddof=1) / math.sqrt(d.size), lag


def both_lost(rho: float, x: float) -> float:
    """P(|h1|^2 < x, |h2|^2 < x) for (h1, h2) complex normal of correlation rho: |h2|^2
    given |h1|^2 = u is (1 - rho^2)/2 times a noncentral chi-square, 2 degrees of
    freedom, noncentrality 2 rho^2 u / (1 - rho^2)."""
    s = 1.0 - rho * rho
    f = lambda u: math.exp(-u) * stats.ncx2.cdf(2 * x / s, 2, 2 * rho * rho * u / s)  # noqa: E731
    return float(integrate.quad(f, 0.0, x)[0])


def lost_pairs(rate_hz: float, doppler_hz: float, lag_s: float, links: int, origins: int,
               g: np.random.Generator, p: float = 0.3) -> np.ndarray:
    """Per link, the fraction of ``origins`` random send times t0 (on the beacon grid)
    at which packets t0 and t0 + lag of a link are both lost to outage, through a
    radio built as ``cosim`` builds it for beacons at ``rate_hz`` (sequence numbers
    t / interval, ``CorrelatedFading(doppler, interval)``), at the distance of P_out = p."""
    period = 1.0 / rate_hz
    k = round(lag_s / period)
    d = np.full(links, r_x_from_zeta(p, ChannelParams()))
    radio = Radio(RadioParams(outage="correlated", fading=CorrelatedFading(doppler_hz, period, model="clarke"),
                              fifo=False), seed=31, n_agents=links + 1)
    rx = np.arange(1, links + 1, dtype=np.int64)
    snd = np.zeros(links, dtype=np.int64)
    per_link = np.zeros(links)
    for _ in range(origins):
        seq0 = np.floor(g.uniform(0.0, 3600.0, links) * rate_hz).astype(np.int64)
        lost0 = radio.decide_pairs(snd, seq0, seq0 * period, rx, d).cause == K.OUTAGE
        lost1 = radio.decide_pairs(snd, seq0 + k, (seq0 + k) * period, rx, d).cause == K.OUTAGE
        per_link += (lost0 & lost1) / origins
    return per_link


@pytest.mark.parametrize(("doppler", "rates", "lags"), [
    (8.0, (1000.0, 100.0), (0.01, 0.03, 0.05)),
    (1.0, (1000.0, 10.0), (0.1, 0.2, 0.3, 0.5)),
])
def test_radio_loss_memory_is_in_seconds_not_packets(doppler: float, rates: tuple[float, float],
                                                     lags: tuple[float, ...]) -> None:
    """Through the radio: the probability that two packets of a link tau apart are
    both lost is the bivariate Rayleigh value at correlation J0(2 pi f_D tau), at
    either beacon rate (1 kHz and 100 Hz at 8 Hz Doppler; 1 kHz and 10 Hz at 1 Hz,
    lags of whole 100 ms), within 6 standard errors of the spread over 2000 links x 10
    origins; and the two rates agree within 6 standard errors of their difference.
    The per-packet chain at 1 kHz has a correlation of 0.97 at 50 ms (J0: -0.05)."""
    x = -math.log1p(-0.3)
    g = np.random.default_rng(int(doppler))
    for lag in lags:
        want = both_lost(float(j0(2 * math.pi * doppler * lag)), x)
        got = []
        for rate in rates:
            per_link = lost_pairs(rate, doppler, lag, 2000, 10, g)
            se = per_link.std(ddof=1) / math.sqrt(per_link.size)
            assert abs(per_link.mean() - want) < Z * se, (rate, lag, per_link.mean(), want)
            got.append((per_link.mean(), se))
        (m1, s1), (m2, s2) = got
        assert abs(m1 - m2) < Z * math.hypot(s1, s2), (lag, got)
    chain = float(CorrelatedFading(F_D, 1e-3, model="gauss-markov").correlation(0.05))
    assert both_lost(chain, x) - both_lost(float(j0(2 * math.pi * F_D * 0.05)), x) > 0.1


def rate_fates(model: str, rate: float, links: int, n: int) -> np.ndarray:
    """Outage losses of ``n`` packets 0.1 s apart on each of ``links`` links (P_out 0.4),
    through a radio built for beacons at ``rate`` (Hz): sequence numbers t * rate."""
    d = np.full(links * n, r_x_from_zeta(0.4, ChannelParams()))
    rx = np.repeat(np.arange(1, links + 1, dtype=np.int64), n)
    q10 = np.tile(np.arange(n, dtype=np.int64), links)
    radio = Radio(RadioParams(outage="correlated", fading=CorrelatedFading(1.0, 1.0 / rate, model=model),
                              fifo=False), seed=4, n_agents=links + 1)
    fate = radio.decide_pairs(np.zeros(rx.size, dtype=np.int64), q10 * round(rate / 10.0), q10 * 0.1, rx, d)
    return np.asarray(fate.cause == K.OUTAGE)


def test_fates_at_10_hz_and_1_khz_are_the_same_fades() -> None:
    """Packets sent at the same instants meet the same fades whatever the beacon rate
    the radio was built for and whatever their sequence numbers: a radio for 10 Hz
    and one for 1 kHz (sequence numbers 100 times larger) lose exactly the same of
    20,000 pairs. The Gauss-Markov chain, stepped per packet, does not (100 pairs)."""
    lost = rate_fates("clarke", 10.0, 200, 100)
    assert np.array_equal(lost, rate_fates("clarke", 1000.0, 200, 100))
    assert 0.3 < lost.mean() < 0.5
    assert not np.array_equal(rate_fates("gauss-markov", 10.0, 5, 20), rate_fates("gauss-markov", 1000.0, 5, 20))


# ------------------------------------------------------------------ marginal


@pytest.fixture(scope="module")
def power_samples() -> tuple[np.ndarray, np.ndarray]:
    """|h|^2 of 100,128 links at 10 random times each (rows: links), mapped and plain."""
    n = 448
    field = FadingField(F_D, 16, 99, n)
    a, b = all_links(n)
    g = np.random.default_rng(3)
    t = g.uniform(0.0, 1e4, (10, a.size))
    mapped = np.array([np.abs(gains(field, a, b, ti)) ** 2 for ti in t]).T
    raw = np.array([np.abs(gains(field, a, b, ti, unmapped(field))) ** 2 for ti in t]).T
    return mapped, raw


def test_power_is_exponential_ks(power_samples: tuple[np.ndarray, np.ndarray]) -> None:
    """One |h|^2 per link (independent links): Kolmogorov-Smirnov against Exp(1) does
    not reject at 1e-6, over 100,128 links (it detects a CDF error of ~0.008)."""
    mapped, _ = power_samples
    assert stats.kstest(mapped[:, 0], "expon").pvalue > 1e-6


@pytest.mark.parametrize("x", [1e-3, 1e-2, 0.1, 1.0, 3.0, 4.6, 6.9])
def test_power_tails_are_exponential(power_samples: tuple[np.ndarray, np.ndarray], x: float) -> None:
    """P(|h|^2 < x) = 1 - e^-x (the outage probability at every distance), deep fades
    (x = 0.001) to far links (x = 6.9, P_out = 0.999), over 1,001,280 samples: within 6
    standard errors, relative to the rarer side. The plain sum of 16 sinusoids fails
    the far side (14 % too few deliveries at x = 4.6, 36 % at 6.9)."""
    mapped, raw = power_samples
    p = -math.expm1(-x)
    rare = (lambda s: s < x) if p < 0.5 else (lambda s: s >= x)
    q = min(p, 1 - p)
    per_link = rare(mapped).mean(axis=1)
    se = per_link.std(ddof=1) / math.sqrt(per_link.size)
    assert abs(per_link.mean() - q) < Z * se
    if x >= 4.6:
        raw_link = rare(raw).mean(axis=1)
        assert per_link.mean() - raw_link.mean() > Z * se


def test_map_is_odd_monotone_and_nearly_the_identity() -> None:
    """The normal map of the sum of M sinusoids: 0 at 0, increasing, within 0.03 of the
    identity up to 2 standard deviations (the sum is nearly normal), and the closer the
    more terms (0.020, 0.009, 0.002 at M = 8, 16, 64)."""
    dev = []
    for m in (8, 16, 64):
        g, ginv = gaussian_map(m)
        x = np.arange(g.size) / ginv
        assert g[0] == 0.0 and np.all(np.diff(g) >= 0.0)
        body = x <= 1.5
        dev.append(float(np.max(np.abs(g[body] - x[body]))))
        assert dev[-1] < 0.03
    assert dev[0] > 1.5 * dev[1] > 3 * dev[2]


def test_cos_turns_is_the_cosine() -> None:
    """The vectorisable cosine of the sum, against numpy's, over phases up to 1e6
    turns (an hour at 300 Hz): within 1e-12, plus the phase's own rounding."""
    u = np.concatenate([np.linspace(-3, 3, 200_001), np.random.default_rng(0).uniform(-1e6, 1e6, 200_000)])
    got = np.array([FK.cos_turns(float(x)) for x in u[::40]])
    want = np.cos(2 * np.pi * (u[::40] - np.round(u[::40])))
    assert np.max(np.abs(got - want)) < 1e-12


# ------------------------------------------------------------------ through the radio


@pytest.mark.parametrize("p", [0.01, 0.1, 0.5, 0.9, 0.99])
def test_outage_under_fading_is_p_out(p: float) -> None:
    """Delivered fraction 1 - P_out(r) under Clarke fading, 1000 links x 400 packets at
    10 Hz, for P_out from 0.01 to 0.99 (within 6 standard errors from the spread over
    links, each link's samples 0.1 s apart)."""
    ch = ChannelParams()
    d = r_x_from_zeta(p, ch)
    assert float(outage(d, ch)) == pytest.approx(p)
    links, n = 1000, 400
    radio = Radio(RadioParams(outage="correlated", fading=clarke(0.1)), seed=17,
                  n_agents=links + 1)
    rx = np.arange(1, links + 1, dtype=np.int64)
    lost = np.empty((links, n), dtype=bool)
    for k in range(n):
        lost[:, k] = radio.decide(0, k, 5.0 + 0.1 * k, rx, np.full(links, d)).cause == K.OUTAGE
    per_link = lost.mean(axis=1)
    se = per_link.std(ddof=1) / math.sqrt(links)
    assert abs(per_link.mean() - p) < Z * se
    assert se < 0.05 * min(p, 1 - p)  # resolves 5 % of the rarer outcome


def test_every_link_has_the_long_run_outage() -> None:
    """Link by link, the fraction lost over 20,000 s (one packet a second, 8 Hz
    Doppler: successive packets nearly independent, |J0(50)| < 0.12) is P_out = 0.3
    within 6 binomial standard errors (x 1.2 for the residual correlation): every
    link's power averages to 1 (the amplitudes are fixed; random ones would give a
    spread of about 0.06 between links)."""
    p, links, n = 0.3, 30, 20_000
    d = r_x_from_zeta(p, ChannelParams())
    radio = Radio(RadioParams(outage="correlated", fading=clarke()), seed=23, n_agents=links + 1)
    rx = np.repeat(np.arange(1, links + 1, dtype=np.int64), n)
    seq = np.tile(np.arange(n, dtype=np.int64), links)
    fate = radio.decide_pairs(np.zeros(rx.size, dtype=np.int64), seq, seq * 1.0, rx, np.full(rx.size, d))
    per_link = (fate.cause == K.OUTAGE).reshape(links, n).mean(axis=1)
    se = 1.2 * math.sqrt(p * (1 - p) / n)
    np.testing.assert_array_less(np.abs(per_link - p), Z * se)


def test_fading_is_reciprocal() -> None:
    """h_ab(t) = h_ba(t) bit for bit, and packets sent the same instant over the same
    distance meet the same fade in either direction; different links differ."""
    n = 12
    field = FadingField(F_D, 16, 5, n)
    a, b = all_links(n)
    t = np.linspace(0.0, 30.0, a.size)
    ab, ba = gains(field, a, b, t), gains(field, b, a, t)
    assert np.array_equal(ab, ba)
    assert np.unique(np.round(ab, 12)).size == ab.size
    radio = Radio(RadioParams(outage="correlated", fading=clarke()), seed=5, n_agents=n)
    d = np.full(a.size, r_x_from_zeta(0.5, ChannelParams()))
    fwd = radio.decide_pairs(a, np.zeros_like(a), t, b, d).cause
    back = radio.decide_pairs(b, np.zeros_like(a), t, a, d).cause
    assert np.array_equal(fwd, back) and 0 < np.count_nonzero(fwd) < fwd.size


def test_received_snr_reads_the_deciding_gain() -> None:
    """The received SNR is SNR(r) |h(t_send)|^2: lost to outage iff below the
    threshold, on 40,000 pairs (asked in any order, no state), and it needs t_send."""
    n = 41
    radio = Radio(RadioParams(outage="correlated", fading=clarke()), seed=8, n_agents=n)
    g = np.random.default_rng(2)
    snd = g.integers(0, n, 40_000)
    rx = (snd + g.integers(1, n, snd.size)) % n
    t = g.uniform(0.0, 100.0, snd.size)
    d = g.uniform(30.0, 200.0, snd.size)
    seq = np.arange(snd.size)
    snr = radio.received_snr_db(snd, seq, rx, d, t_send=t)
    fate = radio.decide_pairs(snd, seq, t, rx, d)
    lost = fate.cause == K.OUTAGE
    assert np.array_equal(lost, snr < 10 * math.log10(2.0 ** ChannelParams().delta - 1.0))
    assert 0.1 < lost.mean() < 0.9
    again = radio.received_snr_db(snd[::-1], seq[::-1], rx[::-1], d[::-1], t_send=t[::-1])
    assert np.array_equal(again[::-1], snr)
    with pytest.raises(ValueError, match="needs t_send"):
        radio.received_snr_db(snd, seq, rx, d)


def test_static_channel_without_doppler() -> None:
    """f_D = 0: every link keeps its gain forever (block fading per link)."""
    field = FadingField(0.0, 16, 1, 4)
    a, b = all_links(4)
    h = [gains(field, a, b, np.full(a.size, t)) for t in (0.0, 1.0, 1e5)]
    assert np.array_equal(h[0], h[1]) and np.array_equal(h[0], h[2])
