"""Log-normal shadowing (dB): a reciprocal, spatially correlated term per link.

Each unordered link {i, j} has its own Gaussian random field over the positions of
its two endpoints, ``S_ij(p_lo, p_hi)`` in dB (``lo`` the smaller agent id), with

    E[S] = 0,  Var[S] = sigma_db**2,
    Cov[S(p_lo, p_hi), S(p_lo', p_hi')] = sigma_db**2 exp(-(|p_lo - p_lo'| + |p_hi - p_hi'|) / d_corr)

so that as the endpoints move the correlation decays as exp(-Δd/d_corr) over the
distance Δd travelled by the two of them (Gudmundson, Electron. Lett. 27(23), 1991).
It is added to the path loss of eq. 6: a packet's outage uses SNR(r)·10^(S/10), i.e.
``P_out = 1 - exp(-c r^nu_p 10^(-S/10))`` (:meth:`Shadowing.effective_distance`).

Construction: a spectral (sum-of-sinusoids) field,

    S = sigma_db sqrt(2/M) sum_m cos(k_m·p_lo + q_m·p_hi + phi_m),

with independent wavevectors ``k_m``, ``q_m`` drawn from the normalised 2-D spectrum of
exp(-r/d_corr), whose radial density is ``d² κ (1 + d² κ²)^(-3/2)`` (inverse CDF
``κ = sqrt((1 - u)^-2 - 1) / d_corr``), uniform directions, and uniform phases.
Over the ensemble of links this has exactly the covariance above (the cosine's mean
over the spectrum is the characteristic function exp(-|Δp|/d) of each factor); the
marginal is a sum of M arcsine terms, Gaussian to excess kurtosis -1.5/M.

Why this and not a Gauss-Markov chain stepped per packet: the field is a pure
function of ``(seed, link, p_lo, p_hi)``, so it is reciprocal by construction (both
directions evaluate the same field at the same arguments), it needs no state, and
every process of a deployment evaluates it identically from the two positions it
holds (the sender's from the beacon, the receiver's own), in any order. A chain
would depend on which packets stepped it, and the two directions of a link step at
different packets. Cost: M cosines per (packet, receiver) pair, ~25 ns each, and a
table of M wavevectors per link, drawn from :mod:`radios.rng` on first use. M = 16
by default: excess kurtosis -0.09, which a KS test on 20,000 links does not see,
for ~2.8 M pairs per CPU-second (M = 24: 1.7 M).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from radios import _kernels as K
from radios import _validate as v
from radios._fading_kernel import link_index
from radios.rng import Stream


@dataclass(frozen=True)
class Shadowing:
    """Log-normal shadowing: ``sigma_db`` (dB), decorrelation distance ``d_corr`` (m),
    ``terms`` sinusoids per link."""

    sigma_db: float = 6.0  #: standard deviation, dB
    d_corr: float = 20.0  #: decorrelation distance, m (correlation e^-1 after d_corr travelled)
    terms: int = 16  #: sinusoids per link

    def __post_init__(self) -> None:
        v.non_negative("shadowing.sigma_db", self.sigma_db)
        v.positive("shadowing.d_corr", self.d_corr)
        v.positive_int("shadowing.terms", self.terms)

    def correlation(self, travelled: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Correlation of S after the endpoints travelled ``travelled`` m in total."""
        return np.exp(-np.asarray(travelled, dtype=np.float64) / self.d_corr)


