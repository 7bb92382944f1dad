"""Direct integration: the paper's own simulation, for cross-checks and as a yardstick.

All agents are stepped at once with numpy on their true positions (ideal
communication: every agent knows every position at every step, no packets).
Same control law (eq. 10), extremum seeker (eq. 11, forward Euler, same bounds),
link birth and death rules and J sources ``model`` and ``oracle`` as the kernel;
neighbour rules ``range`` and ``fixed``. The kernel differs only by its
one-tick visibility rule: a beacon sent at t is seen at t + dt, so the kernel
uses neighbour positions one tick old and its links are born one tick later.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim import config
from cosim.config import build
from cosim.model import control
from radios import channel

Cfg = dict[str, dict[str, Any]]


def integrate(cfg: Cfg, sample_every: int | None = None) -> dict[str, npt.NDArray[Any]]:
    """Run the configuration's scenario; returns ``t``, ``positions`` (S, n, 2),
    ``r_hat`` and ``link`` (S, n, n: r_hat[i, j] and whether j is i's neighbour),
    and ``wall_s``."""
    ap = build.agent(cfg)
    if ap.j_source not in ("model", "oracle"):
        raise ValueError(f"direct integration supports esc.j_source model or oracle, got {ap.j_source!r}")
    if ap.nbr.rule not in ("range", "fixed"):
        raise ValueError(f"direct integration supports neighbours.rule range or fixed, got {ap.nbr.rule!r}")
    x = np.array(cfg["scenario"]["positions"], dtype=np.float64)
    n = x.shape[0]
    dt, steps = ap.dt, build.ticks(cfg, cfg["sim"]["duration"])
    every = sample_every or config.sample_ticks(cfg)
    e, ch = ap.esc, ap.channel
    allowed = np.zeros((n, n), dtype=bool)
    for a, b in ap.nbr.links:
        allowed[a, b] = allowed[b, a] = True
    eye = np.eye(n, dtype=bool)

    def jfun(r: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return channel.index(np.maximum(r, 1e-9), ch)

    link = np.zeros((n, n), dtype=bool)
    r_hat = np.zeros((n, n))
    xi = np.zeros((n, n))
    eta = np.zeros((n, n))
    ts, ps, rs, ls = [], [], [], []
    t0 = time.perf_counter()
    for k in range(steps + 1):
        t = k * dt
        diff = x[None, :, :] - x[:, None, :]  # x_j - x_i
        r = np.sqrt((diff**2).sum(axis=2))
        new = (r <= ap.nbr.range) & ~eye if ap.nbr.rule == "range" else allowed.copy()
        d = e.a * math.sin(e.omega0 * t)
        born = new & ~link
        r_hat = np.where(born, r, r_hat)
        xi = np.where(born, 0.0, xi)
        src_r = r_hat + d if ap.j_source == "model" else r
        j = jfun(src_r)
        eta = np.where(born, j, eta)
        link = new
        if k % every == 0 or k == steps:
            ts.append(t)
            ps.append(x.copy())
            rs.append(np.where(link, r_hat, np.nan))
            ls.append(link.copy())
        if k == steps:
            break
        u = _velocity(link, r_hat + d, r, diff, ap.control.mu)
        r_hat, xi, eta = _seek(r_hat, xi, eta, j, d, dt, e)
        x = x + dt * u
    wall = time.perf_counter() - t0
    return {"t": np.array(ts), "positions": np.array(ps), "r_hat": np.array(rs),
            "link": np.array(ls), "wall_s": np.array(wall)}


Mat = npt.NDArray[np.float64]


def _velocity(link: npt.NDArray[np.bool_], r_cmd: Mat, r: Mat, diff: Mat, mu: float) -> Mat:
    """Eq. (10) for every agent at once (m/s): ``r_cmd`` the commanded spacings (n, n),
    ``r`` the true ones, ``diff[i, j] = x_j - x_i`` (n, n, 2)."""
    w = np.where(link, 1.0 - r_cmd / np.maximum(r, 1e-9), 0.0)
    deg = link.sum(axis=1)
    return np.asarray(np.asarray(control.gain(mu, deg))[:, None] * np.einsum("ij,ijk->ik", w, diff))


def _seek(r_hat: Mat, xi: Mat, eta: Mat, j: Mat, d: float, dt: float, e: Any) -> tuple[Mat, Mat, Mat]:
    """One forward-Euler step of eq. (11) on every link, r_hat kept within its bounds."""
    xi_n = xi + dt * e.omega_l * ((j - eta) * d - xi)
    eta = eta + dt * e.omega_h * (j - eta)
    r_n = r_hat + dt * e.k * xi
    lo, hi = r_n < e.rhat_min, r_n > e.rhat_max
    xi = np.where((lo & (xi_n < 0)) | (hi & (xi_n > 0)), 0.0, xi_n)
    return np.clip(r_n, e.rhat_min, e.rhat_max), xi, eta
