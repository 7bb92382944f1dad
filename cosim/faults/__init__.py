"""Fault injection, declared in the configuration as a ``[[faults]]`` list: one typed,
frozen dataclass per kind, each with its keys, its validation and its effect. One package
with their declaration (here), their effect on the medium (:mod:`cosim.faults.medium`) and
their log (:class:`FaultLog`), below the configuration and the kernel that use them.

Every entry has a ``kind``, its targets and a time window ``start`` to ``end`` (s;
``end`` defaults to the end of the run). Kinds (:data:`KINDS`):

* :class:`Blackout`: no packet on a ``link = [a, b]`` (both ways) or to and from an ``agent``;
* :class:`Partition`: ``groups = [[...], [...]]`` cannot hear each other (heals at ``end``);
* :class:`BurstLoss`: Gilbert-Elliott losses on a ``link`` (``p_gb``, ``p_bg``, ``loss_bad``);
* :class:`Corrupt`: a ``fraction`` of packets (from ``agent``, or all) has one bit flipped in
  flight, in one of the beacon's fields; receivers reject what their checks catch
  (:mod:`cosim.net.medium`) and use what they cannot tell from a true beacon;
* :class:`Duplicate`: a ``fraction`` of delivered packets arrives twice (one tick apart);
* :class:`Reorder`: a ``fraction`` of delivered packets is held back ``extra_ms``;
* :class:`Crash`: ``agent`` stops at ``start``; with ``restart`` (s) it comes back there as a
  new life: its state is lost, its sequence numbers restart in its new life;
* :class:`ClockOffset`: ``agent`` stamps its beacons ``offset_ms`` off;
* :class:`Spoof`: ``agent`` sends ``as_agent``'s id, and/or reports ``position = [x, y]``.

The resolved configuration keeps the list as tables (:func:`validate`, written back into
``config.toml``); the parts take them as objects (:func:`of`). Faults on the medium act
on the pairs the radio delivered (:meth:`MediumFault.act`, run by
:class:`cosim.faults.medium.MediumFaults`); faults on an agent act on its outgoing beacons
(:meth:`AgentFault.on_beacon`); the kernel runs :class:`Crash`; the radio runs
:class:`Blackout` itself (:class:`radios.Blackout`). Every decision (which packet is
corrupted, duplicated, ...) is a counter-based draw keyed like every other per-packet
draw, so it is reproducible.
"""

from __future__ import annotations

import dataclasses
import math
import struct
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np
import numpy.typing as npt

from cosim.errors import ConfigError
from cosim.model.beacon import Col
from radios import GilbertElliott, rng
from radios.loss import BurstChain

Mask = npt.NDArray[np.bool_]
Ints = npt.NDArray[np.int64]


class Pairs(Protocol):
    """What a medium fault acts on: the pairs a tick delivers (receiver, visible tick, the
    row as received), and what it may do to them (:class:`cosim.faults.medium.Pairs`)."""

    rec: Ints
    ticks: Ints
    prow: npt.NDArray[np.float64]
    medium: Any  #: the medium (its ``defence``)
    log: FaultLog
    seed: int
    dt: float

    def drop(self, f: Fault, hit: Mask) -> None: ...

    def reject(self, f: Fault, sel: Ints, reason: str, what: str) -> None: ...

    def duplicate(self, f: Fault, sel: Mask) -> None: ...

_STREAM = 1000  #: fault k draws from streams 1000 + 8 k + j
_AGENT = "agent"  #: the type tag of a key holding an agent index


