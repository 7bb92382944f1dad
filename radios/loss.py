"""Loss models with memory: Gilbert-Elliott bursts, time-correlated fading, blackouts.

Independent outage and independent extra loss are memoryless and decided in the
compiled hot path (:mod:`radios._kernels`). The models here carry a state per
link (sender, receiver) that evolves with the sender's sequence number. That
state is still a pure function of ``(seed, sender, receiver, seq)``: the state
at ``seq`` is defined by the recursion over the counter-based draws of
``0..seq``. Evaluating a link's packets in order costs one step each; a gap
costs one step per skipped number; going back in time recomputes from 0. So a
packet's fate never depends on the order in which it is asked for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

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


@dataclass(frozen=True)
class CorrelatedFading:
    """Gauss-Markov complex gain, replacing the independent Rayleigh draws.

    ``h_n = rho h_{n-1} + sqrt(1 - rho^2) w_n`` with ``w_n ~ CN(0, 1)``, so that
    ``|h_n|^2 ~ Exp(1)`` at every packet (the marginal outage is unchanged) while
    successive packets see correlated fades. ``rho = J0(2 pi f_D T)`` (Clarke's
    model) with the Doppler ``f_D = speed / wavelength`` (Hz) and the packet
    interval ``T`` (s). At 2.4 GHz the wavelength is 0.125 m: a link moving at
    1 m/s has f_D = 8 Hz and decorrelates over ~0.4 wavelength, i.e. ~50 ms.
    """

    doppler_hz: float = 8.0
    interval_s: float = 1e-3

    def __post_init__(self) -> None:
        v.non_negative("fading.doppler_hz", self.doppler_hz)
        v.positive("fading.interval_s", self.interval_s)

    @property
    def rho(self) -> float:
        from scipy.special import j0  # here: scipy.special costs 0.2 s of CPU to import

        return float(j0(2.0 * math.pi * self.doppler_hz * self.interval_s))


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

    def mask(self, sender: int, receivers: IntArray, t_send: float) -> BoolArray:
        if not self.start <= t_send < self.end:
            return np.zeros(receivers.shape, dtype=bool)
        if self.agent is not None:
            if sender == self.agent:
                return np.ones(receivers.shape, dtype=bool)
            return np.asarray(receivers == self.agent)
        a, b = self.link  # type: ignore[misc]
        if sender == a:
            return np.asarray(receivers == b)
        if sender == b:
            return np.asarray(receivers == a)
        return np.zeros(receivers.shape, dtype=bool)


class _LinkChain:
    """Per-link state of a recursion over sequence numbers (see module docstring)."""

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


class BurstChain(_LinkChain):
    """Gilbert-Elliott state per link; :meth:`lost` gives the burst losses."""

    def __init__(self, n_agents: int, seed: int, model: GilbertElliott) -> None:
        super().__init__(n_agents, seed, 0.0)
        self.model = model

    def _first(self, sender: int, receivers: IntArray) -> npt.NDArray[np.generic]:
        u = rng.uniform(self.seed, sender, receivers, 0, Stream.BURST)
        return (u < self.model.pi_bad).astype(np.float64)

    def _step(self, sender: int, receivers: IntArray, seq: int | IntArray,
              prev: npt.NDArray[np.generic]) -> npt.NDArray[np.generic]:
        u = rng.uniform(self.seed, sender, receivers, seq, Stream.BURST)
        bad = prev.astype(bool)
        return np.where(bad, u >= self.model.p_bg, u < self.model.p_gb).astype(np.float64)

    def lost(self, sender: int, receivers: IntArray, seq: int) -> BoolArray:
        bad = self.state_at(sender, receivers, seq).astype(bool)
        u = rng.uniform(self.seed, sender, receivers, seq, Stream.BURST_LOSS)
        return np.asarray(u < np.where(bad, self.model.loss_bad, self.model.loss_good))


class FadingChain(_LinkChain):
    """Gauss-Markov gain per link; :meth:`outage` compares |h|^2 with the threshold."""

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
