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
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Literal

from radios import _validate as v

EstimatorKind = Literal["raw", "ewma", "window", "beta"]


@dataclass(frozen=True)
class EstimatorParams:
    """Which estimator, and its parameters (unused ones are ignored)."""

    kind: EstimatorKind = "ewma"
    alpha: float = 0.05  #: ewma gain per sample
    window: int = 50  #: window length, samples
    forgetting: float = 0.95  #: beta forgetting factor per sample
    prior_success: float = 1.0  #: beta prior pseudo-count of successes
    prior_loss: float = 0.0  #: beta prior pseudo-count of losses

    def __post_init__(self) -> None:
        if self.kind not in ("raw", "ewma", "window", "beta"):
            raise ValueError(
                f"estimator.kind must be raw, ewma, window or beta, got {self.kind!r}"
            )
        v.open_unit("estimator.alpha", self.alpha) if self.alpha != 1.0 else None
        v.positive_int("estimator.window", self.window)
        v.open_unit("estimator.forgetting", self.forgetting)
        v.non_negative("estimator.prior_success", self.prior_success)
        v.non_negative("estimator.prior_loss", self.prior_loss)
        if self.prior_success + self.prior_loss <= 0.0:
            raise ValueError("estimator.prior_success + estimator.prior_loss must be > 0")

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

    def make(self) -> OutageEstimator:
        return {"raw": Raw, "ewma": Ewma, "window": Window, "beta": Beta}[self.kind](self)


class OutageEstimator:
    """Base: tracks the number of samples and the send time of the latest one."""

    def __init__(self, params: EstimatorParams) -> None:
        self.params = params
        self.n = 0
        self.t_sample = float("nan")  #: send time (s) of the latest sample

    def update(self, success: float, t_send: float) -> None:
        """Add one sample (1 received, 0 missed) referring to send time ``t_send`` (s)."""
        self.n += 1
        self.t_sample = t_send
        self._update(success)

    def _update(self, x: float) -> None:
        raise NotImplementedError

    @property
    def value(self) -> float:
        """Estimated outage probability."""
        raise NotImplementedError


class Raw(OutageEstimator):
    def __init__(self, params: EstimatorParams) -> None:
        super().__init__(params)
        self._x = 1.0

    def _update(self, x: float) -> None:
        self._x = x

    @property
    def value(self) -> float:
        return 1.0 - self._x


class Ewma(OutageEstimator):
    def __init__(self, params: EstimatorParams) -> None:
        super().__init__(params)
        self._p = 0.0
        self._a = params.alpha

    def _update(self, x: float) -> None:
        # the first sample initialises the estimate; later ones filter
        self._p = (1.0 - x) if self.n == 1 else self._p + self._a * ((1.0 - x) - self._p)

    @property
    def value(self) -> float:
        return self._p


class Window(OutageEstimator):
    def __init__(self, params: EstimatorParams) -> None:
        super().__init__(params)
        self._buf: deque[float] = deque(maxlen=params.window)
        self._losses = 0.0

    def _update(self, x: float) -> None:
        if len(self._buf) == self._buf.maxlen:
            self._losses -= self._buf[0]
        self._buf.append(1.0 - x)
        self._losses += 1.0 - x

    @property
    def value(self) -> float:
        return self._losses / len(self._buf) if self._buf else 0.0


class Beta(OutageEstimator):
    def __init__(self, params: EstimatorParams) -> None:
        super().__init__(params)
        self._a = params.prior_success
        self._b = params.prior_loss
        self._lam = params.forgetting

    def _update(self, x: float) -> None:
        self._a = self._lam * self._a + x
        self._b = self._lam * self._b + (1.0 - x)

    @property
    def value(self) -> float:
        return self._b / (self._a + self._b)