@dataclass(frozen=True)
class Fault:
    """One ``[[faults]]`` entry: the ``index``-th, acting in ``[start, end)`` (s)."""

    kind: ClassVar[str]
    #: the keys of this kind (beyond kind, start, end) and their types (float, _AGENT, list)
    keys: ClassVar[dict[str, Any]] = {}
    required: ClassVar[tuple[str, ...]] = ()
    #: keys filled in when not given
    defaults: ClassVar[dict[str, Any]] = {}

    index: int
    start: float
    end: float

    @classmethod
    def from_table(cls, k: int, e: Mapping[str, Any]) -> Fault:
        """The fault of a validated table (see :func:`validate`)."""
        names = {f.name for f in dataclasses.fields(cls)}
        kw = {key: _frozen(v) for key, v in e.items() if key in names}
        return cls(index=k, **kw)

    def as_table(self) -> dict[str, Any]:
        """The table this fault was made from (the keys given, the defaults filled in)."""
        out: dict[str, Any] = {"kind": self.kind, "start": self.start, "end": self.end}
        for key in self.keys:
            v = getattr(self, key)
            if v is not None:
                out[key] = _thawed(v)
        return out

    def check(self, where: str, n_agents: int) -> None:
        """Raise :class:`ConfigError` if the kind's own rules fail (the common ones are done)."""

    def warnings(self, where: str, duration: float) -> list[str]:
        """What this fault allows but probably does not mean (the run goes on)."""
        if self.start >= duration:
            return [f"{where} ({self.kind}) starts at {self.start!r} s, at or after the end of the run "
                    f"(sim.duration = {duration!r} s): it never acts"]
        return []

    def active(self, t: Any) -> Any:
        """Whether send time ``t`` (s, a number or an array) lies in ``[start, end)``."""
        return (t >= self.start) & (t < self.end)


class MediumFault(Fault, ABC):
    """A fault on the medium: it acts on the pairs the radio delivered."""

    def state(self, seed: int, n_agents: int) -> Any:
        """What the fault keeps over a run (None: nothing)."""
        return None

    @abstractmethod
    def act(self, p: Pairs, on: Mask, state: Any) -> None:
        """Act on the pairs ``p`` selected by ``on`` (in its window, still kept)."""

    def draws(self, p: Pairs, j: int, sel: slice | npt.NDArray[np.int64] = slice(None)) -> npt.NDArray[np.float64]:
        """This fault's ``j``-th uniform draw for the pairs ``p[sel]``, keyed by (seed, sender,
        receiver, seq)."""
        snd, seq = p.prow[sel, Col.SENDER], p.prow[sel, Col.SEQ]
        return rng.uniform(p.seed, snd.astype(np.int64), p.rec[sel], seq.astype(np.int64),
                           _STREAM + 8 * self.index + j)


class AgentFault(Fault, ABC):
    """A fault on one agent's outgoing beacons."""

    agent: int

    @abstractmethod
    def on_beacon(self, row: list[float]) -> str:
        """Change the beacon ``row`` (:class:`cosim.model.beacon.Col`) in place; returns what
        it did, as counted in the fault's effects."""


def _frozen(v: Any) -> Any:
    return tuple(_frozen(x) for x in v) if isinstance(v, list) else v


def _thawed(v: Any) -> Any:
    return [_thawed(x) for x in v] if isinstance(v, tuple) else v


def _link(where: str, lk: Any, n_agents: int) -> None:
    if not (len(lk) == 2 and all(isinstance(a, int) and not isinstance(a, bool) and 0 <= a < n_agents for a in lk)
            and lk[0] != lk[1]):
        raise ConfigError(f"{where}.link must be two distinct agent indices, got {_thawed(lk)!r}")


@dataclass(frozen=True)
class Blackout(Fault):
    kind: ClassVar[str] = "blackout"
    keys: ClassVar[dict[str, Any]] = {"link": list, "agent": _AGENT}
    link: tuple[int, int] | None = None
    agent: int | None = None

    def check(self, where: str, n_agents: int) -> None:
        if self.link is not None:
            _link(where, self.link, n_agents)
        if (self.link is None) == (self.agent is None):
            raise ConfigError(f"{where} (blackout) needs exactly one of 'link' or 'agent'")


