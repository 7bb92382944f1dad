"""The paper's controller (eq. 10 with the extremum seekers of eq. 11) as a policy of
``cosim.env``: with ``action="rhat_bias"`` it adds nothing to any link's r_hat, so every
agent's own control law and seekers act alone, and the episode is ``cosim run`` to the bit.

    python experiments/env/paper_policy.py --duration 10 --seed 1
    python experiments/env/paper_policy.py --duration 1 --out runs/env-paper   # also write the run folder
    python experiments/env/paper_policy.py --duration 10 --bias 10             # the paper's, every r_hat + 10 m

Prints one JSON line: the team's J at the horizon and averaged over the last second, the
steps, the wall time and steps per second, and the run's ``summary.json`` figures.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping
from typing import Any

import numpy as np

ACTION = "rhat_bias"


def paper_policy(observations: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """No offset on any r_hat, for every live agent."""
    return {a: np.zeros(1, dtype=np.float32) for a in observations}


def offset_policy(b: float) -> Any:
    """The paper's controller with every r_hat offset by ``b`` (m) in the control law."""
    def policy(observations: Mapping[str, Any]) -> dict[str, np.ndarray]:
        return {a: np.full(1, b, dtype=np.float32) for a in observations}

    return policy


def arguments(doc: str, argv: list[str] | None, choose_action: bool = False, bias: bool = False) -> argparse.Namespace:
    """The flags both scripts of this folder take (``--action`` where the policy may
    choose, ``--bias`` for the paper's)."""
    ap = argparse.ArgumentParser(description=doc.split("\n")[0])
    if choose_action:
        ap.add_argument("--action", choices=("velocity", "rhat_bias"), default="velocity", help="the action kind")
    if bias:
        ap.add_argument("--bias", type=float, default=0.0, help="a constant offset on every r_hat, m (0: the paper's)")
    ap.add_argument("config", nargs="?", help="TOML configuration (default: the paper's scenario)")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds (sim.duration)")
    ap.add_argument("--seed", type=int, default=1, help="the run's seed")
    ap.add_argument("--ticks-per-step", type=int, default=None, help="control ticks per step (default 1)")
    ap.add_argument("--out", default=None, help="also write the run folder here (as cosim run --out)")
    return ap.parse_args(argv)


def report(r: Any, a: argparse.Namespace, **extra: Any) -> dict[str, Any]:
    """What both scripts print (and write the run folder if asked)."""
    s = r.result.summary
    row = {**extra, "duration_s": a.duration, "seed": a.seed, "steps": r.steps, "wall_s": round(r.wall_s, 2),
           "steps_per_s": round(r.steps_per_s, 1), "j_final": round(r.j_final(), 3),
           "j_mean_last_1s": round(r.j_mean(1.0), 3), "links_final": s["links_final"],
           "spacing_median": s["spacing_median"], "connected_throughout": s["connected_throughout"]}
    if a.out:
        from pathlib import Path

        from cosim.outputs.run_folder import write_run

        write_run(Path(a.out), r.result, figures=True)
    return row


def main(argv: list[str] | None = None) -> int:
    from cosim import env
    from cosim.env.rollout import rollout

    a = arguments(__doc__ or "", argv, bias=True)
    e = env.parallel_env(a.config, sets=[*a.sets, f"sim.duration={a.duration}"], action=ACTION,
                         ticks_per_step=a.ticks_per_step, max_cycles=None)  # to --duration
    try:
        r = rollout(e, offset_policy(a.bias) if a.bias else paper_policy, seed=a.seed)
    finally:
        e.close()
    name = f"paper, r_hat + {a.bias:g} m" if a.bias else "paper"
    print(json.dumps(report(r, a, policy=name, action=ACTION, ticks_per_step=e.ticks_per_step)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
