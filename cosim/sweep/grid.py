"""A sweep's grid: axes (configuration keys, presets included) and their values, from ``--grid`` flags and the file's ``[sweep]`` table."""

from __future__ import annotations

import json
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from cosim.config import ConfigError

Cfg = dict[str, dict[str, Any]]


SWEEP_KEYS = ("grid", "seeds", "metrics", "jobs", "figures", "out")  #: keys of a [sweep] table


@dataclass(frozen=True)
class Axis:
    """One grid axis: a configuration key ``section.key`` and its values (in order)."""

    key: str
    values: tuple[Any, ...]


def _parse_value(text: str) -> Any:
    """A value as ``--set`` reads it: TOML, else the bare string."""
    text = text.strip()
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _split_top(text: str) -> list[str]:
    """Split on commas that are not inside brackets or quotes."""
    parts: list[str] = []
    cur: list[str] = []
    depth, quote = 0, ""
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur))
    return parts


def _norm_key(key: str) -> str:
    key = key.strip()
    if key == "seed":
        key = "run.seed"
    if key.count(".") not in (1, 2) or not all(key.split(".")):
        raise ConfigError(f"a grid axis needs a key of the form section.key (or section.table.key), got {key!r}")
    if key == "run.seed":
        raise ConfigError("run.seed cannot be a grid axis: give the number of seeds with --seeds")
    return key


def _axis(key: str, values: Sequence[Any]) -> Axis:
    key = _norm_key(key)
    if len(values) == 0:
        raise ConfigError(f"grid axis {key} has no values")
    seen: set[str] = set()
    for v in values:
        s = format_value(v)
        if s in seen:
            raise ConfigError(f"grid axis {key} repeats the value {s}")
        seen.add(s)
    return Axis(key, tuple(values))


def parse_grid(item: str) -> Axis:
    """``section.key=v1,v2,...`` (or ``section.key=[v1, v2]``): one axis; each value
    is read like a ``--set`` value (TOML, else a string)."""
    if "=" not in item:
        raise ConfigError(f"--grid needs section.key=v1,v2,..., got {item!r}")
    lhs, rhs = item.split("=", 1)
    rhs = rhs.strip()
    values: list[Any]
    whole = _parse_value(rhs) if rhs.startswith("[") else None
    if isinstance(whole, list):
        values = whole
    else:
        values = [_parse_value(p) for p in _split_top(rhs) if p.strip()]
    return _axis(lhs, values)


def axes_from_table(sweep: Mapping[str, Any]) -> list[Axis]:
    """The axes of a ``[sweep]`` table's ``grid``: ``section.key = [values]``, written
    either as a nested table (``[sweep.grid] radio.latency_ms = [0, 10]``) or with
    quoted dotted keys."""
    grid = sweep.get("grid", {})
    if not isinstance(grid, Mapping):
        raise ConfigError(f"sweep.grid must be a table of section.key = [values], got {grid!r}")
    axes: list[Axis] = []
    for k, v in grid.items():
        items = [(f"{k}.{kk}", vv) for kk, vv in v.items()] if isinstance(v, Mapping) else [(k, v)]
        for key, vals in items:
            if not isinstance(vals, list):
                raise ConfigError(f"sweep.grid.{key} must be a list of values, got {vals!r}")
            axes.append(_axis(key, vals))
    return axes


def _unique(axes: Iterable[Axis], where: str) -> list[Axis]:
    out: list[Axis] = []
    for a in axes:
        if any(b.key == a.key for b in out):
            raise ConfigError(f"{where} gives the axis {a.key} twice; give all its values at once, "
                              f"e.g. {a.key}=v1,v2")
        out.append(a)
    return out


def merge_axes(base: Iterable[Axis], override: Iterable[Axis]) -> list[Axis]:
    """``base`` (the file's axes) with every axis of ``override`` (the ``--grid``
    flags) replacing the one of the same key (or appended). A key given twice in
    either is a :class:`ConfigError`."""
    out = {a.key: a for a in _unique(base, "sweep.grid")}
    for a in _unique(override, "--grid"):
        out[a.key] = a
    return list(out.values())


def check_sweep_table(sweep: Any) -> dict[str, Any]:
    """The ``[sweep]`` table, checked: known keys and types only."""
    if sweep is None:
        return {}
    if not isinstance(sweep, Mapping):
        raise ConfigError(f"sweep must be a table, got {sweep!r}")
    for k in sweep:
        if k not in SWEEP_KEYS:
            raise ConfigError(f"unknown key sweep.{k}; a [sweep] table has: {list(SWEEP_KEYS)}")
    for k, typ in (("seeds", int), ("jobs", int), ("figures", bool), ("out", str), ("metrics", list)):
        if k in sweep and (not isinstance(sweep[k], typ) or (typ is int and isinstance(sweep[k], bool))):
            raise ConfigError(f"sweep.{k} must be {typ.__name__}, got {sweep[k]!r}")
    for k in ("seeds", "jobs"):
        if k in sweep and sweep[k] < 1:
            raise ConfigError(f"sweep.{k} must be >= 1, got {sweep[k]!r}")
    return dict(sweep)


def format_value(v: Any) -> str:
    """A grid value as text (CSV cells and folder names): TOML-like, strings bare."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float | str):
        return str(v)
    return json.dumps(v, separators=(",", ":"))