@dataclass(frozen=True)
class Partition(MediumFault):
    kind: ClassVar[str] = "partition"
    keys: ClassVar[dict[str, Any]] = {"groups": list}
    required: ClassVar[tuple[str, ...]] = ("groups",)
    groups: tuple[tuple[int, ...], ...] = ()

    def check(self, where: str, n_agents: int) -> None:
        g = self.groups
        flat = [a for grp in g if isinstance(grp, tuple) for a in grp]
        if (len(g) < 2 or not all(isinstance(grp, tuple) for grp in g)
                or not all(isinstance(a, int) and 0 <= a < n_agents for a in flat) or len(set(flat)) != len(flat)):
            raise ConfigError(f"{where}.groups must be two or more disjoint lists of agent indices, "
                              f"got {_thawed(g)!r}")

    def state(self, seed: int, n_agents: int) -> npt.NDArray[np.int64]:
        """Each agent's group (-1: in none)."""
        g = np.full(n_agents, -1, dtype=np.int64)
        for gi, members in enumerate(self.groups):
            g[list(members)] = gi
        return g

    def act(self, p: Pairs, on: Mask, state: Any) -> None:
        snd = p.prow[:, Col.SENDER].astype(np.int64)
        p.drop(self, on & (state[snd] != state[p.rec]) & (state[p.rec] >= 0) & (state[snd] >= 0))


@dataclass(frozen=True)
class BurstLoss(MediumFault):
    kind: ClassVar[str] = "burst_loss"
    keys: ClassVar[dict[str, Any]] = {"link": list, "p_gb": float, "p_bg": float, "loss_bad": float,
                                      "loss_good": float}
    required: ClassVar[tuple[str, ...]] = ("link",)
    defaults: ClassVar[dict[str, Any]] = {"p_bg": 0.1, "loss_bad": 1.0, "loss_good": 0.0, "p_gb": 0.05}
    link: tuple[int, int] = (0, 0)
    p_gb: float = 0.05
    p_bg: float = 0.1
    loss_bad: float = 1.0
    loss_good: float = 0.0

    def check(self, where: str, n_agents: int) -> None:
        _link(where, self.link, n_agents)

    def state(self, seed: int, n_agents: int) -> BurstChain:
        ge = GilbertElliott(self.p_gb, self.p_bg, self.loss_good, self.loss_bad)
        return BurstChain(n_agents, seed ^ (0x5EED << 20) ^ self.index, ge)

    def act(self, p: Pairs, on: Mask, state: Any) -> None:
        a, c = self.link
        snd = p.prow[:, Col.SENDER]
        hit = np.zeros(p.rec.size, dtype=bool)
        on_link = on & (((snd == a) & (p.rec == c)) | ((snd == c) & (p.rec == a)))
        for q in np.flatnonzero(on_link).tolist():
            hit[q] = bool(state.lost(int(snd[q]), p.rec[q:q + 1], int(p.prow[q, Col.SEQ]))[0])
        p.drop(self, hit)


@dataclass(frozen=True)
class _Fraction(MediumFault):
    """A fault that takes a ``fraction`` of the packets (from ``agent``, or all)."""

    keys: ClassVar[dict[str, Any]] = {"fraction": float, "agent": _AGENT}
    required: ClassVar[tuple[str, ...]] = ("fraction",)
    fraction: float = 0.0
    agent: int | None = None

    def chosen(self, p: Pairs, on: Mask) -> Mask:
        """The pairs this fault takes: from its agent (if it has one), with probability ``fraction``."""
        if self.agent is not None:
            on = on & (p.prow[:, Col.SENDER] == self.agent)
        return on & (self.draws(p, 0) < self.fraction)


@dataclass(frozen=True)
class Corrupt(_Fraction):
    kind: ClassVar[str] = "corrupt"

    def act(self, p: Pairs, on: Mask, state: Any) -> None:
        sel = np.flatnonzero(self.chosen(p, on))
        if not sel.size:
            return
        if p.medium.defence.checksum:  # the frame check sequence fails
            p.reject(self, sel, "checksum", "corrupted")
            return
        f = np.floor(self.draws(p, 1, sel) * 8).astype(int)
        bit = np.floor(self.draws(p, 2, sel) * 64).astype(int)
        for q, fq, bq in zip(sel.tolist(), f.tolist(), bit.tolist(), strict=True):
            p.prow[q, fq] = flip(p.prow[q, fq], fq, bq)
        p.log.add(self.index, "corrupted", sel.size)


