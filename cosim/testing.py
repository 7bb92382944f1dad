"""Determinism checks users can run on their own scenarios (like PettingZoo's ``seed_test``).

>>> from cosim import config, testing
>>> cfg = config.resolve({}, ["sim.duration=0.5"])
>>> testing.seed_test(cfg).ok
True

A run is reproducible when the same seed and configuration give identical
summary figures (wall-clock figures aside) and identical time series, bit for
bit; a different seed must change a run whose outcome depends on randomness
(J from packets, or any loss). :func:`compare` is the comparison itself, usable
across transports and process layouts.

Across machines and library versions the promise is :class:`Fingerprint`'s: every
time series and every figure the project computes, exactly; the figures that library
numerics compute (:data:`cosim.sim.metrics.LIBRARY_FIGURES`: eigenvalues, hulls,
a root finder) within :data:`LIBRARY_RTOL`.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cosim.sim.kernel import Result, Simulation
from cosim.sim.metrics import LIBRARY_FIGURES

#: summary keys that measure the machine, not the model
WALL_KEYS = frozenset({"wall_time_s", "rtf", "compile_s", "transport", "deploy", "realtime"})
#: summary keys that describe the configuration that ran, not its results (a
#: :class:`Fingerprint` keeps results; the words of a rule may change, what it chose is in them)
CONFIG_KEYS = frozenset({"tuning"})
#: relative tolerance of the figures of :data:`~cosim.sim.metrics.LIBRARY_FIGURES`
#: in a :class:`Fingerprint`: some 10^6 times the drift seen between BLAS kernels (1e-15)
LIBRARY_RTOL = 1e-9


@dataclass
class Comparison:
    """Differences between two runs (empty lists: identical)."""

    summary: list[str] = field(default_factory=list)
    timeseries: list[str] = field(default_factory=list)

    @property
    def identical(self) -> bool:
        return not self.summary and not self.timeseries

    def __str__(self) -> str:
        if self.identical:
            return "identical"
        return "; ".join([f"summary.{k}" for k in self.summary] + [f"timeseries.{k}" for k in self.timeseries])


def compare(a: Result, b: Result, ignore: frozenset[str] = WALL_KEYS | CONFIG_KEYS) -> Comparison:
    """Compare summaries (keys in ``ignore`` aside: by default the machine's and the
    description of the configuration) and time series, exactly."""
    c = Comparison()
    keys = (set(a.summary) | set(b.summary)) - ignore
    for k in sorted(keys):
        if a.summary.get(k) != b.summary.get(k):
            c.summary.append(k)
    for k in sorted(set(a.timeseries) | set(b.timeseries)):
        x, y = a.timeseries.get(k), b.timeseries.get(k)
        if x is None or y is None or x.shape != y.shape or not np.array_equal(x, y, equal_nan=True):
            c.timeseries.append(k)
    return c


def _array_digest(a: np.ndarray[Any, Any]) -> str:
    """SHA-256 of an array's dtype, shape and bytes."""
    a = np.ascontiguousarray(a)
    h = hashlib.sha256(f"{a.dtype.str}:{a.shape}".encode())
    h.update(a.tobytes())
    return h.hexdigest()


def _flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested summary as ``{"a.b.c": value}`` (lists stay values)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        out.update(_flat(v, key + ".") if isinstance(v, dict) else {key: v})
    return out


