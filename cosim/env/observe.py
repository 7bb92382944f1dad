"""What the environment shows: each agent's observation, the team's state and its J.

The environment pauses the kernel before a tick T (:meth:`cosim.sim.kernel.Simulation.advance`):
every agent has run its control tick T - 1 and holds its velocity command for T. Its
position *at T* is therefore known exactly, ``x + dt u`` (what its next tick
integrates), and that is the position shown; the rest is as its last tick left it.

An agent's observation is one float32 vector, :func:`size` long (``n`` agents):

* ``[0:2]``: its own position at T, m;
* then one row of :data:`FIELDS` per other agent, in id order (agent i's rows skip i):
  ``heard`` (1 once a beacon of that agent was taken, the mask: 0 pads an agent never
  heard, and the row is all zeros), the position it last reported (m), the age of that
  report (s, T dt less its send time: negative only under a clock-offset fault),
  the estimated outage of the link from it, and ``link`` (1 while it is a neighbour).

:func:`unpack` turns a vector back into named arrays.

The global state (:func:`global_state`, the environment's ``state()``, for a centralised
critic) is the truth at T, one float32 vector, :func:`state_size` long:

* ``[0]``: the time T dt, s;
* then one row of :data:`AGENT_FIELDS` per agent, in id order: its true position at T
  (m), the velocity command it holds for tick T (m/s), ``alive`` (0 while crashed);
* then one row of :data:`PAIR_FIELDS` per ordered pair i -> j, j != i (i in id order,
  then j in id order): ``link`` (1 while i counts j a neighbour), the true spacing (m),
  the true outage at that spacing (the channel model), and, for a link (0 otherwise),
  i's r_hat of it (m) and i's estimated outage of it.

:func:`unpack_state` names the parts (the pairs as n x n arrays, 0 on the diagonal).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from cosim.jit import jit
from cosim.model.tick import Own, Slot
from radios import kernels as E
from radios.channel import index, index_at, outage

if TYPE_CHECKING:
    from cosim.sim.kernel import Simulation

Array = npt.NDArray[np.float64]

#: the columns of each other agent's row
FIELDS = ("heard", "x", "y", "age", "outage_est", "link")
NF = len(FIELDS)
OWN = 2  #: own position (x, y) first
#: the columns of each agent's row of the global state
AGENT_FIELDS = ("x", "y", "vx", "vy", "alive")
#: the columns of each ordered pair's row of the global state
PAIR_FIELDS = ("link", "spacing", "outage_true", "r_hat", "outage_est")


def size(n_agents: int) -> int:
    """Length of an observation for a team of ``n_agents``."""
    return OWN + len(FIELDS) * (n_agents - 1)


def bounds(n_agents: int) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
    """The observation's low and high bounds (positions and ages unbounded)."""
    lo_row = np.array([0.0, -np.inf, -np.inf, -np.inf, 0.0, 0.0], dtype=np.float32)
    hi_row = np.array([1.0, np.inf, np.inf, np.inf, 1.0, 1.0], dtype=np.float32)
    own = np.full(OWN, np.inf, dtype=np.float32)
    k = n_agents - 1
    return np.concatenate([-own, np.tile(lo_row, k)]), np.concatenate([own, np.tile(hi_row, k)])


def unpack(obs: npt.ArrayLike, n_agents: int) -> dict[str, Any]:
    """An observation as ``own`` (2,) and, per other agent in id order, each of :data:`FIELDS`
    (n - 1,) (``heard`` and ``link`` as bools)."""
    v = np.asarray(obs, dtype=np.float64)
    if v.shape != (size(n_agents),):
        raise ValueError(f"an observation of {n_agents} agents has shape ({size(n_agents)},), got {v.shape}")
    rows = v[OWN:].reshape(n_agents - 1, len(FIELDS))
    out: dict[str, Any] = {"own": v[:OWN]}
    for c, name in enumerate(FIELDS):
        out[name] = rows[:, c] > 0.5 if name in ("heard", "link") else rows[:, c]
    return out