@dataclass(frozen=True)
class Duplicate(_Fraction):
    kind: ClassVar[str] = "duplicate"

    def act(self, p: Pairs, on: Mask, state: Any) -> None:
        sel = self.chosen(p, on)
        if sel.any():
            p.duplicate(self, sel)


@dataclass(frozen=True)
class Reorder(_Fraction):
    kind: ClassVar[str] = "reorder"
    keys: ClassVar[dict[str, Any]] = {"fraction": float, "agent": _AGENT, "extra_ms": float}
    defaults: ClassVar[dict[str, Any]] = {"extra_ms": 20.0}
    extra_ms: float = 20.0

    def check(self, where: str, n_agents: int) -> None:
        if self.extra_ms <= 0:
            raise ConfigError(f"{where}.extra_ms must be > 0, got {self.extra_ms!r}")

    def act(self, p: Pairs, on: Mask, state: Any) -> None:
        sel = self.chosen(p, on)
        p.ticks = p.ticks.copy()
        p.ticks[sel] += round(self.extra_ms * 1e-3 / p.dt)
        p.log.add(self.index, "held back", int(sel.sum()))


@dataclass(frozen=True)
class Crash(Fault):
    kind: ClassVar[str] = "crash"
    keys: ClassVar[dict[str, Any]] = {"agent": _AGENT, "restart": float}
    required: ClassVar[tuple[str, ...]] = ("agent",)
    agent: int = 0
    restart: float | None = None

    def check(self, where: str, n_agents: int) -> None:
        if self.restart is not None and not self.start < self.restart:
            raise ConfigError(f"{where}.restart must come after start, got {self.restart!r}")


@dataclass(frozen=True)
class ClockOffset(AgentFault):
    kind: ClassVar[str] = "clock_offset"
    keys: ClassVar[dict[str, Any]] = {"agent": _AGENT, "offset_ms": float}
    required: ClassVar[tuple[str, ...]] = ("agent", "offset_ms")
    agent: int = 0
    offset_ms: float = 0.0

    def on_beacon(self, row: list[float]) -> str:
        row[Col.T_SEND] += self.offset_ms * 1e-3
        return "offset beacons"


@dataclass(frozen=True)
class Spoof(AgentFault):
    kind: ClassVar[str] = "spoof"
    keys: ClassVar[dict[str, Any]] = {"agent": _AGENT, "as_agent": _AGENT, "position": list}
    required: ClassVar[tuple[str, ...]] = ("agent",)
    agent: int = 0
    as_agent: int | None = None
    position: tuple[float, float] | None = None

    def check(self, where: str, n_agents: int) -> None:
        if self.as_agent is None and self.position is None:
            raise ConfigError(f"{where} (spoof) needs 'as_agent' and/or 'position'")
        if self.position is not None and not (len(self.position) == 2 and all(
                isinstance(c, int | float) for c in self.position)):
            raise ConfigError(f"{where}.position must be [x, y] in m, got {_thawed(self.position)!r}")

    def warnings(self, where: str, duration: float) -> list[str]:
        out = super().warnings(where, duration)
        if self.as_agent == self.agent:
            out.append(f"{where} (spoof): agent {self.agent} spoofs itself (as_agent = agent = "
                       f"{self.agent}): its id is not changed")
        return out

    def on_beacon(self, row: list[float]) -> str:
        if self.as_agent is not None:
            row[Col.SENDER] = self.as_agent
        if self.position is not None:
            row[Col.X], row[Col.Y] = float(self.position[0]), float(self.position[1])
        return "spoofed beacons"


#: kind -> its class
KINDS: dict[str, type[Fault]] = {c.kind: c for c in (Blackout, Partition, BurstLoss, Corrupt, Duplicate, Reorder,
                                                    Crash, ClockOffset, Spoof)}
_PROBABILITIES = ("fraction", "p_gb", "p_bg", "loss_bad", "loss_good")


def _value(where: str, key: str, v: Any, want: Any, n_agents: int) -> Any:
    if want is float:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ConfigError(f"{where}.{key} must be a finite number, got {v!r}")
        v = float(v)
        if key in _PROBABILITIES and not 0.0 <= v <= 1.0:
            raise ConfigError(f"{where}.{key} must be a probability in [0, 1], got {v!r}")
    elif want is _AGENT:
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < n_agents:
            raise ConfigError(f"{where}.{key} must be an agent index in [0, {n_agents}), got {v!r}")
    return v


