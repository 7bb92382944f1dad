"""Outage estimators from per-packet success indicators (Remark 2 of the paper).

Each estimator takes samples ``x`` = 1 (packet received) or 0 (missed), each
stamped with the send time it refers to, and estimates ``P_out = 1 - E[x]``.
For a stationary link with success probability ``q = 1 - p`` and samples one
beacon interval ``T`` apart:

========== ===================================== ============================== ==================
estimator  estimate                              variance of the estimate        mean lag
========== ===================================== ============================== ==================
raw        1 - x_n                               p (1 - p)                       0
ewma       p_n = p_{n-1} + alpha (1 - x_n - p)   alpha / (2 - alpha) p (1 - p)   (1 - alpha)/alpha T
window     1 - mean of the last N samples        p (1 - p) / N                   (N - 1)/2 T
beta       b / (a + b), a <- lam a + x,          ~ (1 - lam)/(1 + lam) p (1 - p) lam / (1 - lam) T
           b <- lam b + 1 - x (prior a0, b0)
========== ===================================== ============================== ==================

A dither of angular frequency ``w0`` seen through an estimator of mean lag
``L`` is delayed by the phase ``w0 L``; a window of length ``N T`` has a null at
``w0 N T = 2 pi`` (SPEC 2.5). The raw indicator leaves all averaging to the
extremum seeker's own filters and adds no lag.

The arithmetic lives in :mod:`radios._est_kernel` (compiled), shared with the
co-simulation's agents; the classes here are its Python face.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from radios import _est_kernel as E
from radios import _validate as v

EstimatorKind = Literal["raw", "ewma", "window", "beta"]


@dataclass(frozen=True)
class EstimatorParams:
    """Which estimator, and its parameters (unused ones are ignored)."""

    kind: EstimatorKind = "ewma"
    alpha: float = 0.05  #: ewma gain per sample, in (0, 1]
    window: int = 50  #: window length, samples
    forgetting: float = 0.95  #: beta forgetting factor per sample
    prior_success: float = 1.0  #: beta prior pseudo-count of successes
    prior_loss: float = 0.0  #: beta prior pseudo-count of losses

    def __post_init__(self) -> None:
        if self.kind not in E.KINDS:
            raise ValueError(
                f"estimator.kind must be raw, ewma, window or beta, got {self.kind!r}"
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

    @property
    def lag_samples(self) -> float:
        """Mean lag of the estimate behind the input, in samples (see table)."""
        return {
            "raw": 0.0,
            "ewma": (1.0 - self.alpha) / self.alpha,
            "window": (self.window - 1) / 2.0,
            "beta": self.forgetting / (1.0 - self.forgetting),
        }[self.kind]

    def variance_factor(self) -> float:
        """Variance of the estimate over p (1 - p) for i.i.d. input (see table)."""
        return {
            "raw": 1.0,
            "ewma": self.alpha / (2.0 - self.alpha),
            "window": 1.0 / self.window,
            "beta": (1.0 - self.forgetting) / (1.0 + self.forgetting),
        }[self.kind]

    def array(self) -> npt.NDArray[np.float64]:
        """The compiled kernel's parameter vector."""
        return np.array(
            [E.KINDS[self.kind], self.alpha, self.window, self.forgetting,
             self.prior_success, self.prior_loss],
            dtype=np.float64,
        )

    def make(self) -> OutageEstimator:
        return OutageEstimator(self)


class OutageEstimator:
    """One link's estimator: feed samples with :meth:`update`, read :attr:`value`."""

    def __init__(self, params: EstimatorParams) -> None:
        self.params = params
        self._ep = params.array()
        self._row = np.zeros(E.ROW)
        self._win = np.zeros(params.window)
        E.est_reset(self._row, self._ep)

    def update(self, success: float, t_send: float) -> None:
        """Add one sample (1 received, 0 missed) referring to send time ``t_send`` (s)."""
        E.est_update(self._row, self._win, self._ep, float(success), float(t_send))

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
