"""Compiled outage estimators and link observer (one implementation, used by
:mod:`radios.estimators`, :mod:`radios.observer` and the co-simulation agents).

A link's state is one float64 row (fields below) plus, for the sliding window,
one row of ``window`` past samples. Estimator parameters are one float64 array
``ep`` (:data:`EP_FIELDS`): ``kind, alpha, window, forgetting, prior_success,
prior_loss`` for the per-sample kinds, then ``tau`` (s), ``gamma_th`` (linear SNR
threshold ``2^delta - 1``) and the SNR report's ``step, min, max`` (dB; step 0 =
reported exactly) for the time-forgetting kinds (``ewma_time``, ``snr``).

What a caller (the agents' compiled tick) uses: :func:`observe_packet_snr` per
received packet with its reported SNR in dB (NaN when the radio reports none;
:func:`observe_packet` is the same with NaN), :func:`observe_silence` each tick,
:func:`est_value` to read the estimate. The per-sample kinds ignore the SNR and
give bit for bit what they gave before it existed.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np

from radios._jit import jit, jit_inline
from radios.ticks import ticks_in


class Kind(IntEnum):
    """Codes of the estimator kinds (``ep[EP_KIND]``). Every branch on a kind names its
    members (the families by :attr:`timed`); a code that none names is rejected
    (ValueError), never taken for another kind."""

    RAW = 0
    EWMA = 1
    WINDOW = 2
    BETA = 3
    EWMA_TIME = 4
    SNR = 5
    EXTERNAL = 6  #: the caller writes the estimate ``P`` (a user's estimator, see below)

    @property
    def timed(self) -> bool:
        """Forgets by time (``tau``, s) rather than per sample."""
        return self in _TIMED


_TIMED = frozenset((Kind.EWMA_TIME, Kind.SNR))
RAW, EWMA, WINDOW, BETA, EWMA_TIME, SNR, EXTERNAL = (int(k) for k in Kind)
#: the built-in kinds by name (``estimator.kind``); ``external`` is the caller's estimate
KINDS = {k.name.lower(): int(k) for k in Kind if k is not Kind.EXTERNAL}

# fields of the parameter vector ep
(EP_KIND, EP_ALPHA, EP_WINDOW, EP_FORGETTING, EP_PRIOR_SUCCESS, EP_PRIOR_LOSS, EP_TAU,
 EP_GAMMA_TH, EP_STEP_DB, EP_MIN_DB, EP_MAX_DB) = range(11)
EP_FIELDS = ("kind", "alpha", "window", "forgetting", "prior_success", "prior_loss", "tau",
             "gamma_th", "step_db", "min_db", "max_db")
EP_LEN = len(EP_FIELDS)

# fields of a link row. A and B: the (forgotten) weights of received and of lost
# samples (beta, ewma_time, snr); TCLOCK: the send time (s) up to which the sums are
# forgotten; KSNR: weight of received samples whose SNR is known to within a report's
# bin; SEXC: their excess SNR over the threshold, summed, in units of gamma_th (a
# report clipped at the top adds its lower bound and no weight to KSNR); XHAT:
# gamma_th / mean SNR, the censored maximum-likelihood estimate; TAU: the link's own
# forgetting time constant (s) of the timed kinds, > 0, set by the caller (the agents' tick,
# ``estimator.memory = "measured"``); 0 (a fresh row): ``ep``'s tau. A reset keeps it
(LAST_SEQ, LAST_T, ACCOUNTED, RECEIVED, MISSED, N, T_SAMPLE, P, A, B, WSUM, WPOS, WLEN,
 TCLOCK, KSNR, SEXC, XHAT, TAU) = range(18)
ROW = 18
#: the ``external`` kind's use of a link row: ``EXT_RECEIVED`` and ``EXT_MISSED`` count the
#: received and the missed samples since the caller last read them, ``EXT_SNR`` is the
#: latest SNR reported among them (dB; NaN: none), ``EXT_T`` the latest one's send time
#: (s), ``EXT_FRESH`` is 1 once the link starts anew (a new sender or a new life); the
#: caller reads them and writes its estimate (:func:`external_taken`)
EXT_RECEIVED, EXT_MISSED, EXT_T, EXT_SNR, EXT_FRESH = A, B, T_SAMPLE, SEXC, KSNR

# arrival classes returned by observe_packet
NEW_LINK, IN_ORDER, AFTER_GAP, STALE = 0, 1, 2, 3


@jit
def est_reset(row: np.ndarray, ep: np.ndarray) -> None:
    row[N] = 0.0
    row[T_SAMPLE] = math.nan
    row[P] = 0.0
    kind = int(ep[EP_KIND])
    counts = kind == RAW or kind == EWMA or kind == WINDOW or kind == BETA
    if not (counts or kind == EWMA_TIME or kind == SNR or kind == EXTERNAL):
        raise ValueError("estimator est_reset: unknown kind code")
    row[A] = ep[EP_PRIOR_SUCCESS] if counts else 0.0
    row[B] = ep[EP_PRIOR_LOSS] if counts else 0.0
    row[WSUM] = 0.0
    row[WPOS] = 0.0
    row[WLEN] = 0.0
    row[TCLOCK] = math.nan
    row[KSNR] = 0.0
    row[SEXC] = 0.0
    row[XHAT] = 0.0
    if kind == EXTERNAL:
        row[EXT_FRESH] = 1.0
        row[EXT_SNR] = math.nan


@jit
def est_update(row: np.ndarray, win: np.ndarray, ep: np.ndarray, x: float, t: float) -> None:
    """One sample x (1 received, 0 missed) referring to send time t (s)."""
    _sample(row, win, ep, x, math.nan, t)


@jit
def est_update_snr(row: np.ndarray, win: np.ndarray, ep: np.ndarray, x: float, snr_db: float,
                   t: float) -> None:
    """:func:`est_update` with the SNR the packet was reported received with (dB; NaN:
    none). Only the ``snr`` kind reads it."""
    _sample(row, win, ep, x, snr_db, t)


@jit_inline
def _sample(row: np.ndarray, win: np.ndarray, ep: np.ndarray, x: float, snr_db: float,
            t: float) -> None:
    """The one dispatch on the kind, inlined where a sample is taken so that the
    per-sample kinds' update stays a small leaf the compiler inlines too."""
    kind = int(ep[EP_KIND])
    if kind == EWMA_TIME or kind == SNR:
        _update_timed(row, ep, kind, x, snr_db, t)
    elif kind == RAW or kind == EWMA or kind == WINDOW or kind == BETA:
        _update_per_sample(row, win, ep, kind, x, t)
    elif kind == EXTERNAL:
        _take_external(row, x, snr_db, t)
    else:
        raise ValueError("estimator sample: unknown kind code")


