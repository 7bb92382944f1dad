"""The team: every hosted agent's tables as blocks, and the regular work of the agents
that need nothing of Python at a tick done for all of them in one compiled call.

:class:`Tables` holds the state of every agent a simulation hosts as a row of a few
blocks (``S``, ``O``, ``W``, ``slot_of``, ``allowed``: what :mod:`cosim.model.tick` calls
an agent's tables); an :class:`~cosim.sim.agent.Agent`'s own arrays are views of its rows.

:class:`Team` is the simulation's clock and runs, for its *members* (agents with the
paper's controller and body, a built-in estimator, no external policy, no fault of their
own, not external), what their SimPy processes would run, in one process for the whole team. At every tick,
first of all (URGENT priority, where the clock ran), it has the transport deliver what
was sent before and open what is visible now (:meth:`Transport.before_tick`); then, in
two compiled calls, every member's position is integrated and its control tick made
(:func:`cosim.model.tick.team_tick`; then, in Python, the step of the members whose seeker
is user code, :class:`cosim.sim.seekers.Seekers`, for all of them), and the beacons of the members due are made
(:func:`cosim.model.tick.team_beacons`).

Each agent's tick is the very computation its own process made (the same compiled
:func:`~cosim.model.tick.tick` on the same arrays), the ticks of different agents are
independent given their inboxes, and the transport orders what it is handed by sender,
so the results are those of one process per agent, bit for bit. A member's beacon is
made right after its tick rather than after every agent's (NORMAL priority): nothing
between the two changes a member's state, but its crash (a crash fault acts at NORMAL
priority, before the beacons of its tick but at tick 0): a member that crashes at this
tick sends none. A member that crashes leaves the team for good: its new life (if any)
runs its own processes, as every other agent does.

An external policy acts on the members through a :class:`TeamOverride` (the RL
environment's actions, :mod:`cosim.env`): called once a tick, after the members' control
ticks and before their beacons, with their rows, it may overwrite their velocity commands
(an array operation or a compiled call for all of them), as an
:data:`~cosim.sim.agent.Override` would agent by agent; the agents that run their own
processes get it as their per-agent override.
"""

from __future__ import annotations

import itertools
from collections.abc import Generator, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import numpy.typing as npt
import simpy

from cosim.model import tick as K
from cosim.model.beacon import WIDTH, WIDTH_3D
from cosim.model.components import LinksLoop, SeekerStep, UserCode
from cosim.model.params import AgentParams
from cosim.model.tick import Own
from cosim.sim.events import Tick
from cosim.sim.seekers import Seekers
from radios import kernels as E

if TYPE_CHECKING:
    from cosim.net.transport import Transport


class Agent(Protocol):
    """What the team and the tables need of an agent (:class:`cosim.sim.agent.Agent`)."""

    id: int
    team: Team | None
    dims: int
    user: UserCode  #: its calls into user code

    @property
    def seek_step(self) -> SeekerStep | None:
        """Its user seeker's step (None: a built-in one)."""

    @property
    def seek_loop(self) -> LinksLoop | None:
        """Its user seeker's compiled loop over links (``jit = True``), else None."""

    def runs_plain(self) -> bool: ...

    def bind(self) -> None: ...


Array = npt.NDArray[np.float64]
Rows = npt.NDArray[np.int64]


class TeamOverride(Protocol):
    """An external policy's hook on the control ticks of every agent of a simulation
    (``Simulation(cfg, team_override=...)``): either may overwrite velocity commands
    (``G[..., Own.UX:Own.UY + 1]``, m/s) before they are beaconed and integrated."""

    def team(self, team: Team, rows: Rows, tick: int) -> None:
        """After the control ticks of the members of rows ``rows`` (of ``team.G``,
        ``team.tables``; their ids ``team.ids[rows]``) at ``tick``, before their beacons."""

    def __call__(self, agent: Any, tick: int) -> None:
        """After the control tick of ``agent``, one that runs its own processes (an
        :data:`~cosim.sim.agent.Override`)."""


