"""A Newton-type extremum seeker in plain Python, for esc.variant, its fields esc.params (cosim/docs/agents.md)."""

from dataclasses import dataclass

from cosim.model.esc import Field

R_HAT, XI, ETA, HESS = int(Field.R_HAT), int(Field.XI), int(Field.ETA), int(Field.HESS)


@dataclass(frozen=True)
class Newton:
    """r_hat' = -k G / min(H, -h_min), the gradient G ~ J' and the Hessian H ~ J'' of J
    demodulated from the dither (Ghaffari, Krstic and Nesic 2012): near the optimum the
    estimate error decays at the rate k whatever the curvature of J."""

    a: float = 0.5  #: the dither amplitude, m (esc.a)
    k: float = 1.0  #: Newton rate, 1/s
    w_l: float = 4.0  #: low-pass of G and H, rad/s
    w_h: float = 25.0  #: washout of J, rad/s
    h_min: float = 1e-3  #: smallest |H| the step divides by, J / m^2
    rate_max: float = 50.0  #: largest |r_hat'|, m/s
    r_lo: float = 1.0  #: lower bound of r_hat, m
    r_hi: float = 450.0  #: upper bound of r_hat, m

    def step(self, x, j, r, t, dt, s):
        """The link's state ``dt`` (s) later; ``s = sin(w t - phi)``, the demodulating dither."""
        a, wl, y = self.a, self.w_l, x.tolist()  # Python floats: faster than numpy's one by one
        hp = j - y[ETA]  # J less its running mean
        y[ETA] += dt * self.w_h * hp
        h = min(y[HESS], -self.h_min)  # J is concave at its maximum
        rate = min(max(-self.k * y[XI] / h, -self.rate_max), self.rate_max)
        y[XI] += dt * wl * (hp * (2.0 / a) * s - y[XI])
        y[HESS] += dt * wl * (hp * (16.0 / (a * a)) * (s * s - 0.5) - y[HESS])
        y[R_HAT] = min(max(y[R_HAT] + dt * rate, self.r_lo), self.r_hi)
        return y
