"""What a run will cost, estimated from its configuration before anything is allocated.

:func:`estimate` is the one place that knows what the kernel allocates; a change to
the kernel's data structures (sparse per-link tables, say) updates it here.

Memory (bytes), in each process that holds a radio:

* ``BASE_BYTES``: the interpreter, numpy, SimPy, zenoh and the compiled kernels;
* n x n tables, allocated at the start: the radio's per-pair hash prefix and last
  arrival (``radios.Radio._prefix``, ``_last_arrival``: 8 bytes each), every agent's
  per-possible-neighbour arrays (its rows of :class:`cosim.sim.team.Tables`: ``slot_of``,
  4 bytes; ``allowed``, 1, with the fixed rule only) and
  the temporaries of building the prefix and of a tick's pairs: ``PAIR_BYTES`` per ordered
  pair (a 10,000-agent grid, J from packets: 5.2 GiB of resident memory in all against
  the 5.8 GiB estimated); a Gilbert-Elliott burst chain adds ``BURST_PAIR_BYTES`` per pair (each
  link's last state), the Gauss-Markov fading ``CHAIN_PAIR_BYTES``, and Clarke
  fading ``FADING_LINK_BYTES`` per unordered link (its terms, ``radios.fading``;
  allocated for every link, committed as links are used: an upper bound);
* per agent, its tables of senders heard (its rows of ``Tables.S``, ``O``, ``W``: 32 to
  start with, grown for every agent at once to what the most-hearing one needs):
  ``AGENT_BYTES`` (25 KB measured);
* the time series, growing with the run: per sample (``sim.duration /
  sim.sample_interval`` of them) ``SAMPLE_BYTES`` plus ``AGENT_SAMPLE_BYTES`` per agent
  and ``ROW_BYTES`` per directed link (one row per agent and neighbour: held while
  running, then copied into the arrays of ``timeseries.npz``; 163 measured). The
  links per agent are those of the rule (``fixed``: its links; ``knn``: k), else
  ``LINKS_PER_AGENT`` (a formation spread at r* = 68 m within r_x = 150 m holds about
  18; a 60 m grid 15 to 16), at most n - 1.

Wall time (s): ``TICK_COST_S`` per agent and tick plus ``SAMPLE_COST_S`` per agent
and sample. Measured on the paper's scenario (22 us per agent-tick, 230 us per
agent-sample) and a 100-agent grid (47 us per agent-tick), both rounded up: the
figure is an order of magnitude, for runs that would take days.

The memory limit is the memory available now (``MemAvailable`` of
``/proc/meminfo``, else ``os.sysconf``), or ``COSIM_MEMORY_LIMIT_GB`` (GiB, ``inf``
for none) when set.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

from cosim.config.errors import ConfigError
from radios.ticks import ticks_in_py

Cfg = dict[str, dict[str, Any]]

LIMIT_ENV = "COSIM_MEMORY_LIMIT_GB"  #: overrides the memory limit, GiB
GIB = float(1 << 30)

BASE_BYTES = 200 * (1 << 20)
PAIR_BYTES = 56
AGENT_BYTES = 32 * 1024
BURST_PAIR_BYTES = 9
CHAIN_PAIR_BYTES = 24
FADING_LINK_BYTES = 4 * 16 * 8 + 1
SAMPLE_BYTES = 1024
AGENT_SAMPLE_BYTES = 40
ROW_BYTES = 200
LINKS_PER_AGENT = 20
TICK_COST_S = 5e-5
SAMPLE_COST_S = 3e-4
#: a run this long (s, estimated) or this big (bytes) is announced before it starts
LARGE_WALL_S = 600.0
LARGE_BYTES = 1 << 30


@dataclass(frozen=True)
class Estimate:
    """A run's estimated size: counts, memory (bytes) and wall time (s)."""

    agents: int
    ticks: int
    samples: int
    links: int  #: directed links per sample (rows of the time series)
    processes: int  #: processes that each hold a radio (1 in process)
    fixed_bytes: float  #: allocated at the start (base and n x n tables)
    series_bytes: float  #: the time series, grown by the end
    wall_s: float

    @property
    def total_bytes(self) -> float:
        return self.fixed_bytes + self.series_bytes

    @property
    def large(self) -> bool:
        """Worth announcing: at least ``LARGE_WALL_S`` of wall time or ``LARGE_BYTES``."""
        return self.wall_s >= LARGE_WALL_S or self.total_bytes >= LARGE_BYTES

    def describe(self) -> str:
        """One line: counts, memory and time."""
        return (f"{self.agents} agents, {self.ticks:.4g} ticks, {self.samples:.4g} samples of about "
                f"{self.links:.4g} links: about {size(self.total_bytes)} of memory and "
                f"{duration(self.wall_s)} of wall time (at {TICK_COST_S * 1e6:g} us per agent-tick)")


