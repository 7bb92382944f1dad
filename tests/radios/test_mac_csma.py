"""The CSMA MAC (802.11 DCF, broadcast): Bianchi's saturation model, the hidden
terminal, queues, capture, and the kernel contract (determinism, chunk invariance,
two evaluators of the same frames)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from radios import _mac_kernel as MK
from radios.mac import (
    COLLIDED,
    DELIVERED,
    HALF_DUPLEX,
    QUEUE_DROPPED,
    Csma,
    Reception,
    Transmissions,
    bianchi,
    make_mac,
)
from tests.radios.experiment_module import load

B = load("experiments/mac/bianchi.py", "mac_bianchi")


def test_bianchi_closed_form_fixed_window() -> None:
    tau, p, s = bianchi(Csma(), 1)
    assert tau == pytest.approx(2.0 / 17.0) and p == 0.0
    # one station alone: one frame per DIFS + mean backoff + airtime, no collision
    a, difs, slot = Csma().airtime, Csma().phy.difs, Csma().phy.slot
    assert s == pytest.approx((88 * 8 / 6e6) / (a + difs + 7.5 * slot))


@pytest.mark.parametrize(("n", "seconds"), [(2, 60.0), (5, 20.0), (10, 12.0), (20, 12.0)])
def test_bianchi_saturation(n: int, seconds: float) -> None:
    """Measured collision probability and normalised throughput within 5 % of Bianchi's
    closed form. The simulated time makes each standard error (batch means over 20
    spans) below 1 % of the value, so the 5 % band is at least 5 standard errors: a
    correct model fails with probability below 1e-6."""
    _, p, s = bianchi(B.PARAMS, n)
    m = B.measure(n, seconds, seed=7)
    assert m.p_se < 0.01 * p and m.s_se < 0.01 * s, m
    assert abs(m.p / p - 1.0) < 0.05, (m.p, p)
    assert abs(m.s / s - 1.0) < 0.05, (m.s, s)


# -- hidden terminal ------------------------------------------------------------------

def overlap_probability(phi: float, cw: int, slot: float, window: float) -> float:
    """P(|phi + (B_C - B_A) slot| < window) for independent backoffs uniform over 0..cw:
    D = B_C - B_A has P(D = d) = (W - |d|) / W^2, W = cw + 1.

    Two stations offered a frame each, C's ``phi`` s after A's, both with an empty
    queue and an idle medium, start at u + DIFS + B slot. Hidden from each other they
    overlap iff their starts differ by less than one airtime (window = airtime).
    Within sensing range only a start less than a slot after the other's goes
    unnoticed (window = slot)."""
    w = cw + 1
    return sum((w - abs(d)) / w**2 for d in range(-cw, cw + 1) if abs(phi + d * slot) < window - 1e-12)


def _line(phi: float, sensing: float, frames: int = 20000, seed: int = 3) -> tuple:
    """A at 0 m, B at 100 m, C at 200 m (D at -50 m near A only). A and C are offered a
    frame every 1 ms, C ``phi`` s after A; B and D only receive."""
    p = Csma(sensing_range=sensing, reception=Reception(interference_range=150.0))
    mac = make_mac(p, seed, 4)
    pos = np.array([[0.0, 0.0], [100.0, 0.0], [200.0, 0.0], [-50.0, 0.0]])
    k = np.arange(frames)
    t = np.concatenate([k * 1e-3, k * 1e-3 + phi])
    snd = np.repeat([0, 2], frames)
    mac.offer(snd, np.concatenate([k, k]), t, pos[snd, 0], pos[snd, 1])
    tx = mac.advance(frames * 1e-3 + 1.0)
    f, r, out = mac.receive_all(tx, pos)
    return p, tx, f, r, out


@pytest.mark.parametrize("phi", [0.0, 100e-6, 200e-6, 300e-6, 400e-6])
def test_hidden_terminal_losses_match_the_overlap_probability(phi: float) -> None:
    """A and C cannot sense each other: B loses each frame of A (and of C) with the
    probability that their transmissions overlap, computed from the backoffs and the
    airtime; D, out of C's interference range, loses none. Confidence: the measured
    fraction is within 5 binomial standard errors (exact where P is 0 or 1)."""
    p, tx, f, r, out = _line(phi, sensing=150.0)
    assert not tx.dropped.any()
    prob = overlap_probability(phi, p.window, p.phy.slot, p.airtime)
    frames = len(tx) // 2
    se = math.sqrt(prob * (1.0 - prob) / frames)
    for sender in (0, 2):
        at_b = (r == 1) & (tx.sender[f] == sender)
        lost = float(np.mean(out.cause[at_b] == COLLIDED))
        assert abs(lost - prob) <= 5.0 * se, (sender, lost, prob)
    assert np.all(out.cause[(r == 3) & (tx.sender[f] == 0)] == DELIVERED)
    # no queueing: each frame ends DIFS + its backoff + airtime after its offer
    bo = np.array([MK.backoff(3, int(s), int(q), p.window) for s, q in zip(tx.sender, tx.seq, strict=True)])
    np.testing.assert_allclose(tx.delay, p.phy.difs + bo * p.phy.slot + p.airtime, atol=1e-9)


def test_hidden_terminal_values() -> None:
    """The closed form at the offsets tested (W = 16, slot 9 us, airtime 192 us)."""
    p = Csma()
    assert overlap_probability(0.0, p.window, p.phy.slot, p.airtime) == 1.0
    assert overlap_probability(100e-6, p.window, p.phy.slot, p.airtime) == pytest.approx(1 - 15 / 256)
    assert overlap_probability(200e-6, p.window, p.phy.slot, p.airtime) == pytest.approx(120 / 256)
    # a start exactly one airtime after the other's end does not overlap (d = -12)
    assert overlap_probability(300e-6, p.window, p.phy.slot, p.airtime) == pytest.approx(6 / 256)
    assert overlap_probability(400e-6, p.window, p.phy.slot, p.airtime) == 0.0


@pytest.mark.parametrize("phi", [100e-6, 150e-6])
def test_carrier_sense_leaves_only_same_slot_collisions(phi: float) -> None:
    """The same line with A and C in sensing range: they collide only when their
    backoffs end within one slot of each other."""
    p, tx, f, r, out = _line(phi, sensing=math.inf, frames=10000)
    prob = overlap_probability(phi, p.window, p.phy.slot, p.phy.slot)
    se = math.sqrt(prob * (1.0 - prob) / (len(tx) // 2))
    lost = float(np.mean(out.cause[(r == 1) & (tx.sender[f] == 0)] == COLLIDED))
    assert abs(lost - prob) <= 5.0 * se + 1e-12, (lost, prob)
    if prob == 0.0:
        assert lost == 0.0


# -- queues, half duplex, capture -----------------------------------------------------

def test_overload_fills_the_queue_and_drops_are_counted() -> None:
    """Ten agents in range offered 1,000 beacons/s each need ~3 s of airtime per
    second: the MAC carries what it can, the rest waits or is dropped, all counted."""
    n, hz, seconds = 10, 1000.0, 2.0
    mac = make_mac(Csma(sensing_range=math.inf, queue_len=5), 1, n)
    ticks = np.arange(0.0, seconds, 1.0 / hz)
    k = ticks.size
    mac.offer(np.tile(np.arange(n), k), np.repeat(np.arange(k), n), np.repeat(ticks, n),
              np.zeros(n * k), np.zeros(n * k))
    tx = mac.advance(seconds)
    sent = ~tx.dropped
    # airtime is finite: the transmissions (colliding ones share their start) never
    # overlap but in a collision, and fill less than the time
    starts = np.unique(tx.start[sent])
    assert np.all(np.diff(starts) >= mac.params.airtime + mac.params.phy.difs - 1e-12)
    assert starts.size * mac.params.airtime < seconds
    # at most a third of the beacons get through clean (3 s of airtime per second);
    # many collide (ten contenders, 16 backoff values), many never leave the queue
    clean = sent & ~tx.collided_anywhere
    assert clean.sum() < n * k / 3
    assert tx.dropped.sum() > 0.2 * n * k
    # every frame is accounted for: final now, or still queued (at most queue_len each)
    assert n * k - len(tx) <= n * 5
    # queueing shows in the delays: the median waits behind the queue
    assert np.nanmedian(tx.delay) > 3 * (mac.params.phy.difs + mac.params.airtime)
    pos = np.zeros((n, 2))
    f, _, out = mac.receive_all(tx, pos)
    assert np.all(out.cause[tx.dropped[f]] == QUEUE_DROPPED)
    assert np.all(np.isnan(out.sir_db[tx.dropped[f]]))


def test_half_duplex_and_capture() -> None:
    """Two stations whose backoffs end in the same slot: each cannot hear the other
    (it is transmitting); at a receiver hearing both both are lost, unless capture is
    on and the nearer frame's SIR (d^-nu |h|^2 from the outage draws) reaches the
    threshold. For two frames SIR_1 = -SIR_2 in dB, exactly."""
    pos = np.array([[0.0, 0.0], [40.0, 0.0], [5.0, 0.0]])
    seqs = np.arange(2000)
    results = {}
    for capture in (None, 10.0):
        mac = make_mac(Csma(sensing_range=math.inf, reception=Reception(capture_db=capture)), 5, 3)
        # both offered at the same instants: collide whenever their backoffs are equal
        mac.offer(np.repeat([0, 1], seqs.size), np.tile(seqs, 2), np.tile(seqs * 1e-3, 2),
                  np.repeat(pos[:2, 0], seqs.size), np.repeat(pos[:2, 1], seqs.size))
        tx = mac.advance(3.0)
        f, r, out = mac.receive_all(tx, pos)
        coll = tx.collided_anywhere[f]
        assert np.all(out.cause[coll & (r < 2)] == HALF_DUPLEX)
        at2 = coll & (r == 2)
        results[capture] = (tx, f, r, out, at2)
        assert at2.sum() > 50
        assert np.all(out.cause[~coll] == DELIVERED)
    tx, f, r, out, at2 = results[None]
    assert np.all(out.cause[at2] == COLLIDED)
    tx, f, r, out, at2 = results[10.0]
    cap = at2 & (out.cause == DELIVERED)
    assert np.all(out.sir_db[cap] >= 10.0) and np.all(out.sir_db[at2 & ~cap] < 10.0)
    assert 0 < cap.sum() < at2.sum()
    near = at2 & (tx.sender[f] == 0)
    assert np.mean(out.cause[near] == DELIVERED) > 0.5  # 5 m against 35 m: mostly captured
    # pair each frame of 0 with the frame of 1 it collided with (same start)
    k0 = np.flatnonzero(near)
    k1 = np.flatnonzero(at2 & (tx.sender[f] == 1))
    s0, s1 = tx.start[f[k0]], tx.start[f[k1]]
    j = np.searchsorted(s1, s0)
    assert np.array_equal(s1[j], s0)
    np.testing.assert_allclose(out.sir_db[k0], -out.sir_db[k1[j]], atol=1e-9)


# -- the contract ---------------------------------------------------------------------

def _team(seed: int, n: int, frames: int) -> tuple[np.ndarray, ...]:
    g = np.random.default_rng(seed)
    pos = g.uniform(0.0, 500.0, (n, 2))
    snd = g.integers(0, n, frames)
    t = np.sort(g.uniform(0.0, 0.2, frames))
    t = np.round(t, 4)  # a tick grid of 0.1 ms, with ties between stations
    seq = np.zeros(frames, dtype=np.int64)
    for i in range(n):
        seq[snd == i] = np.arange((snd == i).sum())
    return snd, seq, t, pos


def _run(mac: object, snd: np.ndarray, seq: np.ndarray, t: np.ndarray, pos: np.ndarray,
         cuts: list[float], offer_early: bool) -> Transmissions:
    parts = []
    if offer_early:
        mac.offer(snd, seq, t, pos[snd, 0], pos[snd, 1])  # type: ignore[attr-defined]
    lo = -1.0
    for c in [*cuts, 10.0]:
        if not offer_early:
            m = (t >= lo) & (t < c)
            mac.offer(snd[m], seq[m], t[m], pos[snd[m], 0], pos[snd[m], 1])  # type: ignore[attr-defined]
        parts.append(mac.advance(c))  # type: ignore[attr-defined]
        lo = c
    return Transmissions.concat(parts)


def _same(a: Transmissions, b: Transmissions) -> None:
    for name in Transmissions.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


CSMA = Csma(sensing_range=200.0, queue_len=3,
            reception=Reception(interference_range=250.0, capture_db=6.0))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), n=st.integers(2, 7),
       cuts=st.lists(st.floats(0.0, 0.25, allow_nan=False), max_size=12),
       early=st.booleans())
def test_chunk_invariance(seed: int, n: int, cuts: list[float], early: bool) -> None:
    """The same frames give the same transmissions (and receptions) however the
    horizon is chunked, and whether frames are offered all at once or per chunk."""
    snd, seq, t, pos = _team(seed, n, 300)
    ref = _run(make_mac(CSMA, seed, n), snd, seq, t, pos, [], True)
    got = _run(make_mac(CSMA, seed, n), snd, seq, t, pos, sorted(set(np.round(cuts, 4))), early)
    _same(ref, got)
    assert len(ref) == len(snd)  # everything final by the last horizon


def test_two_evaluators_and_seeds() -> None:
    """Two MAC instances fed the same frames (two processes of a deployment, offered
    in different batches and orders) agree bit for bit, receptions included; another
    seed gives other backoffs."""
    n = 6
    snd, seq, t, pos = _team(11, n, 400)
    a = make_mac(CSMA, 9, n)
    b = make_mac(CSMA, 9, n)
    ta = _run(a, snd, seq, t, pos, [0.05, 0.1, 0.15], False)
    perm = np.random.default_rng(2).permutation(snd.size)  # a process's arrival order
    tb = _run(b, snd[perm], seq[perm], t[perm], pos, [0.07, 0.12], True)
    _same(ta, tb)
    _, _, oa = a.receive_all(ta, pos)
    _, _, ob = b.receive_all(tb, pos)
    np.testing.assert_array_equal(oa.cause, ob.cause)
    np.testing.assert_array_equal(oa.sir_db, ob.sir_db)
    other = _run(make_mac(CSMA, 10, n), snd, seq, t, pos, [], True)
    assert not np.array_equal(np.nan_to_num(other.start), np.nan_to_num(ta.start))


def test_offers_behind_the_horizon_are_refused() -> None:
    mac = make_mac(CSMA, 1, 2)
    mac.advance(1.0)
    with pytest.raises(ValueError, match=r"t_offer 0\.5 s is before the horizon"):
        mac.offer([0], [0], [0.5], [0.0], [0.0])
    with pytest.raises(ValueError, match=r"sender must be in 0\.\.1"):
        mac.offer([2], [0], [1.5], [0.0], [0.0])
    with pytest.raises(ValueError, match=r"horizon 0\.5 s is before"):
        mac.advance(0.5)


def test_lookahead() -> None:
    """CSMA: the smallest offer-to-delivery delay is DIFS + airtime (a zero backoff on
    an idle medium), but windows are exact only one tick long."""
    mac = make_mac(Csma(), 1, 3)
    assert mac.min_delay == pytest.approx(34e-6 + 192e-6)
    assert mac.lookahead_ticks(1e-3) == 1
    mac.offer([0], [0], [0.0], [0.0], [0.0])
    tx = mac.advance(1.0)
    assert tx.delay[0] >= mac.min_delay - 1e-12
