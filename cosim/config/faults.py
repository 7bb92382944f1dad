"""Fault injection, declared in the configuration as a ``[[faults]]`` list.

Every entry has a ``kind``, its targets and a time window ``start`` to ``end``
(s; ``end`` defaults to the end of the run). Kinds:

* ``blackout``: no packet on a ``link = [a, b]`` (both ways) or to and from an ``agent``;
* ``partition``: ``groups = [[...], [...]]`` cannot hear each other (heals at ``end``);
* ``burst_loss``: Gilbert-Elliott losses on a ``link`` (``p_gb``, ``p_bg``, ``loss_bad``);
* ``corrupt``: a ``fraction`` of packets (from ``agent``, or all) has one bit flipped in
  flight, in one of the beacon's fields; receivers reject what their checks catch
  (:mod:`cosim.net.medium`) and use what they cannot tell from a true beacon;
* ``duplicate``: a ``fraction`` of delivered packets arrives twice (one tick apart);
* ``reorder``: a ``fraction`` of delivered packets is held back ``extra_ms``;
* ``crash``: ``agent`` stops at ``start``; with ``restart`` (s) it comes back there as a
  new life: its state is lost, its sequence numbers restart in a new epoch;
* ``clock_offset``: ``agent`` stamps its beacons ``offset_ms`` off;
* ``spoof``: ``agent`` sends ``as_agent``'s id, and/or reports ``position = [x, y]``.

Decisions (which packet is corrupted, duplicated, ...) are counter-based draws
keyed like every other per-packet draw, so they are reproducible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.config.errors import ConfigError

KINDS = ("blackout", "partition", "burst_loss", "corrupt", "duplicate", "reorder", "crash",
         "clock_offset", "spoof")

#: keys each kind accepts (beyond kind, start, end) and their types
_KEYS: dict[str, dict[str, Any]] = {
    "blackout": {"link": list, "agent": int},
    "partition": {"groups": list},
    "burst_loss": {"link": list, "p_gb": float, "p_bg": float, "loss_bad": float, "loss_good": float},
    "corrupt": {"fraction": float, "agent": int},
    "duplicate": {"fraction": float, "agent": int},
    "reorder": {"fraction": float, "agent": int, "extra_ms": float},
    "crash": {"agent": int, "restart": float},
    "clock_offset": {"agent": int, "offset_ms": float},
    "spoof": {"agent": int, "as_agent": int, "position": list},
}
_REQUIRED = {
    "partition": ("groups",), "burst_loss": ("link",), "corrupt": ("fraction",),
    "duplicate": ("fraction",), "reorder": ("fraction",), "crash": ("agent",),
    "clock_offset": ("agent", "offset_ms"), "spoof": ("agent",),
}


def entries_of(cfg: Any) -> list[dict[str, Any]]:
    """The resolved ``[[faults]]`` of a configuration (empty if none)."""
    out: list[dict[str, Any]] = list(cfg.get("faults", []))
    return out


def validate(entries: Any, n_agents: int, duration: float) -> list[dict[str, Any]]:
    """Check a ``[[faults]]`` list; returns it resolved (floats, ``end`` filled in)."""
    if not isinstance(entries, list):
        raise ConfigError(f"faults must be a list of tables ([[faults]]), got {entries!r}")
    out = []
    for k, e in enumerate(entries):
        where = f"faults[{k}]"
        if not isinstance(e, dict):
            raise ConfigError(f"{where} must be a table, got {e!r}")
        kind = e.get("kind")
        if kind not in KINDS:
            raise ConfigError(f"{where}.kind must be one of {list(KINDS)}, got {kind!r}")
        allowed = {"kind", "start", "end", *_KEYS[kind]}
        for key in e:
            if key not in allowed:
                raise ConfigError(f"unknown key {where}.{key!r} for kind {kind!r}; allowed: {sorted(allowed)}")
        for key in _REQUIRED.get(kind, ()):
            if key not in e:
                raise ConfigError(f"{where} ({kind}) needs {key!r}")
        r: dict[str, Any] = {"kind": kind}
        for key in ("start", "end", *_KEYS[kind]):
            if key not in e:
                continue
            v = e[key]
            want = _KEYS[kind].get(key, float)
            if want is float:
                if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                    raise ConfigError(f"{where}.{key} must be a finite number, got {v!r}")
                v = float(v)
            elif want is int:
                if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < n_agents:
                    raise ConfigError(f"{where}.{key} must be an agent index in [0, {n_agents}), got {v!r}")
            r[key] = v
        r.setdefault("start", 0.0)
        # without an end, to the end of the run (empty if it starts later: see warnings_for)
        r.setdefault("end", max(duration, r["start"]))
        if r["start"] < 0 or r["end"] < r["start"] or (r["end"] == r["start"] < duration):
            raise ConfigError(f"{where} needs 0 <= start < end, got start={r['start']!r}, end={r['end']!r}")
        for key in ("fraction", "p_gb", "p_bg", "loss_bad", "loss_good"):
            if key in r and not 0.0 <= r[key] <= 1.0:
                raise ConfigError(f"{where}.{key} must be a probability in [0, 1], got {r[key]!r}")
        if "link" in r:
            lk = r["link"]
            if not (len(lk) == 2 and all(isinstance(a, int) and not isinstance(a, bool) and 0 <= a < n_agents for a in lk) and lk[0] != lk[1]):
                raise ConfigError(f"{where}.link must be two distinct agent indices, got {lk!r}")
        if kind == "blackout" and ("link" in r) == ("agent" in r):
            raise ConfigError(f"{where} (blackout) needs exactly one of 'link' or 'agent'")
        if kind == "partition":
            g = r["groups"]
            flat = [a for grp in g if isinstance(grp, list) for a in grp]
            if (len(g) < 2 or not all(isinstance(grp, list) for grp in g)
                    or not all(isinstance(a, int) and 0 <= a < n_agents for a in flat)
                    or len(set(flat)) != len(flat)):
                raise ConfigError(f"{where}.groups must be two or more disjoint lists of agent indices, got {g!r}")
        if kind == "crash" and "restart" in r and not r["start"] < r["restart"]:
            raise ConfigError(f"{where}.restart must come after start, got {r['restart']!r}")
        if kind == "spoof" and "as_agent" not in r and "position" not in r:
            raise ConfigError(f"{where} (spoof) needs 'as_agent' and/or 'position'")
        if "position" in r and not (len(r["position"]) == 2 and all(isinstance(c, int | float) for c in r["position"])):
            raise ConfigError(f"{where}.position must be [x, y] in m, got {r['position']!r}")
        if kind == "reorder":
            r.setdefault("extra_ms", 20.0)
            if r["extra_ms"] <= 0:
                raise ConfigError(f"{where}.extra_ms must be > 0, got {r['extra_ms']!r}")
        if kind == "burst_loss":
            r.setdefault("p_bg", 0.1)
            r.setdefault("loss_bad", 1.0)
            r.setdefault("loss_good", 0.0)
            r.setdefault("p_gb", 0.05)
        out.append(r)
    return out


def warnings_for(entries: list[dict[str, Any]], duration: float) -> list[str]:
    """What a validated ``[[faults]]`` list allows but probably does not mean (the run
    goes on): a fault that starts at or after the run's end, an agent spoofing itself."""
    out = []
    for k, f in enumerate(entries):
        if f["start"] >= duration:
            out.append(f"faults[{k}] ({f['kind']}) starts at {f['start']!r} s, at or after the end of the run "
                       f"(sim.duration = {duration!r} s): it never acts")
        if f["kind"] == "spoof" and f.get("as_agent") == f["agent"]:
            out.append(f"faults[{k}] (spoof): agent {f['agent']} spoofs itself (as_agent = agent = "
                       f"{f['agent']}): its id is not changed")
    return out


@dataclass
class FaultLog:
    """What each fault did (summary["faults"])."""

    entries: list[dict[str, Any]]
    counts: list[dict[str, int]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.counts = [{} for _ in self.entries]

    def add(self, k: int, what: str, n: int = 1) -> None:
        if n:
            self.counts[k][what] = self.counts[k].get(what, 0) + int(n)

    def event(self, t: float, k: int, what: str, agent: int | None = None) -> None:
        self.events.append({"t": t, "fault": k, "kind": self.entries[k]["kind"], "event": what,
                            **({"agent": agent} if agent is not None else {})})

    def as_list(self) -> list[dict[str, Any]]:
        return [{**e, "effects": c} for e, c in zip(self.entries, self.counts, strict=True)]


def active(e: dict[str, Any], t: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
    return np.asarray((t >= e["start"]) & (t < e["end"]))