@jit_inline
def _update_per_sample(row: np.ndarray, win: np.ndarray, ep: np.ndarray, kind: int, x: float,
                       t: float) -> None:
    """raw, ewma, window, beta: forgetting per sample."""
    row[N] += 1.0
    row[T_SAMPLE] = t
    loss = 1.0 - x
    if kind == RAW:
        row[P] = loss
    elif kind == EWMA:
        if row[N] == 1.0:
            row[P] = loss
        else:
            row[P] += ep[1] * (loss - row[P])
    elif kind == WINDOW:
        w = int(ep[2])
        pos = int(row[WPOS])
        if row[WLEN] >= w:
            row[WSUM] -= win[pos]
        else:
            row[WLEN] += 1.0
        win[pos] = loss
        row[WSUM] += loss
        row[WPOS] = float((pos + 1) % w)
    else:  # BETA (the only other kind _sample sends here)
        lam = ep[3]
        row[A] = lam * row[A] + x
        row[B] = lam * row[B] + loss


@jit_inline
def _update_timed(row: np.ndarray, ep: np.ndarray, kind: int, x: float, snr_db: float,
                  t: float) -> None:
    """ewma_time and snr: sums forgotten by exp(-dt/tau) over the send-time gap dt (s)
    since the latest sample (none for a sample older than that one)."""
    lam = 1.0
    if math.isnan(row[TCLOCK]):
        row[TCLOCK] = t
    elif t > row[TCLOCK]:
        lam = math.exp(-(t - row[TCLOCK]) / (row[TAU] if row[TAU] > 0.0 else ep[EP_TAU]))
        row[TCLOCK] = t
    row[N] += 1.0
    row[T_SAMPLE] = t
    row[A] = lam * row[A] + x
    row[B] = lam * row[B] + (1.0 - x)
    if kind == EWMA_TIME:
        row[P] = row[B] / (row[A] + row[B])
    else:  # SNR (the only other kind _sample sends here)
        _update_snr(row, ep, lam, x, snr_db)


