"""Which agent process hosts which agents.

:func:`blocks` cuts agents ``0..n-1`` into contiguous blocks of sizes differing by at
most one. :func:`assign` does so for a deployment: a crash fault kills its agent's
process, so each crashing agent runs alone and the others share the remaining
processes (at least one), in blocks of their order. :func:`of_config` does so for a
configuration (what ``cosim deploy`` runs and ``cosim coordinator`` suggests).
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from typing import Any

from cosim.config.errors import ConfigError
from cosim.config.runspec import RunSpec


def blocks(n: int, processes: int) -> list[list[int]]:
    """Agents ``0..n-1`` in ``processes`` contiguous blocks of sizes differing by at most one."""
    if not 1 <= processes <= n:
        raise ConfigError(f"--processes must be between 1 and the number of agents ({n}), got {processes}")
    base, extra = divmod(n, processes)
    out, a = [], 0
    for k in range(processes):
        size = base + (1 if k < extra else 0)
        out.append(list(range(a, a + size)))
        a += size
    return out


def assign(n: int, processes: int, crashing: Collection[int] = ()) -> list[list[int]]:
    """The agents of each of ``processes`` processes (each list sorted, the lists by their
    lowest agent): each agent of ``crashing`` alone, the others in
    ``processes - len(crashing)`` (at least one) contiguous blocks of their order."""
    blocks(n, processes)  # checks the count
    if not crashing:
        return blocks(n, processes)
    others = [a for a in range(n) if a not in crashing]
    out = [[a] for a in sorted(crashing)]
    if others:
        k = min(max(1, processes - len(crashing)), len(others))
        out += [[others[i] for i in b] for b in blocks(len(others), k)]
    return sorted(out)


def of_config(run: RunSpec | Mapping[str, Any], processes: int) -> list[list[int]]:
    """:func:`assign` for the agents of run ``run`` (a spec, or a resolved table made one):
    a crash fault kills its agent's process, and so does an external agent's silence
    (``scenario.external``): each of them runs alone."""
    from cosim import config
    from cosim import faults as F

    run = config.spec(run)
    alone = {f.agent for f in run.faults if isinstance(f, F.Crash)} | set(run.team.external)
    return assign(run.team.n, processes, alone)