#: fewer members than this are ticked in this thread alone, whatever ``sim.threads`` says:
#: handing a share to another thread costs tens of us, the ticks of ten agents some 30 us
THREADS_MIN = 64


class Tables:
    """The tables of ``n_hosted`` agents of a team of ``n_agents``, a row each (in the
    order the simulation hosts them): ``S`` (cap, :data:`~cosim.model.tick.SLOT_WIDTH`),
    ``O`` (cap, :data:`radios.kernels.ROW`), ``W`` (cap, ``window``), ``slot_of``
    (``n_agents``, int32; -1: never heard) and ``allowed`` (uint8: ``n_agents`` with the
    fixed neighbour rule, ``fixed_rule``; else empty). ``cap``, the slots per
    agent, is every sender for a team of up to 256 (never grown), else 32 to start with
    and grown for all rows when one agent needs more (:meth:`grow`): slots past an agent's
    own count are never read, so the room changes no result."""

    def __init__(self, n_hosted: int, n_agents: int, window: int, fixed_rule: bool = False) -> None:
        self.n = n_agents
        cap = n_agents if n_agents <= 256 else 32
        self.fixed = cap == n_agents  #: room for every sender: never grows
        self.S = np.zeros((n_hosted, cap, K.SLOT_WIDTH))
        self.O = np.zeros((n_hosted, cap, E.ROW))
        self.W = np.zeros((n_hosted, cap, window))
        self.slot_of = np.full((n_hosted, n_agents), -1, dtype=np.int32)
        self.allowed = np.zeros((n_hosted, n_agents if fixed_rule else 0), dtype=np.uint8)
        self.agents: list[Agent] = []  #: whose views these rows are (rebound after a growth)

    @property
    def cap(self) -> int:
        return int(self.S.shape[1])

    def reset(self, k: int) -> None:
        """Row ``k`` as new: no sender heard (the ``allowed`` row stays: it is the agent's)."""
        self.S[k] = 0.0
        self.O[k] = 0.0
        self.W[k] = 0.0
        self.slot_of[k] = -1

    def grow(self, need: int) -> None:
        """Room for at least ``need`` senders in every row (at least doubled, at most one
        per agent of the team); every agent's views rebound."""
        cap = self.cap
        if need <= cap:
            return
        new = max(need, min(2 * cap, self.n))
        for name in ("S", "O", "W"):
            old = getattr(self, name)
            block = np.zeros((old.shape[0], new, old.shape[2]))
            block[:, :cap] = old
            setattr(self, name, block)
        for a in self.agents:
            a.bind()