@jit_inline
def _take_external(row: np.ndarray, x: float, snr_db: float, t: float) -> None:
    """The ``external`` kind: the sample counted for the caller to read (see ``EXT_*``)."""
    row[N] += 1.0
    row[T_SAMPLE] = t
    row[A] += x
    row[B] += 1.0 - x
    if x > 0.0 and not math.isnan(snr_db):
        row[EXT_SNR] = snr_db


@jit
def external_taken(row: np.ndarray, p_out: float) -> None:
    """The ``external`` kind: the caller has read the link's samples and estimates the
    outage at ``p_out``."""
    row[P] = p_out
    row[A] = 0.0
    row[B] = 0.0
    row[EXT_FRESH] = 0.0
    row[EXT_SNR] = math.nan


@jit
def _update_snr(row: np.ndarray, ep: np.ndarray, lam: float, x: float, snr_db: float) -> None:
    """The snr kind's own sums (forgotten by ``lam``), the report, the new estimate."""
    row[KSNR] *= lam
    row[SEXC] *= lam
    if x > 0.0 and not math.isnan(snr_db):
        _add_report(row, ep, x, snr_db)
    row[XHAT] = censored_mle(row[KSNR], row[B], row[A], row[SEXC], row[XHAT])
    row[P] = -math.expm1(-row[XHAT])


@jit
def report_bin_db(snr_db: float, ep: np.ndarray) -> tuple[float, float]:
    """The interval [lo, hi) (dB) of true SNRs that a radio reports as ``snr_db``: one
    step wide around it, open below the bottom of the range and above its top (where
    reports are clipped); a single point when reports are exact (step 0)."""
    step = ep[EP_STEP_DB]
    if step <= 0.0:
        return snr_db, snr_db
    lo = snr_db - 0.5 * step
    hi = snr_db + 0.5 * step
    if snr_db <= ep[EP_MIN_DB]:
        lo = -math.inf
        hi = (math.floor(ep[EP_MIN_DB] / step) + 0.5) * step
    if snr_db >= ep[EP_MAX_DB]:
        hi = math.inf
        lo = (math.ceil(ep[EP_MAX_DB] / step) - 0.5) * step
    return lo, hi


@jit
def truncated_mean(w: float, g: float) -> float:
    """Mean of an exponential of mean ``g`` conditioned on being below ``w`` (g = inf:
    w / 2, uniform; g = 0: 0)."""
    if w <= 0.0 or g <= 0.0:
        return 0.0
    if math.isinf(g):
        return 0.5 * w
    z = w / g
    if z < 1e-5:
        return w * (0.5 - z / 12.0)
    return g - w / math.expm1(z)