class ShadowField:
    """The shadowing of every link of ``n_agents`` agents under one seed."""

    def __init__(self, params: Shadowing, seed: int, n_agents: int) -> None:
        v.positive_int("n_agents", n_agents)
        self.params = params
        self.seed = seed
        self.n_agents = n_agents
        links = n_agents * (n_agents - 1) // 2
        # wavevectors (kx, ky, qx, qy) and phase of every term of every link, drawn on
        # first use (zeros are committed lazily, so a large team pays for its live links)
        self._table = np.zeros((max(links, 1), params.terms, 5), dtype=np.float64)
        self._ready = np.zeros(max(links, 1), dtype=np.bool_)

    def db(self, a: npt.NDArray[np.int64], b: npt.NDArray[np.int64],
           pa: npt.NDArray[np.float64], pb: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Shadowing (dB) of the links ``a[k]``-``b[k]`` with endpoints at ``pa[k]``,
        ``pb[k]`` ((k, 2) arrays, m). Symmetric: swapping (a, pa) with (b, pb) gives the
        same bits. A link of an agent to itself has 0."""
        a = np.ascontiguousarray(a, dtype=np.int64)
        b = np.ascontiguousarray(b, dtype=np.int64)
        pa = np.ascontiguousarray(pa, dtype=np.float64).reshape(-1, 2)
        pb = np.ascontiguousarray(pb, dtype=np.float64).reshape(-1, 2)
        out = np.empty(a.shape[0], dtype=np.float64)
        p = self.params
        shadow_db(self.seed, self.n_agents, self._table, self._ready, p.sigma_db, 1.0 / p.d_corr,
                  a, b, pa, pb, out)
        return out

    def effective_distance(self, distance: npt.NDArray[np.float64],
                           shadow_db_: npt.NDArray[np.float64], nu_p: float) -> npt.NDArray[np.float64]:
        """The distance whose path loss includes the shadowing: ``r 10^(-S/(10 nu_p))``,
        so that ``c r_eff^nu_p = c r^nu_p 10^(-S/10)`` (S = 0 gives r, bit for bit)."""
        return np.asarray(distance * 10.0 ** (-shadow_db_ / (10.0 * nu_p)), dtype=np.float64)


_S_KA = int(Stream.SHADOW_KA)
_S_KA_DIR = int(Stream.SHADOW_KA_DIR)
_S_KB = int(Stream.SHADOW_KB)
_S_KB_DIR = int(Stream.SHADOW_KB_DIR)
_S_PHASE = int(Stream.SHADOW_PHASE)


@K.jit
def _wavevector(seed: int, lo: int, hi: int, m: int, s_k: int, s_dir: int,
                inv_d: float) -> tuple[float, float]:
    """One wavevector (rad/m) from the normalised 2-D spectrum of exp(-r/d)."""
    w = 1.0 - K.to_unit(K.key_hash(seed, lo, hi, m, s_k))
    kappa = math.sqrt(1.0 / (w * w) - 1.0) * inv_d
    th = 2.0 * math.pi * K.to_unit(K.key_hash(seed, lo, hi, m, s_dir))
    return kappa * math.cos(th), kappa * math.sin(th)


@K.jit
def _fill(seed: int, lo: int, hi: int, inv_d: float, rows: np.ndarray) -> None:
    for m in range(rows.shape[0]):
        rows[m, 0], rows[m, 1] = _wavevector(seed, lo, hi, m, _S_KA, _S_KA_DIR, inv_d)
        rows[m, 2], rows[m, 3] = _wavevector(seed, lo, hi, m, _S_KB, _S_KB_DIR, inv_d)
        rows[m, 4] = 2.0 * math.pi * K.to_unit(K.key_hash(seed, lo, hi, m, _S_PHASE))


@K.jit
def shadow_db(seed: int, n: int, table: np.ndarray, ready: np.ndarray, sigma_db: float,
              inv_d: float, a: np.ndarray, b: np.ndarray, pa: np.ndarray, pb: np.ndarray,
              out: np.ndarray) -> None:
    """S (dB) of each link a[k]-b[k] at endpoint positions pa[k], pb[k] (m)."""
    m_terms = table.shape[1]
    norm = sigma_db * math.sqrt(2.0 / m_terms)
    for k in range(a.shape[0]):
        i = a[k]
        j = b[k]
        if i == j:
            out[k] = 0.0
            continue
        if i < j:
            lo, hi = i, j
            xl, yl, xh, yh = pa[k, 0], pa[k, 1], pb[k, 0], pb[k, 1]
        else:
            lo, hi = j, i
            xl, yl, xh, yh = pb[k, 0], pb[k, 1], pa[k, 0], pa[k, 1]
        row = link_index(lo, hi, n)
        t = table[row]
        if not ready[row]:
            _fill(seed, lo, hi, inv_d, t)
            ready[row] = True
        s = 0.0
        for m in range(m_terms):
            s += math.cos(t[m, 0] * xl + t[m, 1] * yl + t[m, 2] * xh + t[m, 3] * yh + t[m, 4])
        out[k] = norm * s