class Team:
    """The members' control ticks and beacons, each a compiled call for all of them (see
    the module's docstring). ``agents``: every hosted agent, in the order of their rows
    (``G``, ``tables``); those that are members are those :meth:`member` accepts.
    ``override``: an external policy's hook on the members' ticks (:class:`TeamOverride`)."""

    def __init__(self, env: simpy.Environment, agents: Sequence[Agent], G: Array, tables: Tables,
                 p: AgentParams, transport: Transport, crash_ticks: dict[int, int] | None = None,
                 threads: int = 1, override: TeamOverride | None = None) -> None:
        self.env = env
        self.override = override  #: the policy's hook on the members' ticks (None: the paper's controller)
        self.G = G
        self.tables = tables
        self.transport = transport
        self.dt = p.dt
        self.period = p.beacon_ticks
        self._pa, self._ep, self._pe = p.array(), p.estimator.array(), p.esc.array()
        self.ids = np.array([a.id for a in agents], dtype=np.int64)
        self._width = WIDTH_3D if agents and agents[0].dims == 3 else WIDTH  # its beacon rows' columns
        rows = [k for k, a in enumerate(agents) if self.member(a)]
        self.active = np.zeros(len(agents), dtype=bool)
        self.active[rows] = True
        self._agents = agents
        #: per row, whether its seeker is user code (stepped after the compiled ticks, all together)
        self._seeks = np.array([a.seek_step is not None for a in agents], dtype=bool)
        steps = {k: a.seek_step for k, a in enumerate(agents) if a.seek_step is not None}
        first = agents[next(iter(steps))] if steps else None
        self._seekers = None if first is None else Seekers(first.user, p.parts.seeker, steps,
                                                           {k: agents[k].id for k in steps}, first.seek_loop, p.dt)
        self._due = np.flatnonzero(self.active)
        self._send = np.empty(len(agents), dtype=np.int64)  # the members that send at a tick, rows
        self.seq = np.zeros(len(agents), dtype=np.int64)  #: the next beacon's sequence number (life 0)
        offsets = p.beacon_offsets
        self.next_beacon = np.array([offsets[a.id] if offsets else 0 for a in agents], dtype=np.int64)
        #: per row, the tick > 0 its agent crashes at (a crash fault), -1: none
        self.crash_tick = np.full(len(agents), -1, dtype=np.int64)
        for a_id, t in (crash_ticks or {}).items():
            if t > 0:
                self.crash_tick[np.flatnonzero(self.ids == a_id)] = t
        for k in rows:
            agents[k].team = self
        self.threads = threads
        #: the other threads that share the members' ticks (None: this thread alone)
        self._pool = ThreadPoolExecutor(threads - 1, thread_name_prefix="cosim-team") if threads > 1 else None

    @staticmethod
    def member(a: Agent) -> bool:
        """Whether the team can run ``a``'s ticks and beacons: nothing of its own in Python."""
        return a.runs_plain()

    @property
    def size(self) -> int:
        return int(self._due.size)

    def leave(self, k: int) -> None:
        """The agent of row ``k`` (a member) crashed: the team runs it no more."""
        self.active[k] = False
        self._due = np.flatnonzero(self.active)

    def start(self) -> None:
        """Start the clock and the team's ticks (where the members' own processes would start)."""
        self.env.process(self._run())

    def close(self) -> None:
        """Let its threads go (if it has any)."""
        if self._pool is not None:
            self._pool.shutdown(wait=False)

    def _run(self) -> Generator[simpy.events.Event, Any, None]:

        ev = Tick(self.env)
        ring = self.transport.ring
        integrate = False  # every member ticked first at tick 0: no move before it
        while True:
            now = int(self.env.now)
            self.transport.before_tick(now)
            if self._due.size:
                self._tick(ring, now, integrate)
                integrate = True
            yield ev.again(1)

    def _tick(self, ring: Any, now: int, integrate: bool) -> None:
        """Every member's tick at ``now``, then the beacons of those due."""
        t, due = self.tables, self._due
        rows, lo, hi = ring.take_many(self.ids[due])
        if not t.fixed:  # room for every sender new in the inboxes
            need = int(np.max(np.minimum(self.G[due, Own.SLOTS].astype(np.int64) + (hi - lo), t.n)))
            if need > t.cap:
                t.grow(need)
        args = (self.G, t.S, t.O, t.W, t.slot_of, t.allowed, rows)
        tail = (self._pa, self._ep, self._pe, now * self.dt, integrate)
        if self._pool is None or due.size < THREADS_MIN:
            K.team_tick(due, *args, lo, hi, *tail)
        else:  # contiguous shares of the members, one per thread, this one's last
            cuts = np.linspace(0, due.size, self.threads + 1).astype(np.int64).tolist()
            parts = [self._pool.submit(K.team_tick, due[a:b], *args, lo[a:b], hi[a:b], *tail)
                     for a, b in itertools.pairwise(cuts[1:])]
            K.team_tick(due[:cuts[1]], *args, lo[:cuts[1]], hi[:cuts[1]], *tail)
            for f in parts:
                f.result()
        if self._seekers is not None:  # each member's seeker touches its own rows alone: in any order after the ticks
            self._seekers.step(due[self._seeks[due]], self.G, t.S, self._pa, self._pe, now * self.dt)
        if self.override is not None:
            self.override.team(self, due, now)
        send = self._send
        m = K.team_due(due, self.next_beacon, self.crash_tick, now, self.period, send)
        if m:
            out = np.empty((m, self._width))  # the transport keeps it
            K.team_beacons(send[:m], self.G, self.ids, self.seq, now, self.dt, out)
            self.transport.broadcast_rows(out)
