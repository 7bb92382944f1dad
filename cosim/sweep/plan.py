"""A sweep's plan: every grid point times every seed, each run validated and named by its point, seed and configuration hash; the state of each planned run's folder, and whether a folder holds this sweep."""

from __future__ import annotations

import copy
import hashlib
import json
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim import config
from cosim.config import ConfigError
from cosim.outputs.io import check_digest
from cosim.sweep.grid import Axis, Cfg, format_value

#: the files a complete run's digest.json must cover
RUN_FILES = ("config.toml", "summary.json", "timeseries.npz", "extra.json")


@dataclass(frozen=True)
class SweepRun:
    """One run of a sweep: its grid point, seed, resolved configuration and folder name."""

    name: str
    point: tuple[tuple[str, Any], ...]
    seed: int
    cfg: Cfg = field(repr=False, compare=False)


@dataclass
class SweepPlan:
    """Every run of a sweep, in the order they are submitted (seed by seed)."""

    out: Path
    axes: list[Axis]
    seeds: list[int]
    runs: list[SweepRun]

    def run_dir(self, spec: SweepRun) -> Path:
        return self.out / "runs" / spec.name

    def points(self) -> list[tuple[tuple[str, Any], ...]]:
        """The grid points in grid order (the last axis varying fastest)."""
        return _points(self.axes)


def linked(root: Path, d: Path) -> Path | None:
    """The first of ``d`` and its parents below ``root`` (``d`` is ``root/...``) that is a
    symbolic link, or None: a sweep never reads or writes a run through one, which could
    lead out of its folder."""
    p = d
    while p != root and p != p.parent:
        if p.is_symlink():
            return p
        p = p.parent
    return None


def first_link(root: Path) -> Path | None:
    """The first symbolic link found under folder ``root`` (not following any), or None."""
    for top, dirs, files in os.walk(root):
        for name in sorted([*dirs, *files]):
            if os.path.islink(os.path.join(top, name)):
                return Path(top) / name
    return None


def _points(axes: Sequence[Axis]) -> list[tuple[tuple[str, Any], ...]]:
    pts: list[tuple[tuple[str, Any], ...]] = [()]
    for a in axes:
        pts = [(*p, (a.key, v)) for p in pts for v in a.values]
    return pts


_UNSAFE = re.compile(r"[^A-Za-z0-9._=+-]+")


def safe_name(text: str) -> str:
    """``text`` with every run of characters unsafe in a file name replaced by ``_``."""
    return _UNSAFE.sub("_", text)


def run_name(point: Sequence[tuple[str, Any]], seed: int, cfg: Cfg) -> str:
    """A folder name: the readable point, the seed and 10 hex digits of the
    SHA-256 of the resolved configuration (so a changed configuration is a new run)."""
    digest = hashlib.sha256(config.dumps(cfg).encode()).hexdigest()[:10]
    readable = "__".join(f"{k}={format_value(v)}" for k, v in point) or "base"
    readable = safe_name(readable)[:150]
    return f"{readable}__seed={seed}__{digest}"


def make_plan(
    file_table: Mapping[str, Any] | None,
    axes: Sequence[Axis],
    n_seeds: int,
    out: str | Path,
    sets: Sequence[str] = (),
    seed: int | None = None,
) -> SweepPlan:
    """Resolve and validate every run of the sweep; raise :class:`ConfigError`
    naming the grid point and the key at the first bad one. ``seed`` (default:
    the configuration's ``run.seed``) is the first of ``n_seeds`` consecutive seeds."""
    from cosim.config import build

    if n_seeds < 1:
        raise ConfigError(f"--seeds must be >= 1, got {n_seeds}")
    base_table = {k: copy.deepcopy(v) for k, v in (file_table or {}).items() if k != "sweep"}
    set_keys = {".".join(config.parse_set(s)[:2]) for s in sets}
    for a in axes:
        if a.key in set_keys:
            raise ConfigError(f"{a.key} is both a grid axis and a --set override")
    try:
        base = config.resolve(base_table, sets, seed)
        build.validate(base)
    except ConfigError as e:
        raise ConfigError(f"base configuration: {e}") from None
    first = config.spec(base).seed
    if first + n_seeds > config.SEED_LIMIT:
        raise ConfigError(f"--seeds {n_seeds} from run.seed = {first} go beyond the largest seed, 2**63 - 1")
    seeds = list(range(first, first + n_seeds))
    tables: list[tuple[tuple[tuple[str, Any], ...], dict[str, Any]]] = []
    for point in _points(axes):
        table = copy.deepcopy(base_table)
        for key, value in point:
            *path, k = key.split(".")
            body = table
            for part in path:
                body = body.setdefault(part, {})
                if not isinstance(body, dict):
                    raise ConfigError(f"grid axis {key}: {part} is not a table in the configuration")
            body[k] = copy.deepcopy(value)
        tables.append((point, table))
    by_point: dict[tuple[tuple[str, Any], ...], list[SweepRun]] = {}
    for point, table in tables:
        label = ", ".join(f"{k}={format_value(v)}" for k, v in point) or "base"
        for s in seeds:  # resolved per seed: a scenario's positions may depend on it
            try:
                cfg = config.resolve(table, sets, s)
                build.validate(cfg)
            except ConfigError as e:
                raise ConfigError(f"grid point {label}: {e}") from None
            by_point.setdefault(point, []).append(SweepRun(run_name(point, s, cfg), point, s, cfg))
    runs = [by_point[p][i] for i in range(len(seeds)) for p, _ in tables]
    return SweepPlan(Path(out), list(axes), seeds, runs)


def plan_json(plan: SweepPlan, metrics: Sequence[str], config_path: str | None, sets: Sequence[str]) -> dict[str, Any]:
    """What ``DIR/sweep.json`` records about a sweep: its runs' folder names (which
    :func:`check_folder` compares), the rest informative (report needs only the CSV)."""
    return {
        "config": config_path,
        "sets": list(sets),
        "axes": [{"key": a.key, "values": [format_value(v) for v in a.values]} for a in plan.axes],
        "seeds": plan.seeds,
        "runs": len(plan.runs),
        "run_names": [s.name for s in plan.runs],
        "metrics": list(metrics),
    }


def read_summary(d: Path) -> dict[str, Any] | None:
    """The run folder's summary, or None when missing or unreadable."""
    try:
        s = json.loads((d / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    return s if isinstance(s, dict) else None


def run_state(d: Path) -> tuple[str, str]:
    """``("complete", "")`` when ``d/summary.json`` says ``complete: true`` and every
    file matches ``d/digest.json``; ``("mismatch", why)`` when it says so but the
    files do not match; else ``("todo", "")``."""
    s = read_summary(d)
    if not (s and s.get("complete") is True):
        return "todo", ""
    why = check_digest(d, RUN_FILES)
    return ("complete", "") if why is None else ("mismatch", why)


def is_complete(d: Path) -> bool:
    """True when the run in ``d`` is complete and its files match their digests (:func:`run_state`)."""
    return run_state(d)[0] == "complete"
