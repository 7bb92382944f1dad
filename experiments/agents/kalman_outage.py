"""A Kalman-filter outage estimator in plain Python, for estimator.kind (cosim/docs/agents.md)."""

import math


class Kalman:
    """The link's outage probability p as a random walk (variance ``q`` per second), each
    beacon a Bernoulli measurement of it (missed: 1, received: 0, of variance p (1 - p)):
    a scalar Kalman filter. Its state: (estimate, its variance, time of the last update)."""

    q = 0.02  #: random-walk variance of p, 1/s
    p0, v0 = 0.0, 0.1  #: prior estimate and variance of a link that starts
    r_min = 0.01  #: smallest variance of one measurement (p near 0 or 1)

    def initial(self):
        return (self.p0, self.v0, math.nan)

    def update(self, state, received, missed, snr_db, t):
        """The samples since the last update: ``received`` came, ``missed`` did not; ``t``:
        the latest one's send time (s). The SNR is not read."""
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
