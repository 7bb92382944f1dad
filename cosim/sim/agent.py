"""An agent: a control process ticking every dt and a beacon process.

The agent knows the others only from the beacons delivered to it. At each tick
(SimPy priority URGENT, so that every control tick at time t runs before any
beacon at t) it

1. integrates its position over the last tick, ``x += dt * u``;
2. reads the beacons first visible at this tick (keeping the latest state per
   sender) and accounts for them in its outage estimates, counting beacons that
   should have come and did not (:mod:`radios._est_kernel`);
3. recomputes its neighbour set: senders heard within the timeout that pass the
   neighbour rule (:mod:`cosim.model.neighbours`). A link born gets ``r_hat = r_ij``,
   ``xi = 0``, ``eta = J``; a link that dies loses its state (SPEC 2.3);
4. measures J per link (``model``: J(r_hat + a sin w0 t); ``oracle``: J at the true
   spacing carried by the latest beacon; ``packets``: g(r_ij) (1 - estimated
   outage)), steps the control law (:mod:`cosim.model.control`, with r_hat before the
   step) and the extremum seekers (:mod:`cosim.model.esc`).

Its beacon process broadcasts (id, seq, send time, position, velocity) every
``1/beacon_hz`` through the transport. The tick itself is one compiled call
(:mod:`cosim.model.tick`); this class owns the state arrays and the SimPy
processes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Generator
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np
import numpy.typing as npt
import simpy
from simpy.core import NORMAL

from cosim.faults import AgentFault, FaultLog
from cosim.model import coherence as CO
from cosim.model import components as CP
from cosim.model import tick as K
from cosim.model.dynamics import Dynamics, at_rest
from cosim.model.observe import observe
from cosim.model.params import AgentParams
from cosim.model.tick import Own, Param, Slot
from cosim.sim.events import Tick
from cosim.sim.seekers import Seekers
from cosim.sim.team import Tables, Team
from radios import kernels as E

Array = npt.NDArray[np.float64]
Send = Callable[[tuple[float, ...]], None]  #: hands one beacon row (cosim.model.beacon.Col) to the medium
Inbox = Callable[[int], Array]  #: the beacons first visible now for an agent id, (k, Col) rows
#: an external policy's hook, called with (agent, tick) after each of the agent's control
#: ticks: it may overwrite the velocity command ``G[Own.UX:Own.UY + 1]`` (m/s) before it is
#: integrated (the RL environment's actions, :mod:`cosim.env`)
Override = Callable[["Agent", int], None]


@dataclass(frozen=True)
class Heard:
    """What an agent knows of the senders it has heard, one row per sender in the order
    first heard (its slots)."""

    sender: npt.NDArray[np.int64]  #: their ids
    position: Array  #: (k, 2) the position each reported in its latest beacon, m
    t_send: Array  #: that beacon's send time, s (the sender's clock)
    outage_est: Array  #: the estimated outage of the link from each
    link: npt.NDArray[np.bool_]  #: whether each is a neighbour now
    used: Array  #: (k, 2) where the control law placed each at the last tick (extrapolated if asked), m
    sought: npt.NDArray[np.bool_]  #: whether the seeker runs on each link (``neighbours.seek``); False off a link


#: the columns of G the processes read and write every tick, as plain ints (numpy indexes
#: with an IntEnum several times slower)
_X, _Y, _UX, _UY = int(Own.X), int(Own.Y), int(Own.UX), int(Own.UY)
_Z, _UZ = int(Own.Z), int(Own.UZ)
_POS_3D, _VEL_3D = [_X, _Y, _Z], [_UX, _UY, _UZ]  # a 3-D agent's position and velocity
_ROW0 = np.zeros(1, dtype=np.int64)  # an agent's own row, of its tables seen as a block of one


class Agent:
    """One agent. SimPy time is counted in ticks (integers) so that control ticks
    and beacons meet exactly; the time in seconds is ``tick * dt``.

    It reaches the network only through ``send`` (its beacons) and ``inbox`` (what
    the medium delivered to it); ``faults``: its ``clock_offset`` and ``spoof``
    faults, counted in ``fault_log`` when they act; ``override``: an external policy's hook
    on its control ticks (None: the paper's controller alone). ``x0`` (m) has two
    coordinates, or three in a run in space (``scenario.dimensions = 3``): its beacons
    then carry its altitude (:data:`cosim.model.beacon.WIDTH_3D` columns)."""

    def __init__(self, env: simpy.Environment, ident: int, x0: Array, p: AgentParams, n_agents: int,
                 send: Send, inbox: Inbox, state: Array | None = None,
                 faults: tuple[AgentFault, ...] = (), fault_log: FaultLog | None = None,
                 override: Override | None = None, user: CP.UserCode | None = None,
                 tables: Tables | None = None, row: int = 0) -> None:
        self.env = env
        self.user = user if user is not None else CP.UserCode()  #: its calls into user code (shared by a simulation)
        self.id = ident
        self.p = p
        self.override = override
        self._send = send
        self._inbox = inbox
        self.tick = 0
        self.seq = 0
        self.life = 0  #: 0, then +1 at each restart after a crash (the high part of its sequence numbers)
        self.alive = True
        self.faults = faults
        self.fault_log = fault_log
        self._pa = p.array()
        self._ep = p.estimator.array()
        self._pe = p.esc.array()
        self.G = state if state is not None else np.zeros(len(Own))  #: own scalars (a row of the kernel's block)
        self.G[Own.X], self.G[Own.Y] = float(x0[0]), float(x0[1])
        self.dims = len(x0)  #: 2 in the plane, 3 in space
        if self.dims == 3:
            self.G[Own.Z] = float(x0[2])
        self._parts = p.parts
        self._ctl = CP.controller(p.parts)  # None: eq. 10, inside the compiled tick
        self._dyn = CP.dynamics(p.parts)  # None: the single integrator, inline
        self._seek = CP.seeker(p.parts)  # None: a built-in seeker, inside the compiled tick
        self._est = CP.estimator(p.parts)  # None: a built-in estimator, inside the compiled tick
        self._est_state: dict[int, Any] = {}  # a user estimator's state, by slot
        self._est_x = np.zeros((0, self._est.width if isinstance(self._est, CP.CompiledEstimator) else 0))  # jit
        self._seek_loop = CP.compiled_links(self._seek) if self._seek is not None else None  # jit = True
        #: its user seeker's steps of its own links (in a team, the team steps its members' together)
        self._seekers = Seekers(self.user, p.parts.seeker, {0: self._seek}, {0: ident}, self._seek_loop, p.dt) \
            if self._seek is not None else None
        self._plain = self._ctl is None and self._dyn is None and self._seek is None and self._est is None
        self.user_seeker = self._seek is not None  #: its seeker is user code, stepped after the compiled tick
        self.body = np.array([float(c) for c in x0])  #: its body's state (cosim.model.dynamics)
        self._u = np.zeros(self.dims)  # the velocity command held over the tick (other dynamics than single)
        if self._dyn is not None:
            dyn = self._dyn
            self.body = self._run_body("initial", lambda: dyn.initial(np.asarray(x0, dtype=np.float64)), 0.0)
            self._put_output(dyn)
        self._n = n_agents
        #: its tables: row ``row`` of ``tables`` (the team's blocks), its own block if None
        self.tables = tables if tables is not None else Tables(1, n_agents, p.estimator.window,
                                                               p.nbr.rule == "fixed")
        self._row = row if tables is not None else 0
        self.tables.agents.append(self)
        self.team: Team | None = None  #: the team that runs its ticks and beacons (None: its own processes)
        self._reset_tables()
        self.G[Own.ID] = ident
        if self.allowed.size:  # the fixed rule: the links it allows
            for a, b in p.nbr.links:
                if a == ident and b < n_agents:
                    self.allowed[b] = 1
                elif b == ident and a < n_agents:
                    self.allowed[a] = 1

    def _reset_tables(self) -> None:
        self.tables.reset(self._row)
        self._est_state.clear()
        self._est_x = self._est_x[:0]
        self.bind()
        self.G[Own.SLOTS] = 0.0
        self.G[Own.LINKS] = 0.0

    def bind(self) -> None:
        """Its arrays as views of its rows of the tables (again after they grew)."""
        t, k = self.tables, self._row
        self._fixed_cap = t.fixed
        self.S, self.O, self.W = t.S[k], t.O[k], t.W[k]
        self.slot_of, self.allowed = t.slot_of[k], t.allowed[k]

    def runs_plain(self) -> bool:
        """Whether each of its ticks is the compiled tick (then, a user seeker's step:
        :meth:`seek`) and its beacons are plain rows: the paper's controller and body, a
        built-in estimator, no external policy, no fault of its own."""
        return self._ctl is None and self._dyn is None and self._est is None and self.override is None \
            and not self.faults

    @property
    def seek_step(self) -> CP.SeekerStep | None:
        """Its user seeker's step (None: a built-in seeker), with :attr:`seek_loop`."""
        return self._seek

    @property
    def seek_loop(self) -> CP.LinksLoop | None:
        """Its user seeker's compiled loop over links (``jit = True``), else None."""
        return self._seek_loop

    def seek(self, t: float) -> None:
        """After its compiled tick at ``t`` (s), its user seeker's step of its links."""
        if self._seekers is not None:
            self._seekers.step(_ROW0, self.G[None], self.S[None], self._pa, self._pe, t)

    # -- faults ----------------------------------------------------------------------
    def crash(self) -> None:
        """Stop: no more ticks or beacons; the agent stands still where it is."""
        if self.team is not None:  # a new life runs its own processes, with the team's policy hook
            self.override = self.team.override
            self.team.leave(self._row)
            self.team = None
        self.alive = False
        self.G[Own.UX] = self.G[Own.UY] = self.G[Own.UZ] = 0.0
        if self._dyn is not None:
            self.body = at_rest(self._dyn, self.body)
            self._put_output(self._dyn)
        self.G[Own.DIED] += self.G[Own.LINKS]  # its links are gone with it
        self.S[:, Slot.LINK] = 0.0
        self.G[Own.LINKS] = 0.0

    def restart(self) -> None:
        """Come back as a new life: every table is lost, sequence numbers restart in the
        new life; the position is where the crash left it."""
        self._reset_tables()
        self.life += 1
        self.seq = 0
        self.alive = True
        self.tick = int(self.env.now)
        self.start()

    # -- state the others read -------------------------------------------------------
    @property
    def position(self) -> Array:
        """True position, m: (x, y), or (x, y, z) in space."""
        return self.G[Own.X:Own.Y + 1] if self.dims == 2 else self.G[_POS_3D]

    @property
    def velocity(self) -> Array:
        """Current velocity command u, m/s: (ux, uy), or (ux, uy, uz) in space."""
        return self.G[Own.UX:Own.UY + 1] if self.dims == 2 else self.G[_VEL_3D]

    def counters(self) -> dict[str, int]:
        g = self.G
        return {"received": int(g[Own.RECEIVED]), "stale": int(g[Own.STALE]),
                "links_born": int(g[Own.BORN]), "links_died": int(g[Own.DIED])}

    def links(self) -> Array:
        """(k, 3): neighbour id, r_hat (m), estimated outage, of every current link."""
        return K.link_rows(self.S, self.O, self.G, self._ep)

    def coherence(self) -> Array:
        """(k,): the fading's coherence time (s) it has measured on each of :meth:`links`
        (:mod:`cosim.model.coherence`)."""
        return CO.link_coherence(self.S, self.G, float(self._pa[Param.INTERVAL]))

    def dither(self) -> Array:
        """(k,): the dither amplitude (m) each of :meth:`links` runs (``esc.dither``), by slot."""
        S = self.S[:int(self.G[Own.SLOTS])]
        return S[S[:, Slot.LINK] > 0, Slot.A]

    def sought(self) -> npt.NDArray[np.bool_]:
        """(k,): whether its seeker runs on each of :meth:`links` (``neighbours.seek``)."""
        return K.link_sought(self.S, self.G)

    def heard(self) -> Heard:
        """What it knows of the senders it has heard, as of its last control tick."""
        ns = int(self.G[Own.SLOTS])
        s = self.S[:ns]
        return Heard(sender=s[:, Slot.SENDER].astype(np.int64), position=s[:, Slot.X:Slot.Y + 1].copy(),
                     t_send=s[:, Slot.T_SEND].copy(), outage_est=K.slot_estimates(self.O, ns, self._ep),
                     link=s[:, Slot.LINK] > 0, used=s[:, Slot.PX:Slot.PY + 1].copy(),
                     sought=(s[:, Slot.LINK] > 0) & (s[:, Slot.SELECTED] <= 1.0))

    # -- processes -------------------------------------------------------------------
    def start(self) -> None:
        """Start its control and beacon processes (a member of a team has none: the team runs it)."""
        if self.team is None:
            self.env.process(self._control())
            self.env.process(self._beacon())

    def _control(self) -> Generator[simpy.events.Event, Any, None]:
        dt = self.p.dt
        g = self.G
        life = self.life
        spatial = self.dims == 3
        ev = Tick(self.env)
        while self.alive and self.life == life:
            if self._plain and self.override is None:  # step() of the paper's agent, inline
                inbox = self._inbox(self.id)
                if inbox.shape[0] and not self._fixed_cap:
                    self._room(inbox)
                K.tick(g, self.S, self.O, self.W, self.slot_of, self.allowed, inbox, self._pa, self._ep, self._pe,
                       self.tick * dt)
            else:
                self.step(self.tick)
            yield ev.again(1)
            if not (self.alive and self.life == life):
                return
            self.tick += 1
            if self._dyn is None:
                g[_X] += dt * g[_UX]
                g[_Y] += dt * g[_UY]
                if spatial:
                    g[_Z] += dt * g[_UZ]
            else:
                self._move(self._dyn, (self.tick - 1) * dt, dt)

    def _beacon(self) -> Generator[simpy.events.Event, Any, None]:
        period = self.p.beacon_ticks
        dt = self.p.dt
        g = self.G
        life = self.life
        ev = Tick(self.env, NORMAL)
        yield ev.again(0)  # NORMAL priority: after every control tick at t
        if self.p.beacon_offsets and self.p.beacon_offsets[self.id]:  # radio.beacon_phase = "random"
            yield ev.again(self.p.beacon_offsets[self.id])
        send = self._send
        spatial = self.dims == 3
        while self.alive and self.life == life:
            x, y = float(g[_X]), float(g[_Y])
            t = self.tick * dt
            if not self.faults and not spatial:
                send((self.id, self.life * E.EPOCH + self.seq, self.tick, t, x, y,
                      float(g[_UX]), float(g[_UY]), x, y, self.id))
            else:
                row = [self.id, self.life * E.EPOCH + self.seq, self.tick, t, x, y,
                       float(g[_UX]), float(g[_UY]), x, y, self.id]
                if spatial:  # the altitude columns, after the SNR's (cosim.model.beacon)
                    z = float(g[_Z])
                    row += [math.nan, z, float(g[_UZ]), z]
                for f in self.faults:
                    if f.active(t):
                        what = f.on_beacon(row)
                        if self.fault_log is not None:
                            self.fault_log.add(f.index, what)
                send(tuple(row))
            self.seq += 1
            yield ev.again(period)

    # -- one control tick ------------------------------------------------------------
    def step(self, tick: int) -> None:
        inbox = self._inbox(self.id)
        if inbox.shape[0] and not self._fixed_cap:
            self._room(inbox)
        g = self.G
        t = tick * self.p.dt
        if self._plain:  # the paper's agent: all in the compiled tick
            K.tick(g, self.S, self.O, self.W, self.slot_of, self.allowed, inbox, self._pa, self._ep, self._pe, t)
            if self.override is not None:
                self.override(self, tick)
            return
        own = (g[Own.X], g[Own.Y], g[Own.UX], g[Own.UY])  # its velocity over the last tick
        uz = g[_UZ]
        if self._seek is None and self._est is None:
            K.tick(g, self.S, self.O, self.W, self.slot_of, self.allowed, inbox, self._pa, self._ep, self._pe, t)
        else:
            self._tick_with_user_parts(inbox, t)
        if self._ctl is not None:
            self._command(self._ctl, t, own)
        if self.override is not None:
            self.override(self, tick)
        if self._dyn is not None:  # the command is held over the tick; beacons report the velocity
            self._u = np.array([g[Own.UX], g[Own.UY]] if self.dims == 2 else [g[Own.UX], g[Own.UY], g[_UZ]])
            g[Own.UX], g[Own.UY], g[_UZ] = own[2], own[3], uz

    # -- components (cosim.model.components) -----------------------------------------
    def _tick_with_user_parts(self, inbox: Array, t: float) -> None:
        """:func:`cosim.model.tick.tick`'s five steps, with a user's estimator after the
        observers have counted the samples (before J is measured from them) and a user's
        seeker after the compiled seeker's place (which ``Variant.USER`` leaves alone)."""
        g, S, Ob, W, pa, ep, pe = self.G, self.S, self.O, self.W, self._pa, self._ep, self._pe
        if self._est is None:
            K.tick(g, S, Ob, W, self.slot_of, self.allowed, inbox, pa, ep, pe, t)
            self.seek(t)
            return
        K.deliveries(g, S, Ob, W, self.slot_of, inbox, ep, float(pa[Param.INTERVAL]))
        ns = K.candidates(g, S, Ob, W, pa, ep, t)
        self._estimate(self._est, ns, t)
        K.select_neighbours(S, ns, g[Own.X], g[Own.Y], pa, self.allowed, g[Own.Z])
        nl = K.births_and_deaths(g, S, Ob, pa, ep, pe, t, ns)
        K.control_and_seek(g, S, Ob, pa, ep, pe, t, ns, nl)
        self.seek(t)

    def _estimate(self, est: CP.Estimator | CP.CompiledEstimator, ns: int, t: float) -> None:
        """A user estimator's update of every slot with samples since the last (its own
        link's counts, latest SNR and send time), its estimate written for the tick to read."""
        name, state, blk = self._parts.estimator, self._est_state, self.O[:ns]
        if isinstance(est, CP.CompiledEstimator):  # jit = True: one compiled call for every link
            X = self._est_x
            if X.shape[0] < self.O.shape[0]:  # a link's state per slot, kept as the tables grow
                X = self._est_x = np.concatenate([X, np.zeros((self.O.shape[0] - X.shape[0], est.width))])
            bad = np.array([-1.0, 0.0])
            self.user.call("estimator.kind", name, self.id, t, lambda: est.loop(self.O, ns, X, est.p, bad))
            if bad[0] >= 0:
                CP.outage(name, self.id, t, float(bad[1]))
            return
        cols = [blk[:, c].tolist() for c in (E.EXT_FRESH, E.EXT_RECEIVED, E.EXT_MISSED, E.EXT_SNR, E.EXT_T)]
        values = self.user.call("estimator.kind", name, self.id, t, partial(_estimates, est, state, *cols))
        for s, v in enumerate(values):
            if v is not None:
                E.external_taken(blk[s], CP.outage(name, self.id, t, v))

    def _command(self, ctl: CP.Command, t: float, own: tuple[float, float, float, float]) -> None:
        """The velocity command of a controller other than the compiled eq. 10, from the
        agent's observation (which its tick has just brought up to date)."""
        name = self._parts.controller
        state = self.body if self._dyn is not None else np.array(own[:2])
        obs = observe(self.id, self.G, self.S, self.O, self._pa, self._ep, t, own, state)
        v = self.user.call("agent.controller", name, self.id, t, lambda: ctl(obs))
        self.G[Own.UX], self.G[Own.UY] = CP.two_finite("agent.controller", name, self.id, t, v)

    def _run_body(self, what: str, call: Callable[[], Array], t: float) -> Array:
        name = self._parts.dynamics
        v = self.user.call("agent.dynamics", name, self.id, t, call)
        x = np.asarray(v) if isinstance(v, np.ndarray | list | tuple) else None
        if x is None or x.ndim != 1 or not all(CP.is_real(c) for c in x.tolist()):
            raise CP.ComponentError(f"agent.dynamics {name!r} of agent {self.id}: {what}() at t = {t:.6g} s gave "
                                    f"{v!r}: expected a state vector of real numbers")
        x = x.astype(np.float64)
        if not np.isfinite(x).all():
            raise CP.ComponentError(f"agent.dynamics {name!r} of agent {self.id}: {what}() at "
                                    f"t = {t:.6g} s gave {x!r}: expected a finite state vector")
        return x

    def _put_output(self, dyn: Dynamics) -> None:
        """Its position and velocity (``G``) from its body's state."""
        name, t = self._parts.dynamics, self.tick * self.p.dt
        v = self.user.call("agent.dynamics", name, self.id, t, lambda: dyn.output(self.body))
        try:
            parts = list(v)
        except TypeError:
            parts = []
        if len(parts) != 2 * self.dims or not all(CP.is_real(c) for c in parts):
            what = "four real numbers (px, py, vx, vy)" if self.dims == 2 else "six real numbers (px, py, pz, vx, vy, vz)"
            raise CP.ComponentError(f"agent.dynamics {name!r} of agent {self.id}: output() at t = {t:.6g} s gave "
                                    f"{v!r}: expected {what}")
        g = self.G
        if self.dims == 2:
            px, py, vx, vy = (float(c) for c in parts)
            g[Own.X], g[Own.Y], g[Own.UX], g[Own.UY] = px, py, vx, vy
        else:
            g[_POS_3D], g[_VEL_3D] = [float(c) for c in parts[:3]], [float(c) for c in parts[3:]]

    def _move(self, dyn: Dynamics, t: float, dt: float) -> None:
        """The body from ``t`` to ``t + dt`` (s) under the held command."""
        body, u = self.body, self._u
        self.body = self._run_body("update", lambda: dyn.update(t, body, u, dt), t)
        self._put_output(dyn)

    def _room(self, inbox: Array) -> None:
        """Room in the tables for the new senders of ``inbox``: at most a slot per beacon,
        so room for as many (the tables at least doubled when they grow)."""
        need = min(int(self.G[Own.SLOTS]) + inbox.shape[0], self._n)  # never more senders than agents
        if need > self.S.shape[0]:
            self._grow(need)

    def _grow(self, need: int) -> None:
        self.tables.grow(need)


def _estimates(est: CP.Estimator, state: dict[int, Any], fresh: list[float], received: list[float],
               missed: list[float], snr: list[float], ts: list[float]) -> list[Any]:
    """A user estimator's update of each slot with new samples (a link that starts anew first
    gets its initial state); the estimate of each, None for a slot without samples."""
    out: list[Any] = []
    for s, f in enumerate(fresh):
        if f > 0.0:
            state[s] = est.initial()
        n_rec, n_mis = int(received[s]), int(missed[s])
        if not (f > 0.0 or n_rec or n_mis):
            out.append(None)
            continue
        x = state[s] = est.update(state[s], n_rec, n_mis, snr[s], ts[s])
        out.append(est.value(x))
    return out
