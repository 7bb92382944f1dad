"""A random-policy baseline for ``cosim.env``: every agent samples its action uniformly from
its action space at every step (each space seeded from ``--seed``, no global random).

    python experiments/env/random_policy.py --duration 10 --seed 1                       # velocity
    python experiments/env/random_policy.py --duration 10 --seed 1 --action rhat_bias

Prints one JSON line, as ``paper_policy.py`` does.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from paper_policy import arguments, report


def random_policy(env: Any, seed: int) -> Any:
    """A policy sampling each agent's action space, the spaces seeded ``seed``, ``seed + 1``, ..."""
    for i, agent in enumerate(env.possible_agents):
        env.action_space(agent).seed(seed + i)

    def policy(observations: Mapping[str, Any]) -> dict[str, Any]:
        return {a: env.action_space(a).sample() for a in observations}

    return policy


def main(argv: list[str] | None = None) -> int:
    from cosim import env
    from cosim.env.rollout import rollout

    a = arguments(__doc__ or "", argv, choose_action=True)
    e = env.parallel_env(a.config, sets=[*a.sets, f"sim.duration={a.duration}"], action=a.action,
                         ticks_per_step=a.ticks_per_step, max_cycles=None)  # to --duration
    try:
        r = rollout(e, random_policy(e, a.seed), seed=a.seed)
    finally:
        e.close()
    print(json.dumps(report(r, a, policy="random", action=a.action, ticks_per_step=e.ticks_per_step)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
