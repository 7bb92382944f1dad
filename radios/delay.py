"""Per-packet delay: a fixed latency plus a jitter from a named distribution.

A delay model maps a uniform draw ``u`` in (0, 1) to a delay in seconds by an
inverse CDF, so that it can be evaluated in the vectorized, counter-based path
(:mod:`radios.rng`). Every model knows its bounds (used for the lookahead of the
conservative synchronization and for timestamp plausibility checks) and its
first two moments (used by the statistical tests).

Presets from the paper's Remark 1 (the paper gives worst cases only; the shapes
here are our reading, documented so that they can be replaced):

* ``wirelesshart``: two-hop WirelessHART with retries, "up to 60 ms": a 10 ms
  minimum (one slot per hop of 5 ms) plus a jitter uniform over [0, 50] ms.
* ``wifi-adhoc``: 802.11 single hop, "latency up to 10 ms and jitter up to
  13 ms": a 10 ms latency plus a jitter uniform over [0, 13] ms.
* ``ideal``: no delay at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from radios import _validate as v

DelayKind = Literal["constant", "uniform", "normal", "exponential"]
#: kernel codes of the kinds (see :mod:`radios._kernels`)
KIND_CODES: dict[str, int] = {"constant": 0, "uniform": 1, "normal": 2, "exponential": 3}


@dataclass(frozen=True)
class DelayModel:
    """delay = latency + jitter, seconds.

    * ``constant``: jitter 0.
    * ``uniform``: jitter ~ U[0, jitter].
    * ``normal``: jitter ~ N(jitter_mean, jitter_std) truncated to [0, jitter].
    * ``exponential``: jitter ~ Exp(mean jitter_mean) truncated to [0, jitter].

    ``jitter`` is thus always the largest jitter, so the delay lies in
    ``[latency, latency + jitter]``.
    """

    kind: DelayKind = "constant"
    latency: float = 0.0  #: s
    jitter: float = 0.0  #: largest jitter, s
    jitter_mean: float = 0.0  #: s, for normal and exponential
    jitter_std: float = 0.0  #: s, for normal

    def __post_init__(self) -> None:
        if self.kind not in KIND_CODES:
            raise ValueError(
                f"delay kind must be one of {sorted(KIND_CODES)}, got {self.kind!r}"
            )
        v.non_negative("delay.latency", self.latency)
        v.non_negative("delay.jitter", self.jitter)
        v.non_negative("delay.jitter_mean", self.jitter_mean)
        v.non_negative("delay.jitter_std", self.jitter_std)
        if self.kind == "normal" and self.jitter_std <= 0.0 and self.jitter > 0.0:
            raise ValueError(f"delay.jitter_std must be > 0 for a normal jitter, got {self.jitter_std!r}")
        if self.kind == "exponential" and self.jitter_mean <= 0.0 and self.jitter > 0.0:
            raise ValueError(
                f"delay.jitter_mean must be > 0 for an exponential jitter, got {self.jitter_mean!r}"
            )

    # -- bounds -----------------------------------------------------------------
    @property
    def min(self) -> float:
        """Smallest possible delay, s."""
        return self.latency

    @property
    def max(self) -> float:
        """Largest possible delay, s."""
        return self.latency + (0.0 if self.kind == "constant" else self.jitter)

    # -- inverse CDF ---------------------------------------------------------------
    @property
    def code(self) -> int:
        return KIND_CODES[self.kind]

    @property
    def kernel_params(self) -> npt.NDArray[np.float64]:
        """(latency, jitter, a, b, mean, std) for :func:`radios._kernels.delay_from_u`.

        For ``normal``: a, b = the standard normal CDF at the truncation bounds;
        for ``exponential``: a = mean, b = 1 - exp(-jitter / mean).
        """
        a = b = 0.0
        if self.kind == "normal" and self.jitter > 0.0:
            from scipy.special import ndtr  # here: scipy.special costs 0.2 s of CPU to import

            a = float(ndtr((0.0 - self.jitter_mean) / self.jitter_std))
            b = float(ndtr((self.jitter - self.jitter_mean) / self.jitter_std))
        elif self.kind == "exponential" and self.jitter > 0.0:
            a = self.jitter_mean
            b = -math.expm1(-self.jitter / self.jitter_mean)
        return np.array(
            [self.latency, self.jitter, a, b, self.jitter_mean, self.jitter_std], dtype=np.float64
        )

    def sample(self, u: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Delays (s) for uniform draws ``u`` in (0, 1), vectorized."""
        uu = np.asarray(u, dtype=np.float64)
        if self.kind == "constant" or self.jitter == 0.0:
            return np.full_like(uu, self.latency)
        if self.kind == "uniform":
            return self.latency + self.jitter * uu
        lat, _, a, b, _, _ = self.kernel_params
        if self.kind == "normal":
            from scipy.special import ndtri

            z = ndtri(a + (b - a) * uu)
            return lat + np.clip(self.jitter_mean + self.jitter_std * z, 0.0, self.jitter)
        return lat + np.minimum(-a * np.log1p(-b * uu), self.jitter)

    # -- moments (for tests and reports) -----------------------------------------
    def moments(self) -> tuple[float, float]:
        """Mean (s) and variance (s^2) of the delay, exact for every kind."""
        lat, j = self.latency, self.jitter
        if self.kind == "constant" or j == 0.0:
            return lat, 0.0
        if self.kind == "uniform":
            return lat + j / 2.0, j * j / 12.0
        if self.kind == "normal":
            from scipy.stats import truncnorm

            s = self.jitter_std
            m, var = truncnorm.stats((0 - self.jitter_mean) / s, (j - self.jitter_mean) / s,
                                     loc=self.jitter_mean, scale=s, moments="mv")
            return lat + float(m), float(var)
        from scipy.stats import truncexpon

        m, var = truncexpon.stats(j / self.jitter_mean, scale=self.jitter_mean, moments="mv")
        return lat + float(m), float(var)


PRESETS: dict[str, DelayModel] = {
    "ideal": DelayModel("constant", 0.0, 0.0),
    "wirelesshart": DelayModel("uniform", latency=0.010, jitter=0.050),
    "wifi-adhoc": DelayModel("uniform", latency=0.010, jitter=0.013),
}


def preset(name: str) -> DelayModel:
    """A named delay preset (see the module docstring)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown delay preset {name!r}; known: {sorted(PRESETS)}") from None