def _same_library_figure(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and not isinstance(a, bool) and not isinstance(b, bool):
        return math.isclose(a, b, rel_tol=LIBRARY_RTOL, abs_tol=0.0)
    return bool(a == b)


@dataclass(frozen=True)
class Fingerprint:
    """What a run's results promise across machines and library versions.

    ``summary``: every summary figure but those measuring the machine (:data:`WALL_KEYS`)
    and those of library numerics, kept exactly (JSON numbers round-trip a float's every
    bit); ``timeseries``: a SHA-256 per array (dtype, shape, bytes); ``library``: the
    figures of :data:`~cosim.sim.metrics.LIBRARY_FIGURES`, equal within
    :data:`LIBRARY_RTOL` (relative; a zero, such as lambda2 of a disconnected graph,
    must stay exactly zero).
    """

    summary: dict[str, Any]
    timeseries: dict[str, str]
    library: dict[str, Any]

    @classmethod
    def of(cls, res: Result) -> Fingerprint:
        top = {k: v for k, v in res.summary.items() if k not in WALL_KEYS | CONFIG_KEYS}
        exact = {k: v for k, v in top.items() if k not in LIBRARY_FIGURES}
        # through JSON, as summary.json holds it (tuples become lists, numpy scalars numbers)
        exact = json.loads(json.dumps(exact, allow_nan=False))
        return cls(exact, {k: _array_digest(v) for k, v in sorted(res.timeseries.items())},
                   {k: v for k, v in sorted(top.items()) if k in LIBRARY_FIGURES})

    def to_json(self) -> dict[str, Any]:
        return {"summary": self.summary, "timeseries": self.timeseries, "library": self.library}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Fingerprint:
        return cls(dict(d["summary"]), dict(d["timeseries"]), dict(d["library"]))

    def differences(self, want: Fingerprint) -> list[str]:
        """One line per output that breaks the contract against ``want`` (none: kept)."""
        out: list[str] = []
        got_s, want_s = _flat(self.summary), _flat(want.summary)
        for k in sorted(got_s.keys() | want_s.keys()):
            if json.dumps(got_s.get(k, "<absent>")) != json.dumps(want_s.get(k, "<absent>")):
                out.append(f"summary {k}: {want_s.get(k, '<absent>')!r} -> {got_s.get(k, '<absent>')!r} (exact)")
        for k in sorted(self.timeseries.keys() | want.timeseries.keys()):
            if self.timeseries.get(k) != want.timeseries.get(k):
                out.append(f"timeseries {k}: changed (exact)")
        for k in sorted(self.library.keys() | want.library.keys()):
            a, b = self.library.get(k, "<absent>"), want.library.get(k, "<absent>")
            if not _same_library_figure(a, b):
                out.append(f"summary {k}: {b!r} -> {a!r} (library figure, rtol {LIBRARY_RTOL:g}: "
                           f"{LIBRARY_FIGURES.get(k, '?')})")
        return out


@dataclass
class SeedTest:
    same_seed: Comparison
    other_seed: Comparison | None  #: None when the run uses no randomness

    @property
    def ok(self) -> bool:
        return self.same_seed.identical and (self.other_seed is None or not self.other_seed.identical)


def uses_randomness(cfg: dict[str, dict[str, Any]]) -> bool:
    r = cfg["radio"]
    return (cfg["esc"]["j_source"] == "packets" or r["outage"] != "none" or r["extra_loss"] > 0
            or r["burst_p_gb"] > 0 or r["jitter_ms"] > 0 or r["mac"]["kind"] == "csma"
            or r["shadowing"]["sigma_db"] > 0)


def run(cfg: dict[str, dict[str, Any]]) -> Result:
    """The in-process run of the resolved ``cfg`` (a copy), its simulation (and transport) closed after."""
    sim = Simulation(copy.deepcopy(cfg))
    try:
        return sim.run()
    finally:
        sim.close()


def run_sets(sets: list[str], table: dict[str, Any] | None = None) -> Result:
    """:func:`run` of ``table`` (a configuration file's table; None: the paper's scenario)
    with the ``--set`` values ``sets``."""
    from cosim import config

    return run(config.resolve(table or {}, sets))


def seed_test(cfg: dict[str, dict[str, Any]]) -> SeedTest:
    """Run ``cfg`` twice with its seed and once with the next seed."""
    a, b = run(cfg), run(cfg)
    other = None
    if uses_randomness(cfg):
        c2 = copy.deepcopy(cfg)
        c2["run"]["seed"] = int(cfg["run"]["seed"]) + 1
        other = compare(a, run(c2))
    return SeedTest(compare(a, b), other)
