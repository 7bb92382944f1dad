"""Outage estimators from received packets (Remark 2 of the paper; SPEC 2.5, 2.8, 2.9).

Each estimator takes samples ``x`` = 1 (packet received) or 0 (missed), each
stamped with the send time it refers to (s), and estimates ``P_out = 1 - E[x]``;
the ``snr`` kind also reads the SNR (dB) each received packet was reported with.
For a stationary link of outage ``p`` (``q = 1 - p``) with independent samples one
beacon interval ``T`` (s) apart, ``L = exp(-T/tau)``, ``x = -ln q``:

========== ===================================== ================================= ====================
estimator  estimate                              variance of the estimate          mean lag
========== ===================================== ================================= ====================
raw        1 - x_n                               p (1 - p)                         0
ewma       p_n = p_{n-1} + alpha (1 - x_n - p)   alpha / (2 - alpha) p (1 - p)     (1 - alpha)/alpha T
window     1 - mean of the last N samples        p (1 - p) / N                     (N - 1)/2 T
beta       b / (a + b), a <- lam a + x,          ~ (1 - lam)/(1 + lam) p (1 - p)   lam / (1 - lam) T
           b <- lam b + 1 - x (prior a0, b0)
ewma_time  as beta with lam = exp(-dt/tau) over  (1 - L)/(1 + L) p (1 - p)         L/(1 - L) T
           the send-time gap dt, no prior        ~ p (1 - p) T / (2 tau)           ~ tau - T/2
snr        1 - exp(-x_hat), x_hat the censored   (1 - L)/(1 + L) x^2 q p/(p + x^2) L/(1 - L) T for small
           ML of gamma_th / mean SNR from sums   = ewma_time's / (1 + p / x^2):    changes (a fall of
           forgotten as ewma_time's (below)      /20, /3.4, /1.7 at p .05, .3, .6  the SNR: slower)
========== ===================================== ================================= ====================

Measured (radios/ESTIMATORS.md, ``experiments/snr_estimator``; 1 dB reports, P_out =
0.1, RMS error against the true P_out, the first four kinds at their defaults):

============================ ======= ======= ======= ======= ============= ============
fading                       raw     ewma    window  beta    ewma_time 1 s snr 1 s
============================ ======= ======= ======= ======= ============= ============
independent, 1 kHz           0.300   0.048   0.043   0.048   0.0068        0.0021
independent, 100 Hz          0.300   0.048   0.043   0.048   0.021         0.0068
Gauss-Markov 8 Hz, 1 kHz     0.300   0.260   0.261   0.260   0.113         0.087
Gauss-Markov 8 Hz, 100 Hz    0.300   0.089   0.082   0.089   0.042         0.026
============================ ======= ======= ======= ======= ============= ============

Bias: nil for the counting kinds; ``snr`` has a small-sample bias of about +c/(f tau)
relative (c = 0.5, 0.35, 0.2 at p = 0.05, 0.3, 0.6; f the beacon rate, Hz) and none
from 1 dB reports (bins are intervals). Under correlated fading a counting estimate of
memory tau has about ``2 tau / T_int`` independent samples, ``T_int`` the integrated
correlation time of the loss indicator (0.39 s for 8 Hz Doppler in the radio's
Gauss-Markov chain at 1 kHz, 0.041 s at 100 Hz), instead of ``2 tau / T``; the
variance is ``(1 - L)/(1 + L) [C(0) + 2 sum_k L^k C(k)]`` with C the indicator's
autocovariance, which the measured RMS errors match to 3 %. The snr estimator's gain
then falls from ``1 + p/x^2`` to about that times ``T_int / T_h`` (``T_h`` the
correlation time of |h|^2: 1.6 s and 0.16 s): 1.7 to 2.7 instead of 10 at p = 0.1.

A dither of angular frequency ``w0`` seen through an estimator of mean lag
``L`` is delayed by the phase ``w0 L``; a window of length ``N T`` has a null at
``w0 N T = 2 pi`` (SPEC 2.5). The raw indicator leaves all averaging to the
extremum seeker's own filters and adds no lag. The per-sample kinds' memory is in
samples, so the same parameters mean 10 times less memory in seconds at 1 kHz than at
100 Hz; ``ewma_time`` and ``snr`` forget by time (``tau``, s) and mean the same thing at
every beacon rate.

The ``snr`` estimator (SPEC 2.9): under Rayleigh fading the SNR is exponential of mean
``gamma_bar``; a packet is lost when it is below ``gamma_th = 2^delta - 1``. With ``r``
received packets, ``k`` of them with a reported SNR (excess ``s`` over gamma_th in units
of gamma_th, summed) and ``m`` lost, the log-likelihood of ``x = gamma_th/gamma_bar`` is
``k log x - x (r + s) + m log(1 - e^-x)``; its maximum (Newton, from below: the score
is convex and decreasing) gives ``P_out = 1 - e^-x``. A report of ``R`` dB means an SNR
in ``[R - step/2, R + step/2)``: it adds the mean excess in that bin under the current
estimate (one EM step; its fixed point is the interval likelihood's maximum); a report
at the top of the range is right-censored; a received packet without a report counts
as received only. The counts are forgotten like ewma_time's.

The arithmetic lives in :mod:`radios._est_kernel` (compiled), shared with the
co-simulation's agents; the classes here are its Python face.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from radios import _est_kernel as E
from radios import _validate as v
from radios.radio import SnrReport

#: every built-in estimator kind, in the compiled kernel's order
KINDS: tuple[str, ...] = tuple(E.KINDS)
#: the built-in kinds, and ``external``: the caller writes the estimate (a user's
#: estimator, written by the code that calls the kernels; :func:`radios._est_kernel.external_taken`)
EstimatorKind = Literal["raw", "ewma", "window", "beta", "ewma_time", "snr", "external"]
#: the kinds that forget by time (``tau``, s) rather than per sample
TIMED = tuple(k.name.lower() for k in E.Kind if k.timed)


def crlb_variance(p: float) -> float:
    """Cramér-Rao bound on the variance of an outage estimate from one Rayleigh-faded
    packet whose SNR is known when it is received: ``x^2 q (1-q) / (1 - q + x^2)``
    with ``q = 1 - p``, ``x = -ln q`` (the SNR estimator reaches it for many samples;
    loss counting has ``p (1 - p)``)."""
    q = 1.0 - v.open_unit("p", p)
    x = -math.log(q)
    return x * x * q * (1.0 - q) / (1.0 - q + x * x)


def snr_gain(p: float) -> float:
    """How many times lower the SNR estimator's variance is than loss counting's at
    equal sample count, for many samples: ``1 + p / ln(1 - p)^2`` (20 at p = 0.05, 3.4
    at 0.3, 1.7 at 0.6)."""
    return p * (1.0 - p) / crlb_variance(p)


@dataclass(frozen=True)
class EstimatorParams:
    """Which estimator, and its parameters (unused ones are ignored)."""

    kind: EstimatorKind = "ewma"
    alpha: float = 0.05  #: ewma gain per sample, in (0, 1]
    window: int = 50  #: window length, samples
    forgetting: float = 0.95  #: beta forgetting factor per sample
    prior_success: float = 1.0  #: beta prior pseudo-count of successes
    prior_loss: float = 0.0  #: beta prior pseudo-count of losses
    tau: float = 1.0  #: ewma_time and snr: forgetting time constant, s (inf: never forget)
    delta: float = 2.0  #: snr: the link's rate threshold, bit/s/Hz (= channel.delta)
    #: snr: how the radio reports the SNR of a received packet (None: exactly)
    report: SnrReport | None = field(default_factory=SnrReport)
    external_lag: float = 0.0  #: external: the caller's estimate's mean lag behind its input, s (its own word)

    def __post_init__(self) -> None:
        if self.kind not in E.KINDS and self.kind != "external":
            raise ValueError(
                "estimator.kind must be raw, ewma, window, beta, ewma_time or snr, got "
                f"{self.kind!r}"
            )
        a = v.finite("estimator.alpha", self.alpha)
        if not 0.0 < a <= 1.0:
            raise ValueError(f"estimator.alpha must be in (0, 1], got {self.alpha!r}")
        v.positive_int("estimator.window", self.window)
        v.open_unit("estimator.forgetting", self.forgetting)
        v.non_negative("estimator.prior_success", self.prior_success)
        v.non_negative("estimator.prior_loss", self.prior_loss)
        if self.prior_success + self.prior_loss <= 0.0:
            raise ValueError(
                "estimator.prior_success + estimator.prior_loss must be > 0, got "
                f"{self.prior_success!r} + {self.prior_loss!r}"
            )
        v.positive_or_inf("estimator.tau", self.tau)
        v.non_negative("estimator.external_lag", self.external_lag)
        if self.kind == "snr":  # a threshold of 0 dB-linear (delta = 0) has no outage
            v.positive("estimator.delta", self.delta)
        else:
            v.non_negative("estimator.delta", self.delta)
        if self.report is not None and not isinstance(self.report, SnrReport):
            raise ValueError(f"estimator.report must be an SnrReport or None, got {self.report!r}")

    @property
    def timed(self) -> bool:
        """Forgets by time (tau, s) rather than per sample."""
        return self.kind in TIMED

    @property
    def gamma_th(self) -> float:
        """SNR threshold of the outage event, ``2^delta - 1`` (linear)."""
        return 2.0**self.delta - 1.0

    def _per_sample(self, what: str) -> None:
        if self.kind == "external":
            raise ValueError(f"estimator.kind 'external' is the caller's: {what} is not known here")
        if self.timed:
            raise ValueError(
                f"estimator.kind {self.kind!r} forgets by time, not per sample: {what} "
                "depends on the beacon interval (use lag_s or variance)"
            )

    @property
    def lag_samples(self) -> float:
        """Mean lag of the estimate behind the input, in samples (see table); per-sample
        kinds only."""
        self._per_sample("its lag in samples")
        return {
            "raw": 0.0,
            "ewma": (1.0 - self.alpha) / self.alpha,
            "window": (self.window - 1) / 2.0,
            "beta": self.forgetting / (1.0 - self.forgetting),
        }[self.kind]

    def variance_factor(self) -> float:
        """Variance of the estimate over p (1 - p) for i.i.d. input (see table); per-sample
        kinds only."""
        self._per_sample("its variance factor")
        return {
            "raw": 1.0,
            "ewma": self.alpha / (2.0 - self.alpha),
            "window": 1.0 / self.window,
            "beta": (1.0 - self.forgetting) / (1.0 + self.forgetting),
        }[self.kind]

    def decay(self, interval: float) -> float:
        """Weight ``exp(-T/tau)`` of a sample one beacon interval ``T`` (s) older, for
        the timed kinds."""
        return math.exp(-v.positive("interval", interval) / self.tau)

    def lag_s(self, interval: float) -> float:
        """Mean lag (s) of the estimate behind the input for samples every ``interval``
        s: the table's lag times T; ``lam / (1 - lam) T`` with ``lam = exp(-T/tau)``
        (about tau - T/2) for the timed kinds; for ``external`` (the caller's estimate, whose
        lag is not known here) the lag the caller declares, ``external_lag``."""
        if self.kind == "external":
            return self.external_lag
        if not self.timed:
            return self.lag_samples * v.positive("interval", interval)
        lam = self.decay(interval)
        return math.inf if lam >= 1.0 else lam / (1.0 - lam) * interval

    def variance(self, p: float, interval: float) -> float:
        """Variance of the estimate of a stationary link of outage ``p`` with i.i.d.
        samples every ``interval`` s (many samples; Rayleigh fading for ``snr``, whose
        reports are taken as exact: 1 dB steps add a few percent)."""
        pp = v.probability("p", p)
        if not self.timed:
            v.positive("interval", interval)
            return self.variance_factor() * pp * (1.0 - pp)
        lam = self.decay(interval)
        per_sample = crlb_variance(pp) if self.kind == "snr" and 0.0 < pp < 1.0 else pp * (1.0 - pp)
        return (1.0 - lam) / (1.0 + lam) * per_sample

    def array(self) -> npt.NDArray[np.float64]:
        """The compiled kernel's parameter vector (:data:`radios._est_kernel.EP_FIELDS`)."""
        rep = self.report
        step, lo, hi = (0.0, -math.inf, math.inf) if rep is None else (rep.step_db, rep.min_db,
                                                                         rep.max_db)
        return np.array(
            [E.Kind[self.kind.upper()], self.alpha, self.window, self.forgetting,
             self.prior_success, self.prior_loss, self.tau, self.gamma_th, step, lo, hi],
            dtype=np.float64,
        )

    def make(self) -> OutageEstimator:
        return OutageEstimator(self)


