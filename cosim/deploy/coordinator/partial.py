"""Partial outputs: what a coordinator killed at any moment leaves behind (the agent
processes' statuses as a time series, a summary marked incomplete), written atomically."""

from __future__ import annotations

import time
from collections.abc import Collection
from pathlib import Path
from typing import Any

import numpy as np

from cosim import config
from cosim.deploy.coordinator.plan import Log, Plan

PARTIAL_S = 1.0  #: the partial outputs are rewritten this often, s (wall)
#: ... in a real-time run, s (wall): each writing takes about 6 ms of CPU (22 ms of wall
#: time), which on a machine with as many cores as agent processes made the processes of a
#: paced run start windows about 2 ms late, once a second (cosim/docs/performance.md)
PARTIAL_REALTIME_S = 10.0


class Partial:
    """Files the statuses of ``plan``'s run and writes the partial outputs into ``out``
    (None: none are written, nothing is filed); ``say`` tells the user of a failure."""

    def __init__(self, plan: Plan, out: Path | None, say: Log) -> None:
        self.plan = plan
        self.out = out
        self.say = say
        self._samples: dict[int, dict[int, dict[str, Any]]] = {}  # tick -> agent -> its state in a status
        self._at = 0.0  #: time.perf_counter() of the last writing
        self.failed = False  #: writing them failed once (a full disk): not tried again

    def keep_sample(self, hosted: Collection[int], msg: dict[str, Any]) -> None:
        """File the states of the agents ``hosted`` by the process of a status ``msg``
        (what the partial time series is made of): those on the status schedule only
        (every process sends them at the same ticks; a heartbeat of a waiting process,
        at another tick, would be a sample of it alone)."""
        if self.out is None or int(msg["tick"]) % self.plan.status_ticks:
            return
        hosted = set(hosted)
        row = self._samples.setdefault(int(msg["tick"]), {})
        for a in msg.get("agents", []) if isinstance(msg.get("agents"), list) else []:
            if isinstance(a, dict) and a.get("id") in hosted:
                row[int(a["id"])] = a

    def series(self) -> dict[str, np.ndarray]:
        """The time series so far, from the agent processes' statuses (every
        ``deploy.status_interval_s`` of simulated time): ``t`` (s), ``positions`` (m,
        (T, n, 2), or (T, n, 3) for a team in space; NaN where no status came), and one row
        per link and sample: ``link_sample``,
        ``link_i``, ``link_j``, ``r_hat`` (m), ``outage_est``."""
        ticks = sorted(self._samples)
        dims = self.plan.run.team.dims
        pos = np.full((len(ticks), self.plan.n, dims), np.nan)
        li: list[int] = []
        lj: list[int] = []
        rh: list[float] = []
        oe: list[float] = []
        ls: list[int] = []
        for k, t in enumerate(ticks):
            for a, st in sorted(self._samples[t].items()):
                try:
                    pos[k, a] = [float(st[c]) for c in ("x", "y", "z")[:dims]]
                    links = [(int(r[0]), float(r[1]), float(r[2])) for r in st.get("links", [])]
                except (KeyError, TypeError, ValueError, IndexError):
                    continue
                for j, r_hat, est in links:
                    ls.append(k)
                    li.append(a)
                    lj.append(j)
                    rh.append(r_hat)
                    oe.append(est)
        return {"t": np.asarray(ticks, dtype=np.float64) * self.plan.dt, "positions": pos,
                "link_sample": np.asarray(ls, dtype=np.int64), "link_i": np.asarray(li, dtype=np.int64),
                "link_j": np.asarray(lj, dtype=np.int64), "r_hat": np.asarray(rh, dtype=np.float64),
                "outage_est": np.asarray(oe, dtype=np.float64)}

    def due(self, now: float) -> bool:
        """Whether the partial outputs are to be rewritten at ``now`` (``time.perf_counter()``)."""
        every = PARTIAL_S if self.plan.realtime is None else PARTIAL_REALTIME_S
        return self.out is not None and not self.failed and now - self._at > every

    def write(self, tick: int, wall_s: float, deploy: dict[str, Any]) -> None:
        """Write ``config.toml``, ``summary.json`` (``complete: false``, ``partial: true``;
        the run at ``tick`` after ``wall_s`` s of wall time, ``deploy`` as its
        ``summary["deploy"]``) and ``timeseries.npz`` (see :meth:`series`) into
        :attr:`out`, each atomically, so that a coordinator killed at any moment leaves
        readable outputs marked incomplete; the run's own outputs replace them at its end."""
        if self.out is None or self.failed:
            return
        self._at = time.perf_counter()
        try:
            self._write(self.out, tick, wall_s, deploy)
        except OSError as e:  # a full disk, say: the run goes on, its outputs fall back at the end
            self.failed = True
            self.say(f"coordinator: could not write the partial outputs to {self.out} ({e.strerror or e}); "
                     f"the run goes on without them")

    def _write(self, out: Path, tick: int, wall_s: float, deploy: dict[str, Any]) -> None:
        from cosim.outputs.io import write_json, write_text
        from cosim.outputs.run_folder import write_timeseries

        cfg = self.plan.cfg
        seed = self.plan.run.seed
        if not (out / "config.toml").exists():
            write_text(out / "config.toml", config.dumps(cfg))
        ts = self.series()
        write_timeseries(out / "timeseries.npz", ts, seed)
        write_json(out / "summary.json", {
            "seed": seed, "complete": False, "partial": True, "n_agents": self.plan.n,
            "incomplete_reason": "written while the run went on: the coordinator did not finish it",
            "sim_time_s": tick * self.plan.dt, "transport": "zenoh-deploy",
            "wall_time_s": wall_s,
            "timeseries": {"source": "the agent processes' status messages", "samples": int(ts["t"].size),
                           "status_interval_s": self.plan.status_ticks * self.plan.dt},
            "deploy": deploy,
        })