def observations(sim: Simulation, out: npt.NDArray[np.float32] | None = None,
                 ep: Array | None = None) -> npt.NDArray[np.float32]:
    """Every hosted agent's observation at the paused tick, a row each (in id order), in one
    compiled call, into ``out`` ((hosted, :func:`size`) float32; a new block if None);
    ``ep``: the estimator's parameters (``sim.params.estimator.array()``, made if None)."""
    if out is None:
        out = np.empty((sim.state.shape[0], size(sim.n)), dtype=np.float32)
    t = sim.tables
    _observe(sim.state, t.S, t.O, sim.team.ids, sim.params.estimator.array() if ep is None else ep, sim.dt,
             int(sim.env.now) * sim.dt, out)
    return out


@jit
def _observe(G: np.ndarray, S3: np.ndarray, O3: np.ndarray, ids: np.ndarray, ep: np.ndarray, dt: float,
             t: float, out: np.ndarray) -> None:
    """Row ``k`` of ``out``: the observation of the agent of row ``k`` of ``G`` (its tables
    ``S3[k]``, ``O3[k]``, its id ``ids[k]``) at time ``t`` (s), computed in float64 and
    rounded once into ``out``'s float32."""
    for k in range(G.shape[0]):
        row = out[k]
        row[:] = 0.0
        g = G[k]
        row[0] = g[Own.X] + dt * g[Own.UX]
        row[1] = g[Own.Y] + dt * g[Own.UY]
        _fill(S3[k], O3[k], int(g[Own.SLOTS]), ep, int(ids[k]), t, row)


def state_size(n_agents: int) -> int:
    """Length of the global state of a team of ``n_agents``."""
    return 1 + len(AGENT_FIELDS) * n_agents + len(PAIR_FIELDS) * n_agents * (n_agents - 1)


def state_bounds(n_agents: int) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
    """The global state's low and high bounds (time >= 0, flags and outages in [0, 1],
    spacings >= 0; positions, velocities and r_hat unbounded)."""
    inf = np.inf
    agent_lo, agent_hi = [-inf, -inf, -inf, -inf, 0.0], [inf, inf, inf, inf, 1.0]
    pair_lo, pair_hi = [0.0, 0.0, 0.0, -inf, 0.0], [1.0, inf, 1.0, inf, 1.0]
    k = n_agents * (n_agents - 1)
    lo = np.concatenate([[0.0], np.tile(agent_lo, n_agents), np.tile(pair_lo, k)])
    hi = np.concatenate([[inf], np.tile(agent_hi, n_agents), np.tile(pair_hi, k)])
    return lo.astype(np.float32), hi.astype(np.float32)


def global_state(st: EnvState) -> npt.NDArray[np.float32]:
    """The global state of ``st`` (the layout above)."""
    n = st.positions.shape[0]
    agents = np.column_stack([st.positions, st.velocities, st.alive])
    d = st.positions[None, :, :] - st.positions[:, None, :]
    spacing = np.hypot(d[..., 0], d[..., 1])  # [i, j]: from i to j, m
    off = ~np.eye(n, dtype=np.bool_)
    pairs = np.zeros((n, n, len(PAIR_FIELDS)))
    pairs[..., 1] = spacing
    pairs[off, 2] = outage(np.maximum(spacing[off], 1e-9), st.simulation.params.channel)
    i, j = st.links[:, 0].astype(np.int64), st.links[:, 1].astype(np.int64)
    pairs[i, j, 0] = 1.0
    pairs[i, j, 3] = st.links[:, 2]
    pairs[i, j, 4] = st.links[:, 4]
    return np.concatenate([[st.t], agents.ravel(), pairs[off].ravel()]).astype(np.float32)