def agents_of(cfg: Cfg) -> int:
    """The number of agents a configuration will have (before its positions are filled)."""
    from cosim.config.scenarios import PAPER_POSITIONS

    sc = cfg["scenario"]
    if sc["positions"]:
        return len(sc["positions"])
    return len(PAPER_POSITIONS) if sc["name"] == "paper" else int(sc["n"])


def _links_per_agent(cfg: Cfg, n: int) -> float:
    nb = cfg["neighbours"]
    if nb["rule"] == "fixed":
        return 2.0 * len(nb["links"]) / max(n, 1)
    per = float(min(int(nb["k"]), LINKS_PER_AGENT)) if nb["rule"] == "knn" else float(LINKS_PER_AGENT)
    return min(per, float(n - 1))


def _memory_pair_bytes(radio: dict[str, Any]) -> float:
    """Bytes per ordered pair of the radio's loss models with memory."""
    out = float(BURST_PAIR_BYTES) if radio["burst_p_gb"] > 0 else 0.0
    if radio["outage"] == "correlated":
        out += CHAIN_PAIR_BYTES if radio["fading_model"] == "gauss-markov" else FADING_LINK_BYTES / 2.0
    return out


def estimate(cfg: Cfg, processes: int = 1) -> Estimate:
    """The size of a run of ``cfg`` (resolved, or merged before its positions are
    filled) on ``processes`` agent processes (1: in process; a deployment's
    coordinator holds a radio too)."""
    n = agents_of(cfg)
    sim, radio = cfg["sim"], cfg["radio"]
    ticks = max(1, ticks_in_py(sim["duration"], sim["dt"]))
    samples = ticks_in_py(sim["duration"], sim["sample_interval"]) + 1
    links = round(_links_per_agent(cfg, n) * n)
    radios_held = processes + 1 if processes > 1 else 1
    pairs = float(n) * float(n)
    fixed = radios_held * (BASE_BYTES + pairs * (PAIR_BYTES + _memory_pair_bytes(radio))) + AGENT_BYTES * n
    series = float(samples) * (SAMPLE_BYTES * processes + AGENT_SAMPLE_BYTES * n + ROW_BYTES * links)
    wall = float(ticks) * n * TICK_COST_S + float(samples) * n * SAMPLE_COST_S
    return Estimate(n, ticks, samples, links, processes, fixed, series, wall)


def memory_limit() -> float:
    """Bytes a run may use: ``COSIM_MEMORY_LIMIT_GB`` if set, else the memory available
    now (inf when the system does not say)."""
    text = os.environ.get(LIMIT_ENV)
    if text is not None:
        try:
            gb = float(text)
        except ValueError:
            gb = math.nan
        if not gb > 0:
            raise ConfigError(f"{LIMIT_ENV} must be a positive number of GiB (or inf), got {text!r}")
        return gb * GIB
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except (OSError, ValueError, IndexError):
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES")) * float(os.sysconf("SC_PAGE_SIZE"))
    except (OSError, ValueError, AttributeError):
        return math.inf


def check(cfg: Cfg, processes: int = 1, limit: float | None = None) -> Estimate:
    """The estimate of a run, or :class:`ConfigError` naming the keys that make it
    too big for ``limit`` bytes (default: :func:`memory_limit`)."""
    est = estimate(cfg, processes)
    cap = memory_limit() if limit is None else limit
    if est.total_bytes <= cap:
        return est
    sim, sc = cfg["sim"], cfg["scenario"]
    where = {"custom": f"scenario.positions ({est.agents} agents)",
             "paper": f"the paper's {est.agents} agents"}.get(sc["name"], f"scenario.n = {est.agents} agents")
    on = f" on {processes} processes" if processes > 1 else ""
    raise ConfigError(
        f"{where}{on} need about {size(est.fixed_bytes)} at the start (n x n tables: {PAIR_BYTES} bytes per "
        f"pair) and sim.duration = {sim['duration']!r} s sampled every sim.sample_interval = "
        f"{sim['sample_interval']!r} s about {size(est.series_bytes)} of time series ({est.samples:.4g} samples "
        f"of about {est.links} links): {size(est.total_bytes)} in all, more than the {size(cap)} of memory "
        f"available (set {LIMIT_ENV} to change the limit)")


def size(b: float) -> str:
    """Bytes as text with a binary prefix (``12.3 GiB``)."""
    for unit, scale in (("EiB", 1 << 60), ("PiB", 1 << 50), ("TiB", 1 << 40), ("GiB", 1 << 30),
                        ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if b >= scale:
            return f"{b / scale:.3g} {unit}"
    return f"{b:.0f} B"


def duration(s: float) -> str:
    """Seconds as text in the largest fitting unit (``3.2 h``, ``70 days``)."""
    for unit, scale in (("years", 365.25 * 86400), ("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if s >= scale:
            return f"{s / scale:.3g} {unit}"
    return f"{s:.3g} s"
