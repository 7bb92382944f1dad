"""The compiled estimator interface the agents' tick calls: the reported SNR goes in
with each packet (``observe_packet_snr``) without changing the per-sample kinds, and
every lost beacon, from a gap or from silence, enters the snr kind's likelihood."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from radios import _est_kernel as E
from radios.estimators import EstimatorParams
from radios.observer import LinkObserver

OLD_KINDS = [
    EstimatorParams("raw"),
    EstimatorParams("ewma", alpha=0.07),
    EstimatorParams("window", window=13),
    EstimatorParams("beta", forgetting=0.9, prior_success=2.0, prior_loss=0.5),
]
ALL_KINDS = [*OLD_KINDS, EstimatorParams("ewma_time", tau=0.3), EstimatorParams("snr", tau=0.3)]


def test_parameter_vector_keeps_its_first_six_fields() -> None:
    """The per-sample kinds' vector is the one they had (kind, alpha, window,
    forgetting, priors); the new fields follow it."""
    ep = EstimatorParams("beta", alpha=0.2, window=7, forgetting=0.8, prior_success=3.0,
                         prior_loss=0.25).array()
    assert ep.shape == (E.EP_LEN,) == (len(E.EP_FIELDS),)
    np.testing.assert_array_equal(ep[:6], [E.BETA, 0.2, 7, 0.8, 3.0, 0.25])
    snr = EstimatorParams("snr", tau=2.0, delta=1.0).array()
    assert (snr[E.EP_TAU], snr[E.EP_GAMMA_TH], snr[E.EP_STEP_DB], snr[E.EP_MIN_DB],
            snr[E.EP_MAX_DB]) == (2.0, 1.0, 1.0, 0.0, 70.0)
    exact = EstimatorParams("snr", report=None).array()
    assert exact[E.EP_STEP_DB] == 0.0 and exact[E.EP_MAX_DB] == math.inf


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 300), loss=st.floats(0.0, 0.9))
def test_old_kinds_ignore_the_snr_bit_for_bit(seed: int, n: int, loss: float) -> None:
    """Packets with gaps and silent spells, fed to the old interface and to the new one
    with random reported SNRs: every row of the per-sample kinds is the same bit for bit
    after every call (the values the co-simulation's fingerprints hash)."""
    g = np.random.default_rng(seed)
    got = g.random(n) >= loss
    got[0] = True
    snr = g.uniform(-5.0, 80.0, n)
    snr[g.random(n) < 0.2] = math.nan
    for ep in OLD_KINDS:
        a = ep.array()
        r1, w1 = np.zeros(E.ROW), np.zeros(ep.window)
        r2, w2 = np.zeros(E.ROW), np.zeros(ep.window)
        for k in np.flatnonzero(got):
            c1 = E.observe_packet(r1, w1, a, k == 0, float(k), 0.01 * k)
            c2 = E.observe_packet_snr(r2, w2, a, k == 0, float(k), 0.01 * k, float(snr[k]))
            assert c1 == c2
            E.observe_silence(r1, w1, a, 0.01 * k + 0.035, 0.01, 0.005)
            E.observe_silence(r2, w2, a, 0.01 * k + 0.035, 0.01, 0.005)
            assert r1.tobytes() == r2.tobytes() and w1.tobytes() == w2.tobytes()
            assert E.est_value(r1, a) == E.est_value(r2, a)


def test_every_kind_through_the_observer_matches_its_estimator() -> None:
    """The observer's samples (received, missed in gaps, missed for silence), replayed
    in the same send-time order into a bare estimator, give the same value for every
    kind: the observer adds nothing of its own to the arithmetic."""
    seqs = [0, 1, 2, 5, 6, 9, 10, 11, 15]
    snr = {s: 8.0 + (s % 4) for s in seqs}
    for ep in ALL_KINDS:
        obs = LinkObserver(ep, 0.1, 0.02)
        est = ep.make()
        for s in seqs:
            obs.on_packet(0, s, 0.1 * s, snr[s])
            if s == 6:
                obs.on_tick(0.85)  # 7 and 8 due by now: missed for silence
        for k in range(seqs[-1] + 1):
            if k in snr:
                est.update(1.0, 0.1 * k, snr[k])
            else:
                est.update(0.0, 0.1 * k)
        assert obs.counts(0) == (len(seqs), seqs[-1] + 1 - len(seqs))
        # the gap's interpolated send times may differ from k T in the last bit
        assert obs.estimate(0) == pytest.approx(est.value, rel=1e-13, abs=1e-15), ep.kind


def test_snr_likelihood_counts_gap_and_silence_losses() -> None:
    """tau = inf: the row's loss weight is the number missed (3 in gaps, 2 for silence),
    its received weight the number received, and the estimate is the censored MLE of
    those counts and the reports."""
    ep = EstimatorParams("snr", tau=math.inf, report=None)
    obs = LinkObserver(ep, 0.1, 0.02)
    for s, db in ((0, 10.0), (1, 7.0), (4, 12.0), (5, 9.0), (7, 11.0)):
        obs.on_packet(3, s, 0.1 * s, db)
    obs.on_tick(0.93)  # 8 and 9 due
    row = obs._rows[3][0]
    assert obs.counts(3) == (5, 5)
    assert (row[E.A], row[E.B], row[E.KSNR]) == (5.0, 5.0, 5.0)
    excess = sum(10 ** (db / 10) / 3.0 - 1.0 for db in (10.0, 7.0, 12.0, 9.0, 11.0))
    assert row[E.SEXC] == pytest.approx(excess, rel=1e-14)
    x = E.censored_mle(5.0, 5.0, 5.0, excess)
    assert obs.estimate(3) == pytest.approx(-math.expm1(-x), rel=1e-14)


def test_a_new_life_resets_the_snr_state() -> None:
    """A packet of a later life starts the link anew: sums, clock and estimate (one
    packet reported at 20 dB, no loss: the bin [19.5, 20.5) dB at its linear midpoint
    while nothing is known, gamma_bar = that SNR)."""
    ep = EstimatorParams("snr", tau=1.0)
    obs = LinkObserver(ep, 0.1, 0.02)
    obs.on_packet(1, 0, 0.0, 9.0)
    obs.on_packet(1, 4, 0.4, 6.0)
    assert obs.estimate(1) > 0.5
    obs.on_packet(1, int(E.EPOCH) + 0, 5.0, 20.0)
    row = obs._rows[1][0]
    assert (row[E.A], row[E.B], row[E.TCLOCK]) == (1.0, 0.0, 5.0)
    mid = 0.5 * (10**1.95 + 10**2.05)
    assert obs.estimate(1) == pytest.approx(-math.expm1(-3.0 / mid), rel=1e-12)