def unpack_state(state: npt.ArrayLike, n_agents: int) -> dict[str, Any]:
    """A global state as ``t``, each of :data:`AGENT_FIELDS` (n,) and each of
    :data:`PAIR_FIELDS` (n, n) ([i, j]: the pair i -> j; 0 on the diagonal); ``alive`` and
    ``link`` as bools."""
    v = np.asarray(state, dtype=np.float64)
    n = n_agents
    if v.shape != (state_size(n),):
        raise ValueError(f"a global state of {n} agents has shape ({state_size(n)},), got {v.shape}")
    a = 1 + len(AGENT_FIELDS) * n
    agents = v[1:a].reshape(n, len(AGENT_FIELDS))
    pairs = np.zeros((n, n, len(PAIR_FIELDS)))
    pairs[~np.eye(n, dtype=np.bool_)] = v[a:].reshape(-1, len(PAIR_FIELDS))
    out: dict[str, Any] = {"t": float(v[0])}
    for c, name in enumerate(AGENT_FIELDS):
        out[name] = agents[:, c] > 0.5 if name == "alive" else agents[:, c]
    for c, name in enumerate(PAIR_FIELDS):
        out[name] = pairs[..., c] > 0.5 if name == "link" else pairs[..., c]
    return out


@jit
def _fill(S: np.ndarray, Ob: np.ndarray, ns: int, ep: np.ndarray, me: int, t: float, row: np.ndarray) -> None:
    """The rows of :data:`FIELDS` of the senders in the first ``ns`` slots, at time ``t``
    (s), into an observation ``row`` (after its own position)."""
    nf = NF
    for s in range(ns):
        j = int(S[s, Slot.SENDER])
        if S[s, Slot.HEARD] == 0.0:
            continue
        r = OWN + (j if j < me else j - 1) * nf
        row[r] = 1.0
        row[r + 1] = S[s, Slot.X]
        row[r + 2] = S[s, Slot.Y]
        row[r + 3] = t - S[s, Slot.T_SEND]
        row[r + 4] = E.est_value(Ob[s], ep)
        row[r + 5] = S[s, Slot.LINK]


@dataclass(frozen=True)
class EnvState:
    """The team at the paused tick, what a reward function is given."""

    tick: int  #: the tick the kernel is paused before
    t: float  #: its time, s
    positions: Array  #: (n, 2) true positions at the tick, m
    velocities: Array  #: (n, 2) the velocity commands held for the tick, m/s
    alive: npt.NDArray[np.bool_]  #: (n,) up (not crashed)
    links: Array  #: (k, 6) every link i -> j: i, j, r_hat (m), true spacing (m), estimated and true outage
    j: Array  #: (k,) the index J of each link at its true spacing (channel.j_scale units)
    team_j: float  #: the mean of ``j`` (0 with no link): the default reward
    agents: Sequence[str]  #: the names of the agents still in the episode
    simulation: Simulation  #: the kernel itself (read it; changing it changes the run)


def state(sim: Simulation, agents: Sequence[str]) -> EnvState:
    """The team at the paused tick: links as the recorder takes them
    (:func:`cosim.sim.recorder.snapshot`), positions carried to the tick."""
    from cosim.sim.recorder import snapshot

    ch = sim.params.channel
    pos, alive, rows = snapshot(sim.agents, sim.n, ch, ahead=sim.dt)
    r = rows[:, 3]
    ok = np.isfinite(r)
    j = np.zeros(r.shape)
    j[ok] = index(np.maximum(r[ok], 1e-9), ch)
    team = float(j[ok].mean()) if ok.any() else 0.0
    vel = np.zeros((sim.n, 2))
    for a in sim.agents:
        vel[a.id] = a.velocity
    return EnvState(tick=int(sim.env.now), t=int(sim.env.now) * sim.dt, positions=pos, velocities=vel, alive=alive,
                    links=rows, j=j, team_j=team, agents=tuple(agents), simulation=sim)


