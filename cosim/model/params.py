"""An agent's parameters, as frozen dataclasses, and the dither frequency of each of its
links. SimPy-free: :class:`AgentParams` fills the compiled tick's parameter vector
by name (:meth:`AgentParams.array`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from cosim.model import tick as K
from cosim.model.components import Parts
from cosim.model.control import ControlParams
from cosim.model.esc import EscParams
from cosim.model.neighbours import NeighbourParams
from cosim.model.tick import Param
from radios.channel import ChannelParams
from radios.estimators import EstimatorParams

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class AgentParams:
    dt: float  #: control tick, s
    beacon_ticks: int  #: beacon period, ticks
    j_source: str
    esc: EscParams
    control: ControlParams
    channel: ChannelParams
    nbr: NeighbourParams
    estimator: EstimatorParams
    max_delay: float  #: largest delay a packet can have, s
    extrapolate: bool = False
    beacon_offsets: tuple[int, ...] = ()  #: per agent, ticks its beacons start after its start (): none
    j_lag: float = 0.0  #: > 0: J from packets and its spacing lagged alike by this, s (the estimator's mean lag)
    parts: Parts = field(default_factory=Parts)  #: its dynamics and controller (cosim.model.components); default: the paper's
    n_agents: int = 0  #: agents in the team (the dither frequency of a link depends on it)
    #: estimator.memory = "measured": each link's memory is ``memory[0]`` of its measured coherence times,
    #: within ``[memory[1], memory[2]]`` s (cosim.model.coherence.memory_s); (0, 0, 0): the estimator's tau
    memory: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: esc.dither = "measured": each link's dither amplitude is esc.a sqrt(T_c / ``dither[0]`` s) within
    #: [esc.a, ``dither[1]``] m, low-passed over ``dither[2]`` s (cosim.model.coherence.dither_m); (0, 0, 0): esc.a
    dither: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def array(self) -> Array:
        """The kernel's parameter vector (:class:`cosim.model.tick.Param`), by name."""
        e, ch, nb = self.esc, self.channel, self.nbr
        values = {
            Param.DT: self.dt, Param.MU: self.control.mu,
            Param.OMEGA0: e.omega0, Param.A: e.a, Param.PHASE: e.phase, Param.SPREAD: e.freq_spread,
            Param.N_AGENTS: self.n_agents,
            Param.OUTAGE_C: ch.outage_coeff, Param.NU_P: ch.nu_p, Param.R_MIN: ch.r_min, Param.R_X: ch.r_x,
            Param.NU_S: ch.nu_s, Param.J_SCALE: ch.j_scale,
            Param.RULE: K.RULES[nb.rule], Param.SEEK: K.SEEKS[nb.seek], Param.RANGE: nb.range, Param.KNN: nb.k, Param.TIMEOUT: nb.timeout,
            Param.HOLD: max(nb.hold, nb.timeout), Param.RESUME: e.resume, Param.INHERIT: 1.0 if e.inherit else 0.0,
            Param.FADE_HOLD: nb.fade_hold, Param.HOLD_MAX: nb.hold_max, Param.GABRIEL_KEEP: nb.gabriel_keep,
            Param.GABRIEL_BIRTH: nb.gabriel_birth,
            Param.SEEK_AGE: nb.seek_age, Param.SEEK_LIFE: 1.0 if nb.seek_clock == "life" else 0.0,
            Param.YOUNG_HOLD: 1.0 if nb.seek_young == "hold" else 0.0,
            Param.MEMORY_FADES: self.memory[0], Param.MEMORY_MIN: self.memory[1], Param.MEMORY_MAX: self.memory[2],
            Param.DITHER_T0: self.dither[0], Param.DITHER_MAX: self.dither[1], Param.DITHER_TAU: self.dither[2],
            Param.J_SOURCE: K.J_SOURCES[self.j_source],
            Param.INTERVAL: self.beacon_ticks * self.dt,
            Param.MAX_DELAY: self.max_delay + self.dt,  # seen at most one tick after arrival
            Param.EXTRAPOLATE: 1.0 if self.extrapolate else 0.0,
            Param.J_LAG: self.j_lag if self.j_source == "packets" else 0.0,
        }
        pa = np.zeros(len(Param))
        for k, v in values.items():
            pa[k] = v
        return pa


def link_frequencies(me: int, n_agents: int, omega0: float, spread: float) -> Array:
    """Dither frequency (rad/s) of the link from ``me`` to each possible neighbour.

    Both ends of a link use the same frequency, so their dithers add on the
    spacing; with ``spread`` > 0 the links' frequencies are spread evenly (a
    golden-ratio sequence over the unordered pair) within omega0 (1 +- spread),
    which keeps an agent's links from demodulating each other's dither. The compiled
    tick computes each link's own as it is born (:func:`cosim.model.tick.link_omega`,
    the same operations: a test holds the two equal, bit for bit)."""
    if spread == 0.0:
        return np.full(n_agents, omega0)
    j = np.arange(n_agents)
    lo, hi = np.minimum(me, j), np.maximum(me, j)
    frac = ((lo * n_agents + hi) * 0.6180339887498949) % 1.0
    return np.asarray(omega0 * (1.0 + spread * (2.0 * frac - 1.0)))