class OutageEstimator:
    """One link's estimator: feed samples with :meth:`update` (or :meth:`run`), read
    :attr:`value`."""

    def __init__(self, params: EstimatorParams) -> None:
        self.params = params
        self._ep = params.array()
        self._row = np.zeros(E.ROW)
        self._win = np.zeros(params.window)
        E.est_reset(self._row, self._ep)

    def update(self, success: float, t_send: float, snr_db: float = math.nan) -> None:
        """Add one sample (1 received, 0 missed) referring to send time ``t_send`` (s),
        with the SNR the packet was reported received with (dB; NaN: none)."""
        E.est_update_snr(self._row, self._win, self._ep, float(success), float(snr_db),
                         float(t_send))

    def run(self, success: npt.ArrayLike, t_send: npt.ArrayLike,
            snr_db: npt.ArrayLike | None = None) -> npt.NDArray[np.float64]:
        """:meth:`update` with each sample in turn (one compiled loop); returns the
        estimate after each. ``snr_db``: dB per sample, NaN or None for none."""
        x = np.ascontiguousarray(success, dtype=np.float64)
        t = np.ascontiguousarray(np.broadcast_to(np.asarray(t_send, dtype=np.float64), x.shape))
        s = np.full(x.shape, math.nan) if snr_db is None else np.ascontiguousarray(
            np.broadcast_to(np.asarray(snr_db, dtype=np.float64), x.shape))
        out = np.empty(x.shape)
        E.est_run(self._row, self._win, self._ep, x, s, t, out)
        return out

    @property
    def n(self) -> int:
        return int(self._row[E.N])

    @property
    def t_sample(self) -> float:
        """Send time (s) of the latest sample."""
        return float(self._row[E.T_SAMPLE])

    @property
    def value(self) -> float:
        """Estimated outage probability."""
        return float(E.est_value(self._row, self._ep))

    @property
    def mean_snr(self) -> float:
        """``snr`` kind: the estimated mean SNR of the link (linear; inf while nothing was
        lost or reported); NaN for the other kinds."""
        if self.params.kind != "snr":
            return math.nan
        x = float(self._row[E.XHAT])
        return self.params.gamma_th / x if x > 0.0 else math.inf