def team_j(sim: Simulation, links: npt.NDArray[np.int64]) -> float:
    """The team's J at the paused tick (:attr:`EnvState.team_j`, the default reward, to the
    bit) and, into ``links`` (n,), every agent's links, in one compiled call."""
    ch = sim.params.channel
    return float(_team_j(sim.state, sim.tables.S, sim.team.ids, sim.dt, ch.outage_coeff, ch.nu_p, ch.r_min, ch.r_x,
                         ch.nu_s, ch.j_scale, links))


@jit
def _team_j(G: np.ndarray, S3: np.ndarray, ids: np.ndarray, dt: float, c: float, nu_p: float, r_min: float,
            r_x: float, nu_s: float, j_scale: float, links: np.ndarray) -> float:
    """What :func:`state` computes of the links for ``team_j``, the same operations on the
    same numbers: positions carried ``dt`` ahead, each link's J at its true spacing (agents
    in row order, links in slot order), their mean as numpy takes it (:func:`_pairwise`)."""
    n = links.size
    pos = np.full((n, 2), np.nan)
    for k in range(G.shape[0]):
        pos[ids[k], 0] = G[k, Own.X] + dt * G[k, Own.UX]
        pos[ids[k], 1] = G[k, Own.Y] + dt * G[k, Own.UY]
    links[:] = 0
    jv = np.empty(n * n)
    m = 0
    for k in range(G.shape[0]):
        i = ids[k]
        S = S3[k]
        for s in range(int(G[k, Own.SLOTS])):
            if S[s, Slot.LINK] > 0:
                links[i] += 1
                j = int(S[s, Slot.SENDER])
                dx = pos[j, 0] - pos[i, 0]
                dy = pos[j, 1] - pos[i, 1]
                r = math.sqrt(dx * dx + dy * dy)
                if math.isfinite(r):
                    jv[m] = index_at(max(r, 1e-9), c, nu_p, r_min, r_x, nu_s, j_scale)
                    m += 1
    return (0.0 + _pairwise(jv, 0, m)) / m if m else 0.0  # numpy's sum starts from 0


@jit
def _pairwise(a: np.ndarray, lo: int, n: int) -> float:
    """The sum of ``a[lo:lo + n]`` as numpy adds it (its pairwise summation: blocks of up to
    128 in eight running sums, longer spans split in two at a multiple of 8 below the half
    and the two sums added), so that ``0.0 + _pairwise(a, 0, n)`` is ``a[:n].sum()`` and a
    mean is numpy's, to the bit. Iterative (numba cannot cache a recursive function)."""
    if n <= 128:
        return _block(a, lo, n)
    depth = 64  # spans halve at every level: far more than any array needs
    span_lo = np.empty(depth, dtype=np.int64)
    span_n = np.empty(depth, dtype=np.int64)
    stage = np.empty(depth, dtype=np.int64)  # 0: left half next, 1: right half next, 2: both summed
    sums = np.empty(depth + 1)
    top, ns = 0, 0
    span_lo[0], span_n[0], stage[0] = lo, n, 0
    while top >= 0:
        s_lo, s_n = span_lo[top], span_n[top]
        if s_n <= 128:
            sums[ns] = _block(a, s_lo, s_n)
            ns += 1
            top -= 1
            continue
        half = s_n // 2
        half -= half % 8
        if stage[top] == 2:
            sums[ns - 2] = sums[ns - 2] + sums[ns - 1]
            ns -= 1
            top -= 1
            continue
        first = stage[top] == 0
        stage[top] += 1
        top += 1
        span_lo[top] = s_lo if first else s_lo + half
        span_n[top] = half if first else s_n - half
        stage[top] = 0
    return sums[0]


@jit
def _block(a: np.ndarray, lo: int, n: int) -> float:
    """numpy's sum of a span of at most 128: in order below 8, else eight running sums."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r = a[lo:lo + 8].copy()
    i = 8
    while i < n - n % 8:
        for u in range(8):
            r[u] += a[lo + i + u]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += a[lo + i]
        i += 1
    return res
