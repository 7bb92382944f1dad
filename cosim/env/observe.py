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

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from cosim.model.tick import Own, Slot
from radios import kernels as E
from radios.channel import index, outage
from radios.kernels import jit

if TYPE_CHECKING:
    from cosim.sim.kernel import Simulation

Array = npt.NDArray[np.float64]

#: the columns of each other agent's row
FIELDS = ("heard", "x", "y", "age", "outage_est", "link")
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


def observation(sim: Simulation, k: int) -> npt.NDArray[np.float32]:
    """The observation of the ``k``-th agent of ``sim`` (its id order) at the paused tick."""
    a = sim.agents[k]
    out = np.zeros(size(sim.n))
    out[:OWN] = a.position + sim.dt * a.velocity
    _fill(a.S, a.O, int(a.G[Own.SLOTS]), a.p.estimator.array(), a.id, int(sim.env.now) * sim.dt,
          out[OWN:].reshape(sim.n - 1, len(FIELDS)))
    return out.astype(np.float32)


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
def _fill(S: np.ndarray, Ob: np.ndarray, ns: int, ep: np.ndarray, me: int, t: float, rows: np.ndarray) -> None:
    """The rows of :data:`FIELDS` of the senders in the first ``ns`` slots, at time ``t`` (s)."""
    for s in range(ns):
        j = int(S[s, Slot.SENDER])
        if S[s, Slot.HEARD] == 0.0:
            continue
        r = j if j < me else j - 1
        rows[r, 0] = 1.0
        rows[r, 1] = S[s, Slot.X]
        rows[r, 2] = S[s, Slot.Y]
        rows[r, 3] = t - S[s, Slot.T_SEND]
        rows[r, 4] = E.est_value(Ob[s], ep)
        rows[r, 5] = S[s, Slot.LINK]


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
