"""An agent: a control process ticking every dt and a beacon process.

The agent knows the others only from the beacons delivered to it. At each tick
(SimPy priority URGENT, so that every control tick at time t runs before any
beacon at t) it

1. integrates its position over the last tick, ``x += dt * u``;
2. reads the beacons first visible at this tick (keeping the latest state per
   sender) and accounts for them in its outage estimates, counting beacons that
   should have come and did not (:mod:`radios._est_kernel`);
3. recomputes its neighbour set: senders heard within the timeout that pass the
   neighbour rule (:mod:`cosim.neighbours`). A link born gets ``r_hat = r_ij``,
   ``xi = 0``, ``eta = J``; a link that dies loses its state (SPEC 2.3);
4. measures J per link (``model``: J(r_hat + a sin w0 t); ``oracle``: J at the true
   spacing carried by the latest beacon; ``packets``: g(r_ij) (1 - estimated
   outage)), steps the control law (:mod:`cosim.control`, with r_hat before the
   step) and the extremum seekers (:mod:`cosim.esc`).

Its beacon process broadcasts (id, seq, send time, position, velocity) every
``1/beacon_hz`` through the transport. The tick itself is one compiled call
(:mod:`cosim._agent_kernel`); this class owns the state arrays and the SimPy
processes.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import simpy
from simpy.core import URGENT

from cosim import _agent_kernel as K
from cosim.control import ControlParams
from cosim.esc import EscParams
from cosim.neighbours import NeighbourParams
from radios import _est_kernel as E
from radios.channel import ChannelParams
from radios.estimators import EstimatorParams

if TYPE_CHECKING:
    from cosim.transport import Transport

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

    def array(self) -> Array:
        pa = np.zeros(K.AN)
        e, ch, nb = self.esc, self.channel, self.nbr
        pa[K.A_DT], pa[K.A_MU] = self.dt, self.control.mu
        pa[K.A_OMEGA0], pa[K.A_A], pa[K.A_PHASE] = e.omega0, e.a, e.phase
        pa[[K.A_C, K.A_NUP, K.A_RMIN, K.A_RX, K.A_NUS, K.A_JS]] = (
            ch.outage_coeff, ch.nu_p, ch.r_min, ch.r_x, ch.nu_s, ch.j_scale)
        pa[K.A_RULE], pa[K.A_RANGE], pa[K.A_KNN] = K.RULES[nb.rule], nb.range, nb.k
        pa[K.A_TIMEOUT], pa[K.A_JSRC] = nb.timeout, K.JSOURCES[self.j_source]
        pa[K.A_INTERVAL] = self.beacon_ticks * self.dt
        pa[K.A_MAXDELAY] = self.max_delay + self.dt  # seen at most one tick after arrival
        pa[K.A_EXTRAP] = 1.0 if self.extrapolate else 0.0
        return pa


class Tick(simpy.events.Event):
    """A timeout scheduled with URGENT priority (runs before NORMAL events at t)."""

    def __init__(self, env: simpy.Environment, delay: int) -> None:
        super().__init__(env)
        self._ok = True
        self._value = None
        env.schedule(self, URGENT, delay)


class Agent:
    """One agent. SimPy time is counted in ticks (integers) so that control ticks
    and beacons meet exactly; the time in seconds is ``tick * dt``."""

    def __init__(self, env: simpy.Environment, ident: int, x0: Array, p: AgentParams,
                 transport: Transport, n_agents: int, state: Array | None = None) -> None:
        self.env = env
        self.id = ident
        self.p = p
        self.transport = transport
        self.tick = 0
        self.seq = 0
        self.epoch = 0  #: life number: a restart after a crash begins a new one
        self.alive = True
        self._life = 0
        self.faults: list[tuple[int, dict[str, Any]]] = []  #: clock_offset and spoof windows
        self.fault_log: Any = None
        self._pa = p.array()
        self._ep = p.estimator.array()
        self._pe = p.esc.array()
        self.G = state if state is not None else np.zeros(K.GN)  #: own scalars (a row of the kernel's block)
        self.G[K.GX], self.G[K.GY] = float(x0[0]), float(x0[1])
        self._n = n_agents
        self._reset_tables()
        # per possible neighbour: allowed by the fixed rule, and the link's dither frequency
        self.linkp = np.zeros((n_agents, 2))
        for a, b in p.nbr.links:
            if a == ident and b < n_agents:
                self.linkp[b, 0] = 1.0
            elif b == ident and a < n_agents:
                self.linkp[a, 0] = 1.0
        self.linkp[:, 1] = link_frequencies(ident, n_agents, p.esc.omega0, p.esc.freq_spread)

    def _reset_tables(self) -> None:
        n = self._n
        cap = n if n <= 256 else 32  # small teams: room for every sender, never grow
        self._fixed_cap = cap == n
        self.S = np.zeros((cap, K.SN))
        self.O = np.zeros((cap, E.ROW))
        self.W = np.zeros((cap, self.p.estimator.window))
        self.slot_of = np.full(n, -1, dtype=np.int64)
        self.G[K.NSLOTS] = 0.0
        self.G[K.NLINKS] = 0.0

    # -- faults ----------------------------------------------------------------------
    def crash(self) -> None:
        """Stop: no more ticks or beacons; the agent stands still where it is."""
        self.alive = False
        self._life += 1
        self.G[K.GUX] = self.G[K.GUY] = 0.0
        self.G[K.DIED] += self.G[K.NLINKS]  # its links are gone with it
        self.S[:, K.LINK] = 0.0
        self.G[K.NLINKS] = 0.0

    def restart(self) -> None:
        """Come back as a new life: every table is lost, sequence numbers restart in a
        new epoch; the position is where the crash left it."""
        self._reset_tables()
        self.epoch += 1
        self.seq = 0
        self.alive = True
        self.tick = int(self.env.now)
        self.start()

    # -- state the others read -------------------------------------------------------
    @property
    def position(self) -> Array:
        """True position, m."""
        return self.G[K.GX:K.GY + 1]

    @property
    def velocity(self) -> Array:
        """Current velocity command u, m/s."""
        return self.G[K.GUX:K.GUY + 1]

    def counters(self) -> dict[str, int]:
        g = self.G
        return {"received": int(g[K.RECEIVED]), "stale": int(g[K.STALE]),
                "links_born": int(g[K.BORN]), "links_died": int(g[K.DIED])}

    def links(self) -> Array:
        """(k, 3): neighbour id, r_hat (m), estimated outage, of every current link."""
        return K.link_rows(self.S, self.O, self.G, self._ep)

    # -- processes -------------------------------------------------------------------
    def start(self) -> None:
        self.env.process(self._control())
        self.env.process(self._beacon())

    def _control(self) -> Generator[simpy.events.Event, Any, None]:
        dt = self.p.dt
        g = self.G
        life = self._life
        while self._life == life:
            self.step(self.tick)
            yield Tick(self.env, 1)
            if self._life != life:
                return
            self.tick += 1
            g[K.GX] += dt * g[K.GUX]
            g[K.GY] += dt * g[K.GUY]

    def _beacon(self) -> Generator[simpy.events.Event, Any, None]:
        period = self.p.beacon_ticks
        dt = self.p.dt
        g = self.G
        life = self._life
        yield self.env.timeout(0)  # NORMAL priority: after every control tick at t
        while self._life == life:
            x, y = float(g[K.GX]), float(g[K.GY])
            t = self.tick * dt
            row = [self.id, self.epoch * E.EPOCH + self.seq, self.tick, t, x, y,
                   float(g[K.GUX]), float(g[K.GUY]), x, y, self.id]
            for k, f in self.faults:
                if f["start"] <= t < f["end"]:
                    self._apply(k, f, row)
            self.transport.broadcast(tuple(row))
            self.seq += 1
            yield self.env.timeout(period)

    def _apply(self, k: int, f: dict[str, Any], row: list[float]) -> None:
        """A clock_offset or spoof fault on one outgoing beacon (fields of messages.FIELDS)."""
        if f["kind"] == "clock_offset":
            row[3] += f["offset_ms"] * 1e-3
            what = "offset beacons"
        else:
            if "as_agent" in f:
                row[0] = f["as_agent"]
            if "position" in f:
                row[4], row[5] = float(f["position"][0]), float(f["position"][1])
            what = "spoofed beacons"
        if self.fault_log is not None:
            self.fault_log.add(k, what)

    # -- one control tick ------------------------------------------------------------
    def step(self, tick: int) -> None:
        inbox = self.transport.inbox(self.id)
        if inbox.shape[0] and not self._fixed_cap:
            need = int(self.G[K.NSLOTS]) + K.new_slots_needed(self.slot_of, inbox)
            if need > self.S.shape[0]:
                self._grow(need)
        K.tick(self.G, self.S, self.O, self.W, self.slot_of, self.linkp, inbox,
               self._pa, self._ep, self._pe, tick * self.p.dt)

    def _grow(self, need: int) -> None:
        cap = max(need, 2 * self.S.shape[0])
        for name in ("S", "O", "W"):
            old = getattr(self, name)
            new = np.zeros((cap, old.shape[1]))
            new[: old.shape[0]] = old
            setattr(self, name, new)


def link_frequencies(me: int, n_agents: int, omega0: float, spread: float) -> Array:
    """Dither frequency (rad/s) of the link from ``me`` to each possible neighbour.

    Both ends of a link use the same frequency, so their dithers add on the
    spacing; with ``spread`` > 0 the links' frequencies are spread evenly (a
    golden-ratio sequence over the unordered pair) within omega0 (1 +- spread),
    which keeps an agent's links from demodulating each other's dither."""
    if spread == 0.0:
        return np.full(n_agents, omega0)
    j = np.arange(n_agents)
    lo, hi = np.minimum(me, j), np.maximum(me, j)
    frac = ((lo * n_agents + hi) * 0.6180339887498949) % 1.0
    return np.asarray(omega0 * (1.0 + spread * (2.0 * frac - 1.0)))


def make_params(**kw: Any) -> AgentParams:
    """AgentParams with the paper's defaults for whatever is not given (for tests)."""
    base: dict[str, Any] = dict(
        dt=1e-3, beacon_ticks=1, j_source="model", esc=EscParams(), control=ControlParams(),
        channel=ChannelParams(), nbr=NeighbourParams(), estimator=EstimatorParams(), max_delay=0.0,
    )
    base.update(kw)
    return AgentParams(**base)