@jit
def _add_report(row: np.ndarray, ep: np.ndarray, x: float, snr_db: float) -> None:
    """A received packet reported at ``snr_db``: its bin, in units of gamma_th, is
    [a, b) with a >= 1 (it was received). A bounded bin adds its excess a - 1 plus the
    mean excess inside the bin under the current estimate (one EM step, an interval
    observation); the top bin adds its lower bound only (right-censored, exact)."""
    lo, hi = report_bin_db(snr_db, ep)
    g_th = ep[EP_GAMMA_TH]
    a = 10.0 ** (lo / 10.0) / g_th
    b = 10.0 ** (hi / 10.0) / g_th
    if a < 1.0:
        a = 1.0
    if b <= 1.0:  # reported below the threshold yet received: taken at the threshold
        row[KSNR] += x
        return
    if math.isinf(b):
        row[SEXC] += x * (a - 1.0)
        return
    g = 1.0 / row[XHAT] if row[XHAT] > 0.0 else math.inf
    row[KSNR] += x
    row[SEXC] += x * (a - 1.0 + truncated_mean(b - a, g))


@jit
def censored_mle(k: float, m: float, r: float, s: float, x_start: float = 0.0) -> float:
    """x = gamma_th / mean SNR maximising the censored likelihood
    ``k log x - x (r + s) + m log(1 - e^-x)`` of ``r`` received packets (``k`` of them
    with their SNR, excess ``s`` over the threshold in units of gamma_th) and ``m``
    lost ones. Its score ``k/x + m/(e^x - 1) - (r + s)`` is convex and decreasing in
    x, and still positive at ``x0 = (k + m) / (r + s + m/2)`` (``x/(e^x - 1) >= 1 -
    x/2``), so the root is at least x0 and Newton from any point in [x0, root] rises
    monotonically to it; from beyond the root one step lands below it, and is clamped
    to x0. ``x_start`` (e.g. the previous root; 0: none) is where Newton starts when
    it is above x0. 0 when nothing was lost or known of an SNR, inf when nothing was
    received."""
    if k + m <= 0.0:
        return 0.0
    if r + s <= 0.0:
        return math.inf
    if m <= 0.0:
        return k / (r + s)
    if k <= 0.0:
        return math.log1p(m / (r + s))
    x0 = (k + m) / (r + s + 0.5 * m)
    x = x_start if x0 < x_start < math.inf else x0
    for _ in range(100):
        if x > 700.0:  # e^x beyond a float (it overflows at 709.8): 1/(e^x - 1) = e^-x to the last bit
            lost = m * math.exp(-x)
            dlost = lost
        else:
            em = math.expm1(x)
            lost = m / em
            dlost = lost * (1.0 + 1.0 / em)  # d/dx 1/(e^x - 1) = -e^x / (e^x - 1)^2
        f = k / x + lost - (r + s)
        fp = -k / (x * x) - dlost
        if fp == 0.0:  # the slope underflows (e^-x is 0 beyond 745, or the sums are forgotten to denormals)
            if f < 0.0 and x > x0:  # beyond the root (a start too large): from x0, below it, Newton rises to it
                x = x0
                continue
            break  # at a root this large (P_out = 1)
        step = f / fp
        x -= step
        if x < x0:
            x = x0
        if abs(step) <= 1e-13 * x:
            break
    return x


@jit
def est_value(row: np.ndarray, ep: np.ndarray) -> float:
    """Estimated outage probability of the link."""
    kind = int(ep[EP_KIND])
    if kind == RAW or kind == EWMA or kind == EWMA_TIME or kind == SNR or kind == EXTERNAL:
        return row[P]
    if kind == WINDOW:
        return row[WSUM] / row[WLEN] if row[WLEN] > 0 else 0.0
    if kind == BETA:
        return row[B] / (row[A] + row[B])
    raise ValueError("estimator est_value: unknown kind code")


