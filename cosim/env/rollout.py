"""One episode of a policy in the environment, with what it reached and how fast it ran."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.env.parallel import CosimParallelEnv, Obs
from cosim.sim.kernel import Result

#: a policy: the observations of the live agents -> their actions
Policy = Callable[[Mapping[str, Obs]], Mapping[str, Any]]


@dataclass
class Rollout:
    steps: int
    wall_s: float  #: wall time of the steps (policy included), s
    t: npt.NDArray[np.float64] = field(repr=False)  #: time after each step, s
    team_j: npt.NDArray[np.float64] = field(repr=False)  #: the team's J after each step
    result: Result = field(repr=False)  #: the run, as ``cosim run`` gives it

    @property
    def steps_per_s(self) -> float:
        return self.steps / self.wall_s if self.wall_s > 0 else float("inf")

    def j_final(self) -> float:
        """The team's J at the horizon."""
        return float(self.team_j[-1]) if self.team_j.size else 0.0

    def j_mean(self, last_s: float | None = None) -> float:
        """The team's J averaged over the steps (of the last ``last_s`` s)."""
        keep = self.t >= self.t[-1] - last_s if last_s is not None and self.t.size else slice(None)
        return float(self.team_j[keep].mean()) if self.team_j.size else 0.0


def rollout(env: CosimParallelEnv, policy: Policy, seed: int | None = None) -> Rollout:
    """Reset ``env`` (with ``seed``) and step it with ``policy`` to the horizon."""
    obs, _ = env.reset(seed=seed)
    ts: list[float] = []
    js: list[float] = []
    t0 = time.perf_counter()
    while env.agents:
        obs, _, _, _, infos = env.step(policy(obs))
        first = next(iter(infos.values()))
        ts.append(first["t"])
        js.append(first["team_j"])
    wall = time.perf_counter() - t0
    return Rollout(steps=len(js), wall_s=wall, t=np.array(ts), team_j=np.array(js), result=env.result())
