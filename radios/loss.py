"""Loss models with memory: Gilbert-Elliott bursts, time-correlated fading, blackouts.

Independent outage and independent extra loss are memoryless. The models here are
still pure functions of a packet's key, and all three are decided in the compiled
hot path (:func:`radios._kernels.decide_link`):

* **Blackouts** depend on ``(sender, receiver, t_send)`` only.
* **Gilbert-Elliott bursts** carry a state per directed link (sender, receiver) that
  evolves with the sender's sequence number. The state at ``seq`` is defined by the
  recursion over the counter-based draws of ``0..seq``
  (:func:`radios._loss_kernel.burst_bad`): evaluating a link's packets in order costs one
  step each, a gap one step per skipped number, going back in time a recursion from
  0. So a packet's fate never depends on the order in which it is asked for.
* **Correlated fading** (``CorrelatedFading``, model ``"clarke"``) is a gain per
  unordered link that is a function of ``(seed, link, t_send)`` (:mod:`radios.fading`):
  no state at all. The older Gauss-Markov chain stepped per packet (model
  ``"gauss-markov"``, :class:`FadingChain`) is kept for comparison; its memory in
  seconds depends on the beacon rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
import numpy.typing as npt

from radios import _loss_kernel as LK
from radios import _validate as v
from radios import rng
from radios.rng import Stream

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class GilbertElliott:
    """Two-state Markov loss, stepped once per packet of a link.

    ``p_gb``: P(good -> bad) per packet, ``p_bg``: P(bad -> good) per packet,
    ``loss_good`` and ``loss_bad``: loss probability in each state. The chain
    starts in its stationary distribution at sequence number 0.
    """

    p_gb: float = 0.01
    p_bg: float = 0.1
    loss_good: float = 0.0
    loss_bad: float = 1.0

    def __post_init__(self) -> None:
        v.probability("burst.p_gb", self.p_gb)
        v.probability("burst.p_bg", self.p_bg)
        v.probability("burst.loss_good", self.loss_good)
        v.probability("burst.loss_bad", self.loss_bad)
        if self.p_gb + self.p_bg <= 0.0:
            raise ValueError(
                f"burst.p_gb + burst.p_bg must be > 0, got {self.p_gb!r} + {self.p_bg!r}"
            )

    @property
    def pi_bad(self) -> float:
        """Stationary probability of the bad state."""
        return self.p_gb / (self.p_gb + self.p_bg)

    @property
    def mean_loss(self) -> float:
        """Stationary loss probability."""
        return (1.0 - self.pi_bad) * self.loss_good + self.pi_bad * self.loss_bad

    @property
    def mean_bad_run(self) -> float:
        """Mean sojourn in the bad state, packets (= mean burst length when
        loss_good = 0 and loss_bad = 1)."""
        return 1.0 / self.p_bg if self.p_bg > 0 else math.inf

    @staticmethod
    def with_mean_loss(mean_loss: float, mean_burst: float) -> GilbertElliott:
        """The Gilbert model (loss 0 in good, 1 in bad) of a given average loss and
        mean burst length (packets)."""
        m = v.open_unit("burst.mean_loss", mean_loss)
        b = v.finite("burst.mean_burst", mean_burst)
        if b < 1.0:
            raise ValueError(f"burst.mean_burst must be >= 1 packet, got {mean_burst!r}")
        p_bg = 1.0 / b
        p_gb = m * p_bg / (1.0 - m)
        if p_gb > 1.0 + 1e-12:  # even leaving the good state after every packet is too little
            raise ValueError(
                f"burst.mean_loss {mean_loss!r} needs burst.mean_burst >= "
                f"{m / (1.0 - m):g} packets, got {mean_burst!r}"
            )
        return GilbertElliott(p_gb=min(p_gb, 1.0), p_bg=p_bg, loss_good=0.0, loss_bad=1.0)


FadingModel = Literal["clarke", "gauss-markov"]
#: the fading models, the default first
FADING_MODELS: tuple[str, ...] = get_args(FadingModel)


@dataclass(frozen=True)
class CorrelatedFading:
    """Time-correlated Rayleigh fading, replacing the independent draws per packet.

    ``"clarke"``: each link's complex gain ``h(t)`` is Clarke's (Jakes')
    process, ``E[h(t + tau) h*(t)] = J0(2 pi f_D tau)`` at any lag ``tau`` (s), with
    ``|h|^2 ~ Exp(1)`` at every instant (the outage probability is unchanged), the same
    in both directions of a link, evaluated at each packet's send time: a sum of
    ``terms`` sinusoids per quadrature (:mod:`radios.fading`). ``f_D = speed /
    wavelength`` (Hz); at 2.4 GHz the wavelength is 0.125 m, so a link moving at
    1 m/s has f_D = 8 Hz: |h|^2 (correlation J0^2) is half decorrelated after
    0.18/f_D = 22 ms and h has its first zero at 0.38/f_D = 48 ms, at any beacon rate.

    ``"gauss-markov"``: the older chain ``h_n = rho h_{n-1} + sqrt(1 - rho^2) w_n``,
    ``w_n ~ CN(0, 1)``, per directed link and packet, ``rho = J0(2 pi f_D T)`` with
    the packet interval ``interval_s`` (s). It matches Clarke at one lag only: its
    correlation over k packets is ``rho^k ~ exp(-k (pi f_D T)^2)``, a memory of about
    ``1/(pi^2 f_D^2 T)`` s that grows with the beacon rate (1.58 s at 1 kHz, 0.156 s
    at 100 Hz for 8 Hz). Kept to reproduce the runs made with it; not compiled (slow).
    The models and their equations: ``radios/FADING.md``.
    """

    doppler_hz: float = 8.0  #: maximum Doppler shift f_D, Hz
    interval_s: float = 1e-3  #: packet interval T of the "gauss-markov" chain, s (unused by "clarke")
    model: FadingModel = "clarke"
    terms: int = 16  #: sinusoids per quadrature of the "clarke" model

    def __post_init__(self) -> None:
        v.non_negative("fading.doppler_hz", self.doppler_hz)
        v.positive("fading.interval_s", self.interval_s)
        if self.model not in FADING_MODELS:
            raise ValueError(f"fading.model must be 'clarke' or 'gauss-markov', got {self.model!r}")
        v.positive_int("fading.terms", self.terms)
        if self.terms < 8:
            raise ValueError(f"fading.terms must be >= 8 (fewer sinusoids do not give one link "
                             f"Clarke's fade statistics), got {self.terms!r}")

    @property
    def rho(self) -> float:
        """Correlation of the "gauss-markov" chain from one packet to the next."""
        from scipy.special import j0  # here: scipy.special costs 0.2 s of CPU to import

        return float(j0(2.0 * math.pi * self.doppler_hz * self.interval_s))

    def correlation(self, lag_s: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """``E[h(t + lag) h*(t)]`` at ``lag_s`` (s): ``J0(2 pi f_D lag)`` ("clarke");
        ``rho^(|lag|/T)`` at whole numbers of packets ("gauss-markov")."""
        from scipy.special import j0

        lag = np.asarray(lag_s, dtype=np.float64)
        if self.model == "clarke":
            return np.asarray(j0(2.0 * math.pi * self.doppler_hz * lag), dtype=np.float64)
        return np.asarray(self.rho ** (np.abs(lag) / self.interval_s), dtype=np.float64)


@dataclass(frozen=True)
class Blackout:
    """No packet of the target is delivered while ``start <= t_send < end`` (s).

    Target: ``link=(a, b)`` (both directions) or ``agent=a`` (all its links).
    """

    start: float
    end: float
    link: tuple[int, int] | None = None
    agent: int | None = None

    def __post_init__(self) -> None:
        v.finite("blackout.start", self.start)
        v.finite("blackout.end", self.end)
        if self.end <= self.start:
            raise ValueError(f"blackout.end must be > start, got {self.end!r} <= {self.start!r}")
        if (self.link is None) == (self.agent is None):
            raise ValueError(f"blackout needs exactly one of link or agent, got {self!r}")

    def row(self) -> tuple[float, float, float, float]:
        """(start, end, a, b) for the compiled path; b = -1: every link of agent a."""
        if self.agent is not None:
            return (self.start, self.end, float(self.agent), -1.0)
        a, b = self.link  # type: ignore[misc]
        return (self.start, self.end, float(a), float(b))


class BurstChain:
    """Gilbert-Elliott state of every directed link of ``n_agents`` agents under
    ``seed`` (compiled: :func:`radios._loss_kernel.burst_lost`); :meth:`lost` gives the
    burst losses. Bit for bit the recursion of the module docstring."""

    def __init__(self, n_agents: int, seed: int, model: GilbertElliott) -> None:
        self.seed = seed
        self.model = model
        self._prefix = rng.prefix_table(seed, n_agents)
        self.state = burst_state(model, n_agents)

    def lost(self, sender: int, receivers: IntArray, seq: int) -> BoolArray:
        """Whether packet ``seq`` of ``sender`` is lost to each of ``receivers``."""
        rx = np.ascontiguousarray(receivers, dtype=np.int64)
        out = np.empty(rx.shape, dtype=np.bool_)
        LK.burst_lost_row(self._prefix, int(sender), rx, int(seq), *self.state, out)
        return out


def burst_state(model: GilbertElliott | None, n_agents: int
                ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.uint8], IntArray]:
    """``(ge, bad, last)`` of :func:`radios._loss_kernel.burst_bad`: the model's
    parameters and every link's state, none evaluated yet (empty without a model)."""
    if model is None:
        return np.zeros(0), np.zeros((0, 0), dtype=np.uint8), np.zeros((0, 0), dtype=np.int64)
    ge = np.array([model.p_gb, model.p_bg, model.loss_good, model.loss_bad, model.pi_bad])
    return (ge, np.zeros((n_agents, n_agents), dtype=np.uint8),
            np.full((n_agents, n_agents), -1, dtype=np.int64))


class _LinkChain:
    """Per-link state of a recursion over sequence numbers, in numpy (the
    "gauss-markov" fading)."""

    def __init__(self, n_agents: int, seed: int, init: float | complex) -> None:
        self.seed = seed
        self._n = n_agents
        self._init = init
        self._state: dict[int, npt.NDArray[np.generic]] = {}
        self._last: dict[int, IntArray] = {}

    def _rows(self, sender: int) -> tuple[npt.NDArray[np.generic], IntArray]:
        if sender not in self._state:
            dtype = np.complex128 if isinstance(self._init, complex) else np.float64
            self._state[sender] = np.full(self._n, self._init, dtype=dtype)
            self._last[sender] = np.full(self._n, -1, dtype=np.int64)
        return self._state[sender], self._last[sender]

    # subclasses: first(u_keys...) and step(prev, draws) over arrays
    def _first(self, sender: int, receivers: IntArray) -> npt.NDArray[np.generic]:
        raise NotImplementedError

    def _step(self, sender: int, receivers: IntArray, seq: int | IntArray,
              prev: npt.NDArray[np.generic]) -> npt.NDArray[np.generic]:
        raise NotImplementedError

    def state_at(self, sender: int, receivers: IntArray, seq: int) -> npt.NDArray[np.generic]:
        """The chain state of each link (sender, receivers[k]) at ``seq``."""
        st, last = self._rows(sender)
        out = np.empty(receivers.shape, dtype=st.dtype)
        if np.all(last[receivers] == seq):  # asked again (the received SNR after the outage)
            out[:] = st[receivers]
            return out
        prev_ok = last[receivers] == seq - 1
        fast = receivers[prev_ok]
        if fast.size:
            out[prev_ok] = self._step(sender, fast, seq, st[fast]) if seq > 0 else self._first(sender, fast)
        for k in np.flatnonzero(~prev_ok):
            r = receivers[k : k + 1]
            start = int(last[r[0]]) + 1 if 0 <= last[r[0]] < seq else 0
            x = st[r] if start > 0 else self._first(sender, r)
            for n in range(max(start, 1), seq + 1):
                x = self._step(sender, r, n, x)
            out[k] = x[0]
        st[receivers] = out
        last[receivers] = seq
        return out


class FadingChain(_LinkChain):
    """The "gauss-markov" model of :class:`CorrelatedFading`: a gain per directed link
    stepped per packet; :meth:`outage` compares |h|^2 with the threshold."""

    def __init__(self, n_agents: int, seed: int, model: CorrelatedFading) -> None:
        super().__init__(n_agents, seed, 0j)
        self.rho = model.rho
        self._innov = math.sqrt(max(0.0, 1.0 - self.rho * self.rho))

    def _w(self, sender: int, receivers: IntArray, seq: int | IntArray) -> npt.NDArray[np.complex128]:
        re = rng.normal(self.seed, sender, receivers, seq, Stream.FADING_RE)
        im = rng.normal(self.seed, sender, receivers, seq, Stream.FADING_IM)
        return np.asarray((re + 1j * im) / math.sqrt(2.0), dtype=np.complex128)

    def _first(self, sender: int, receivers: IntArray) -> npt.NDArray[np.generic]:
        return self._w(sender, receivers, 0)

    def _step(self, sender: int, receivers: IntArray, seq: int | IntArray,
              prev: npt.NDArray[np.generic]) -> npt.NDArray[np.generic]:
        h = np.asarray(prev, dtype=np.complex128)
        return self.rho * h + self._innov * self._w(sender, receivers, seq)

    def outage(self, sender: int, receivers: IntArray, seq: int,
               threshold: npt.NDArray[np.float64]) -> BoolArray:
        """``threshold`` = (2^delta - 1)/SNR(r) per receiver: outage iff |h|^2 < it."""
        h = self.state_at(sender, receivers, seq)
        return np.asarray(np.abs(h) ** 2 < threshold)
