"""A Kalman-filter outage estimator in plain Python: estimator.kind, its fields estimator.params."""

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Kalman:
    """The link's outage probability p as a random walk (variance ``q`` per second), each
    beacon a Bernoulli measurement of it (missed: 1, received: 0, of variance p (1 - p)):
    a scalar Kalman filter. Its state: (estimate, its variance, time of the last update)."""

    q: float = 0.02  #: random-walk variance of p, 1/s
    p0: float = 0.0  #: prior estimate of a link that starts
    v0: float = 0.1  #: its prior variance
    r_min: float = 0.01  #: smallest variance of one measurement (p near 0 or 1)
    lag: float = 0.07  #: mean lag behind p, s: about sqrt(T p (1 - p) / q), beacons every T s

    def initial(self):
        return (self.p0, self.v0, math.nan)

    def update(self, state, received, missed, snr_db, t):
        """The samples since the last: ``received`` came, ``missed`` did not, the latest sent at ``t`` (s)."""
        p, v, t0 = state
        if not math.isnan(t0):
            v += self.q * max(t - t0, 0.0)  # predict: p drifts
        n = received + missed
        if n:  # correct by the mean of n measurements
            k = v / (v + max(p * (1.0 - p), self.r_min) / n)
            p += k * (missed / n - p)
            v *= 1.0 - k
        return (min(max(p, 0.0), 1.0), v, t)

    def value(self, state):
        return state[0]