@jit
def est_run(row: np.ndarray, win: np.ndarray, ep: np.ndarray, x: np.ndarray,
            snr_db: np.ndarray, t: np.ndarray, out: np.ndarray) -> None:
    """Samples ``x[i]`` with SNR ``snr_db[i]`` (dB, NaN: none) at send times ``t[i]``
    (s) in turn; ``out[i]``: the estimate after sample i."""
    for i in range(x.shape[0]):
        _sample(row, win, ep, x[i], snr_db[i], t[i])
        out[i] = est_value(row, ep)


#: a sequence number counts the sender's lives in its high part: life * EPOCH + seq (its count within the life)
EPOCH = 4294967296.0


@jit_inline
def _observe(row: np.ndarray, win: np.ndarray, ep: np.ndarray, new: bool, seq: float,
             t_send: float, snr_db: float) -> int:
    """The body of :func:`observe_packet_snr` and :func:`observe_packet`. It takes the
    packet's sample in one place: every call of :func:`_sample` is inlined with every
    estimator's update, a copy that takes numba a second to compile. The beacons missed in
    a gap are :func:`_missed_until`'s, each at its share of the time since the last one."""
    if not new and math.floor(seq / EPOCH) > math.floor(row[LAST_SEQ] / EPOCH):
        new = True
    arrival = IN_ORDER
    if new:
        row[RECEIVED] = 0.0
        row[MISSED] = 0.0
        est_reset(row, ep)
        arrival = NEW_LINK
    elif seq <= row[ACCOUNTED]:
        if seq > row[LAST_SEQ]:  # counted missed for silence, but it came after all
            row[LAST_SEQ] = seq
            row[LAST_T] = t_send
        return STALE
    elif seq - row[ACCOUNTED] > 1.0:
        _missed_until(row, win, ep, seq - 1.0, (t_send - row[LAST_T]) / (seq - row[LAST_SEQ]))
        arrival = AFTER_GAP
    _sample(row, win, ep, 1.0, snr_db, t_send)
    row[RECEIVED] += 1.0
    row[LAST_SEQ] = seq
    row[LAST_T] = t_send
    row[ACCOUNTED] = seq
    return arrival


@jit
def observe_packet_snr(row: np.ndarray, win: np.ndarray, ep: np.ndarray, new: bool,
                       seq: float, t_send: float, snr_db: float) -> int:
    """Account for a packet (seq, t_send) of the link received with the reported SNR
    ``snr_db`` (dB; NaN: none); returns its arrival class. A packet of a later life of
    the sender (a higher life) starts the link anew. Beacons missed in a gap count as
    lost samples before it (in the ``snr`` kind's likelihood too)."""
    return _observe(row, win, ep, new, seq, t_send, snr_db)


@jit
def observe_packet(row: np.ndarray, win: np.ndarray, ep: np.ndarray, new: bool,
                   seq: float, t_send: float) -> int:
    """:func:`observe_packet_snr` without a reported SNR."""
    return _observe(row, win, ep, new, seq, t_send, math.nan)


@jit_inline
def observe_silence(row: np.ndarray, win: np.ndarray, ep: np.ndarray, now: float,
                    interval: float, max_delay: float) -> int:
    """Count beacons due by ``now`` (s) that did not come; returns how many. The check
    is inlined where it is called (every slot, every tick), the samples are not."""
    due = ticks_in(now - max_delay - row[LAST_T], interval)
    expected = row[LAST_SEQ] + due
    if row[ACCOUNTED] >= expected:
        return 0
    return _missed_until(row, win, ep, expected, interval)


@jit
def _missed_until(row: np.ndarray, win: np.ndarray, ep: np.ndarray, expected: float, interval: float) -> int:
    """Take a lost sample for each beacon after the last accounted for up to ``expected``
    (a sequence number), each at the time it was due; returns how many."""
    count = 0
    while row[ACCOUNTED] < expected:
        row[ACCOUNTED] += 1.0
        _sample(row, win, ep, 0.0, math.nan,
                row[LAST_T] + (row[ACCOUNTED] - row[LAST_SEQ]) * interval)
        row[MISSED] += 1.0
        count += 1
    return count