def _table(k: int, e: Any, n_agents: int, duration: float) -> dict[str, Any]:
    """One entry checked and resolved (floats, ``start``, ``end`` and the defaults filled in)."""
    where = f"faults[{k}]"
    if not isinstance(e, dict):
        raise ConfigError(f"{where} must be a table, got {e!r}")
    cls = KINDS.get(e.get("kind"))  # type: ignore[arg-type]
    if cls is None:
        raise ConfigError(f"{where}.kind must be one of {list(KINDS)}, got {e.get('kind')!r}")
    allowed = {"kind", "start", "end", *cls.keys}
    for key in e:
        if key not in allowed:
            raise ConfigError(f"unknown key {where}.{key!r} for kind {cls.kind!r}; allowed: {sorted(allowed)}")
    for key in cls.required:
        if key not in e:
            raise ConfigError(f"{where} ({cls.kind}) needs {key!r}")
    r: dict[str, Any] = {"kind": cls.kind}
    for key in ("start", "end", *cls.keys):
        if key in e:
            r[key] = _value(where, key, e[key], cls.keys.get(key, float), n_agents)
    r.setdefault("start", 0.0)
    # without an end, to the end of the run (empty if it starts later: see warnings_for)
    r.setdefault("end", max(duration, r["start"]))
    if r["start"] < 0 or r["end"] < r["start"] or (r["end"] == r["start"] < duration):
        raise ConfigError(f"{where} needs 0 <= start < end, got start={r['start']!r}, end={r['end']!r}")
    for key, v in cls.defaults.items():
        r.setdefault(key, v)
    cls.from_table(k, r).check(where, n_agents)
    return r


def validate(entries: Any, n_agents: int, duration: float) -> list[dict[str, Any]]:
    """Check a ``[[faults]]`` list; returns it resolved (floats, ``end`` and defaults filled in)."""
    if not isinstance(entries, list):
        raise ConfigError(f"faults must be a list of tables ([[faults]]), got {entries!r}")
    return [_table(k, e, n_agents, duration) for k, e in enumerate(entries)]


def of(cfg: Mapping[str, Any]) -> tuple[Fault, ...]:
    """The faults of a resolved configuration, as objects, in their order."""
    return tuple(KINDS[e["kind"]].from_table(k, e) for k, e in enumerate(cfg.get("faults", [])))


def warnings_for(faults: Sequence[Fault], duration: float) -> list[str]:
    """What the faults allow but probably do not mean (the run goes on)."""
    return [w for f in faults for w in f.warnings(f"faults[{f.index}]", duration)]


def flip(value: float, col: int, bit: int) -> float:
    """``value`` with one bit flipped: in the IEEE double of a float column, in the low
    32 bits of an integer one (sender, seq, tick)."""
    if col <= Col.TICK:
        v = int(value)
        return float((v & ~0xFFFFFFFF) | ((v & 0xFFFFFFFF) ^ (1 << (bit % 32))))
    (u,) = struct.unpack("<Q", struct.pack("<d", value))
    (out,) = struct.unpack("<d", struct.pack("<Q", u ^ (1 << bit)))
    return float(out)


@dataclass
class FaultLog:
    """What each fault did (``summary["faults"]``): its effects, counted, and its events."""

    faults: Sequence[Fault]
    counts: list[dict[str, int]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.counts = [{} for _ in self.faults]

    def add(self, k: int, what: str, n: int = 1) -> None:
        if n:
            self.counts[k][what] = self.counts[k].get(what, 0) + int(n)

    def event(self, t: float, k: int, what: str, agent: int | None = None) -> None:
        self.events.append({"t": t, "fault": k, "kind": self.faults[k].kind, "event": what,
                            **({"agent": agent} if agent is not None else {})})

    def as_list(self) -> list[dict[str, Any]]:
        return [{**f.as_table(), "effects": c} for f, c in zip(self.faults, self.counts, strict=True)]
