"""Sweeps: one configuration run over a grid of keys and a range of seeds.

A sweep is a :class:`Plan`: every combination of the grid's axis values (each
axis a configuration key ``section.key``, presets such as ``radio.preset``
included) times every seed. Each run is validated with
:func:`cosim.config.resolve` (and :func:`cosim.config.build.validate`) when the plan is
made, so a bad grid fails before anything runs.

Every run is an ordinary ``cosim run`` folder ``DIR/runs/NAME``, ``NAME`` made
from the grid point, the seed and a short hash of the resolved configuration,
so the same sweep run again finds its folders. A run is *complete* when its
``summary.json`` says ``complete: true`` and its files match the SHA-256 digests
of its ``digest.json`` (written last); complete runs are skipped, which makes a
sweep resumable after a crash or Ctrl-C, and a run whose files do not match (a
truncated ``timeseries.npz``, an edited ``summary.json``) is run again. The sweep
folder's ``sweep.json`` names its runs: the same folder refuses another grid
(:func:`check_folder`) unless it only adds runs (``--extend``). A run that raises is recorded with
its traceback in ``error.txt`` (status ``failed``); one whose worker process
dies is recorded as ``crashed``. Neither stops the sweep.

Runs go to local worker processes (:class:`concurrent.futures.ProcessPoolExecutor`)
or, given a scheduler address, to a Dask distributed cluster
(``Client.get_executor()``); with Dask the worker returns the result and this
process writes the folder, so workers need no shared file system.

From the folders: ``results.csv`` (one row per run: ``run``, the axes, ``seed``,
``status``, ``error``, then every scalar of ``summary.json`` with nested keys
flattened as ``packets.sent``, and the derived measures of :func:`extra_measures`)
and ``aggregate.csv`` (per grid point and numeric measure: mean, half-width of
the 95 % Student-t confidence interval over seeds, and how many runs had a
value). :func:`draw_figures` draws them.

Test-only hook: the environment variable ``COSIM_SWEEP_INJECT="MODE:TEXT"``
(several separated by ``;``), read when the sweep starts, makes every run whose
folder name contains ``TEXT`` raise (``MODE = raise``) or kill its worker process
(``MODE = exit``) just before it simulates.

Local worker processes die with the sweep's process, even when it is killed with
SIGKILL (:func:`_die_with_parent`).
"""

from __future__ import annotations

import copy
import csv
import difflib
import hashlib
import io
import json
import math
import multiprocessing
import os
import re
import signal
import sys
import threading
import time
import tomllib
import traceback
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim import config
from cosim.config import ConfigError
from cosim.outputs.io import check_digest, write_text

Cfg = dict[str, dict[str, Any]]

INJECT_ENV = "COSIM_SWEEP_INJECT"  #: test-only failure injection, see the module docstring
SWEEP_KEYS = ("grid", "seeds", "metrics", "jobs", "figures", "out")  #: keys of a [sweep] table
STATUSES = ("ok", "failed", "crashed", "interrupted", "pending")
FIXED_COLUMNS = ("run",)  #: then the axes, then AFTER_AXES, then the measures
AFTER_AXES = ("seed", "status", "error")
NOT_MEASURES = {"seed", "complete"}
#: the files a complete run's digest.json must cover
RUN_FILES = ("config.toml", "summary.json", "timeseries.npz", "extra.json")

#: the measures of a sweep's run: the numeric scalars of summary.json (nested keys
#: joined with dots), packets.loss_ratio and those of :func:`extra_measures`
MEASURES: tuple[str, ...] = (
    "connected_throughout", "convergence_time_s", "estimate_error_max", "estimate_error_median",
    "estimate_error_median_tail", "hull_area_final", "hull_area_initial", "lambda2_final",
    "lambda2_min", "links_born", "links_died", "links_final", "n_agents", "outage_estimate_error",
    "packets.delivered", "packets.duplicated", "packets.foreign", "packets.in_flight", "packets.late",
    "packets.lost", "packets.rejected", "packets.sent", "packets.loss_ratio", "r_star", "rtf",
    "sim_time_s", "spacing_error_median", "spacing_error_median_tail", "spacing_max",
    "spacing_median", "spacing_min", "tail_s", "wall_time_s",
    "outage_lag_s", "tail_spacing_range_max", "tail_spacing_range_median", "tail_speed_rms",
)
#: counters by cause or reason: any name under these prefixes is a measure
MEASURE_FAMILIES = ("packets.lost_by_cause.", "packets.rejected_by_reason.", "packets.foreign_by_reason.")

#: figures of interest drawn by default (those present in the results)
DEFAULT_METRICS: tuple[str, ...] = (
    "estimate_error_median",
    "convergence_time_s",
    "spacing_median",
    "spacing_min",
    "spacing_max",
    "lambda2_min",
    "connected_throughout",
    "hull_area_final",
    "packets.loss_ratio",
    "tail_spacing_range_median",
    "outage_estimate_error",
)


# -- the grid ----------------------------------------------------------------------------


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
    if key.count(".") != 1 or not all(key.split(".")):
        raise ConfigError(f"a grid axis needs a key of the form section.key, got {key!r}")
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


def check_metrics(metrics: Sequence[str], where: str = "--metric", present: Iterable[str] = ()) -> list[str]:
    """``metrics`` when each is a measure (:data:`MEASURES`, :data:`MEASURE_FAMILIES`,
    or one of ``present``, e.g. the measures of a results.csv); else a
    :class:`ConfigError` naming the first unknown one and the known ones."""
    known = list(dict.fromkeys([*MEASURES, *present]))
    for m in metrics:
        if not isinstance(m, str):
            raise ConfigError(f"{where}: a metric is a name, got {m!r}")
        if m in known or (m.startswith(MEASURE_FAMILIES) and m.count(".") == 2 and not m.endswith(".")):
            continue
        close = difflib.get_close_matches(m, known, n=3)
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        raise ConfigError(f"{where}: unknown metric {m!r}{hint}; known: {', '.join(known)}, and "
                          f"{', '.join(f + '<name>' for f in MEASURE_FAMILIES)}")
    return list(metrics)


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


# -- the plan ----------------------------------------------------------------------------


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: its grid point, seed, resolved configuration and folder name."""

    name: str
    point: tuple[tuple[str, Any], ...]
    seed: int
    cfg: Cfg = field(repr=False, compare=False)


@dataclass
class Plan:
    """Every run of a sweep, in the order they are submitted (seed by seed)."""

    out: Path
    axes: list[Axis]
    seeds: list[int]
    runs: list[RunSpec]

    def run_dir(self, spec: RunSpec) -> Path:
        return self.out / "runs" / spec.name

    def points(self) -> list[tuple[tuple[str, Any], ...]]:
        """The grid points in grid order (the last axis varying fastest)."""
        return _points(self.axes)


def _points(axes: Sequence[Axis]) -> list[tuple[tuple[str, Any], ...]]:
    pts: list[tuple[tuple[str, Any], ...]] = [()]
    for a in axes:
        pts = [(*p, (a.key, v)) for p in pts for v in a.values]
    return pts


_UNSAFE = re.compile(r"[^A-Za-z0-9._=+-]+")


def run_name(point: Sequence[tuple[str, Any]], seed: int, cfg: Cfg) -> str:
    """A folder name: the readable point, the seed and 10 hex digits of the
    SHA-256 of the resolved configuration (so a changed configuration is a new run)."""
    digest = hashlib.sha256(config.dumps(cfg).encode()).hexdigest()[:10]
    readable = "__".join(f"{k}={format_value(v)}" for k, v in point) or "base"
    readable = _UNSAFE.sub("_", readable)[:150]
    return f"{readable}__seed={seed}__{digest}"


def make_plan(
    file_table: Mapping[str, Any] | None,
    axes: Sequence[Axis],
    n_seeds: int,
    out: str | Path,
    sets: Sequence[str] = (),
    seed: int | None = None,
) -> Plan:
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
    first = int(base["run"]["seed"])
    if first + n_seeds > config.SEED_LIMIT:
        raise ConfigError(f"--seeds {n_seeds} from run.seed = {first} go beyond the largest seed, 2**63 - 1")
    seeds = list(range(first, first + n_seeds))
    tables: list[tuple[tuple[tuple[str, Any], ...], dict[str, Any]]] = []
    for point in _points(axes):
        table = copy.deepcopy(base_table)
        for key, value in point:
            sec, k = key.split(".")
            body = table.setdefault(sec, {})
            if not isinstance(body, dict):
                raise ConfigError(f"grid axis {key}: {sec} is not a table in the configuration")
            body[k] = copy.deepcopy(value)
        tables.append((point, table))
    by_point: dict[tuple[tuple[str, Any], ...], list[RunSpec]] = {}
    for point, table in tables:
        label = ", ".join(f"{k}={format_value(v)}" for k, v in point) or "base"
        for s in seeds:  # resolved per seed: a scenario's positions may depend on it
            try:
                cfg = config.resolve(table, sets, s)
                build.validate(cfg)
            except ConfigError as e:
                raise ConfigError(f"grid point {label}: {e}") from None
            by_point.setdefault(point, []).append(RunSpec(run_name(point, s, cfg), point, s, cfg))
    runs = [by_point[p][i] for i in range(len(seeds)) for p, _ in tables]
    return Plan(Path(out), list(axes), seeds, runs)


def plan_json(plan: Plan, metrics: Sequence[str], config_path: str | None, sets: Sequence[str]) -> dict[str, Any]:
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


def recorded_runs(d: Path) -> set[str] | None:
    """The runs of the sweep in folder ``d``: from ``sweep.json`` (``run_names``), or
    for a sweep written before it recorded them, the ``run`` column of
    ``results.csv`` and the folders under ``runs/``; None when ``d`` holds no sweep."""
    try:
        info = json.loads((d / "sweep.json").read_text())
    except (OSError, ValueError):
        return None
    names = info.get("run_names") if isinstance(info, dict) else None
    if isinstance(names, list) and all(isinstance(n, str) for n in names):
        return set(names)
    found = {p.name for p in (d / "runs").glob("*") if p.is_dir()}
    try:
        found |= {r["run"] for r in read_results(d / "results.csv").rows}
    except ConfigError:
        pass
    return found


def check_folder(plan: Plan, extend: bool = False) -> str | None:
    """None when the sweep ``plan`` may write into its folder: missing or empty, or
    holding this same sweep (the same runs: a resume), or with ``extend`` a sweep
    all of whose runs are in ``plan`` (more seeds or grid values: they are kept).
    Otherwise why not, in one line saying what to do instead."""
    from cosim.outputs.outdir import contents

    d = plan.out
    if d.exists() and not d.is_dir():
        return f"sweep folder {d} exists and is not a folder"
    if not contents(d):
        return None
    old = recorded_runs(d)
    if old is None:
        return f"{d} is not empty and holds no sweep (no sweep.json): choose another --out for this sweep"
    new = {s.name for s in plan.runs}
    if old == new or not old or (extend and old <= new):
        return None
    common = len(old & new)
    if old <= new:
        return (f"sweep folder {d} holds a sweep of {len(old)} runs, all in this one's {len(new)}: "
                f"add --extend to add the {len(new) - common} new runs to it, or choose another --out "
                f"for a new sweep")
    return (f"sweep folder {d} holds another sweep ({len(old)} runs, {common} of them in this one's "
            f"{len(new)}; another configuration, grid or seeds): choose another --out for a new sweep "
            f"(--extend only adds seeds or values of the same axes to a sweep, keeping all its runs)")


# -- one run -----------------------------------------------------------------------------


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


def extra_measures(ts: Mapping[str, npt.NDArray[Any]], tail: float = 0.25) -> dict[str, float | None]:
    """Measures a sweep adds to each run (written to ``extra.json``), from its time series.

    * ``tail_spacing_range_median``, ``tail_spacing_range_max`` (m): for each link
      alive at the end, max - min of its true spacing over the last ``tail``
      fraction of the horizon; median and max over those links. A formation that
      has settled moves only by the dither (centimetres); one that oscillates or
      drifts shows metres.
    * ``tail_speed_rms`` (m/s): RMS speed of the agents over the same window, from
      position differences between samples.
    """
    t = np.asarray(ts["t"])
    out: dict[str, float | None] = {
        "tail_spacing_range_median": None, "tail_spacing_range_max": None, "tail_speed_rms": None,
    }
    if t.size < 2:
        return out
    last = t.size - 1
    k0 = int(np.searchsorted(t, t[-1] - tail * (t[-1] - t[0])))
    s_idx, li, lj, sp = ts["link_sample"], ts["link_i"], ts["link_j"], ts["spacing"]
    m = s_idx >= k0
    fin = s_idx == last
    if fin.any():
        n = int(ts["positions"].shape[1])
        key = li[m] * n + lj[m]
        alive = np.unique(li[fin] * n + lj[fin])
        keep = np.isin(key, alive)
        key, val = key[keep], sp[m][keep]
        order = np.argsort(key, kind="stable")
        key, val = key[order], val[order]
        starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
        rng = np.maximum.reduceat(val, starts) - np.minimum.reduceat(val, starts)
        rng = rng[np.isfinite(rng)]
        if rng.size:
            out["tail_spacing_range_median"] = float(np.median(rng))
            out["tail_spacing_range_max"] = float(np.max(rng))
    pos = np.asarray(ts["positions"])[k0:]
    if pos.shape[0] >= 2:
        v = np.linalg.norm(np.diff(pos, axis=0), axis=2) / np.diff(t[k0:])[:, None]
        v = v[np.isfinite(v)]
        if v.size:
            out["tail_speed_rms"] = float(np.sqrt(np.mean(v**2)))
    out["outage_lag_s"] = outage_lag(ts)
    return out


def outage_lag(ts: Mapping[str, npt.NDArray[Any]], max_lag_s: float = 1.0, min_samples: int = 100) -> float | None:
    """Median over links of the lag (s) of the estimated outage behind the true one.

    For every link sampled at least ``min_samples`` times in a row over the second
    half of the run: the lag in [0, ``max_lag_s``] that maximizes the correlation
    of the estimate with the delayed true outage. None when no link qualifies or
    the true outage does not vary.
    """
    t = np.asarray(ts["t"])
    if t.size < 2 * min_samples:
        return None
    dt = float(np.median(np.diff(t)))
    half = t.size // 2
    n = int(ts["positions"].shape[1])
    s_idx = ts["link_sample"]
    m = s_idx >= half
    if not m.any():
        return None
    key = ts["link_i"][m] * n + ts["link_j"][m]
    samp, est, true = s_idx[m], ts["outage_est"][m], ts["outage_true"][m]
    max_lag = max(1, round(max_lag_s / dt))
    lags: list[float] = []
    for k in np.unique(key):
        sel = key == k
        e, tr, sm = est[sel], true[sel], samp[sel]
        if e.size < min_samples or np.any(np.diff(sm) != 1) or not (np.all(np.isfinite(e)) and np.all(np.isfinite(tr))):
            continue
        e = e - e.mean()
        tr = tr - tr.mean()
        if np.std(tr) < 1e-9 or np.std(e) < 1e-12:
            continue
        best, best_c = 0, -np.inf
        for lag in range(min(max_lag, e.size - min_samples // 2) + 1):
            a, b = e[lag:], tr[: tr.size - lag]
            c = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b) + 1e-300))
            if c > best_c:
                best, best_c = lag, c
        lags.append(best * dt)
    return float(np.median(lags)) if lags else None


def _inject(name: str, spec: str | None) -> None:
    """The test-only failure hook: ``MODE:TEXT[;MODE:TEXT...]`` (see the module docstring)."""
    for item in (spec or "").split(";"):
        mode, _, text = item.partition(":")
        if not text or text not in name:
            continue
        if mode == "raise":
            raise RuntimeError(f"injected failure ({INJECT_ENV}={item})")
        if mode == "exit":
            os._exit(17)


_STOP: Any = None  #: a worker's stop event (set by the sweep on Ctrl-C), see _init_worker
PR_SET_PDEATHSIG = 1  #: Linux prctl(2) option: the signal sent to this process when its parent dies
WATCH_PERIOD_S = 0.5  #: how often a worker's watchdog looks at its parent, s


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(WATCH_PERIOD_S)
    os._exit(1)


def _die_with_parent(parent: int) -> None:
    """Make this worker process end when ``parent`` (the sweep) ends, however it ends.

    On Linux the kernel sends SIGKILL at once (``prctl(PR_SET_PDEATHSIG)``; the
    sweep starts its workers from its main thread, which lives as long as the
    sweep). Everywhere, a daemon thread polls :func:`os.getppid` (an orphan is
    adopted by another process) and exits. A parent already gone exits at once.
    """
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass  # no prctl: the watchdog alone
    if os.getppid() != parent:
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), name="cosim-parent-watch", daemon=True).start()


def _init_worker(stop: Any, parent: int | None = None) -> None:
    """Initializer of a local worker process: remember the sweep's stop event, and
    die with the sweep's process ``parent`` (:func:`_die_with_parent`)."""
    global _STOP
    _STOP = stop
    if parent is not None:
        _die_with_parent(parent)


def execute(task: dict[str, Any]) -> dict[str, Any]:
    """Run one task in a worker: ``{"name", "cfg", "dir" (or None), "figures", "inject"}``.

    With a ``dir`` the worker writes the run folder itself (marking it started with
    ``.started`` first) and returns ``{"name", "status", "error", "wall_s"}``;
    without one it returns also ``summary``, ``timeseries``, ``extra`` for the
    caller to write. ``status`` is ``ok``, ``interrupted`` (Ctrl-C in the worker:
    the folder is written with ``complete: false``), ``failed`` (an exception:
    ``error`` holds the traceback, and ``error.txt`` when writing) or ``cancelled``
    (the sweep was interrupted before this run started: nothing is done).
    """
    from cosim.sim.kernel import Simulation

    name = task["name"]
    if _STOP is not None and _STOP.is_set():  # the sweep was interrupted: do not start
        return {"name": name, "status": "cancelled", "error": None, "wall_s": 0.0}
    d = Path(task["dir"]) if task.get("dir") else None
    t0 = time.perf_counter()
    if d is not None:
        d.mkdir(parents=True, exist_ok=True)
        (d / "error.txt").unlink(missing_ok=True)
        write_text(d / ".started", f"{os.getpid()}\n")
    try:
        _inject(name, task.get("inject"))
        sim = Simulation(task["cfg"])
        try:
            result = sim.run()
        finally:
            sim.close()
        extra = extra_measures(result.timeseries)
        status = "ok" if result.summary.get("complete") else "interrupted"
        out: dict[str, Any] = {"name": name, "status": status, "error": None}
        if d is not None:
            write_run_folder(d, result.cfg, result.summary, result.timeseries, extra, task.get("figures", False))
        else:
            out.update(summary=result.summary, timeseries=result.timeseries, extra=extra)
    except Exception:
        tb = traceback.format_exc()
        if d is not None:
            write_text(d / "error.txt", tb)
        out = {"name": name, "status": "failed", "error": tb}
    out["wall_s"] = time.perf_counter() - t0
    return out


def write_run_folder(d: Path, cfg: Cfg, summary: dict[str, Any], ts: dict[str, Any],
                     extra: Mapping[str, Any], figures: bool) -> None:
    """Write a run folder (``cosim run``'s files, plus ``extra.json``); digest.json last."""
    from cosim.outputs.run_folder import write_run
    from cosim.sim.kernel import Result

    write_run(d, Result(cfg, summary, ts), figures=figures, extra=extra)
    (d / "error.txt").unlink(missing_ok=True)
    (d / ".started").unlink(missing_ok=True)


# -- running the plan ----------------------------------------------------------------------


@dataclass
class Outcome:
    """What became of one run in this invocation."""

    name: str
    status: str  #: ok, failed, crashed, interrupted, skipped
    error: str | None = None
    wall_s: float = 0.0


@dataclass
class Stats:
    """Counts of one invocation of a sweep."""

    total: int = 0
    skipped: int = 0  #: complete before this invocation started
    mismatched: dict[str, str] = field(default_factory=dict)  #: run -> why its files did not match (re-run)
    done: int = 0
    failed: int = 0  #: failed or crashed
    interrupted: bool = False
    outcomes: list[Outcome] = field(default_factory=list)


OnOutcome = Callable[[Outcome], None]


def _record(stats: Stats, o: Outcome, on_outcome: OnOutcome | None) -> None:
    stats.outcomes.append(o)
    if o.status == "ok":
        stats.done += 1
    elif o.status in ("failed", "crashed"):
        stats.failed += 1
    if on_outcome is not None:
        on_outcome(o)


def _crash(plan: Plan, spec: RunSpec, msg: str) -> Outcome:
    d = plan.run_dir(spec)
    d.mkdir(parents=True, exist_ok=True)
    write_text(d / "error.txt", f"crashed: {msg}\n")
    (d / ".started").unlink(missing_ok=True)
    return Outcome(spec.name, "crashed", msg)


def run_plan(
    plan: Plan,
    jobs: int | None = None,
    scheduler: str | None = None,
    figures: bool = False,
    on_start: Callable[[int, int], None] | None = None,
    on_outcome: OnOutcome | None = None,
    executor: Executor | None = None,
) -> Stats:
    """Run every run of ``plan`` that is not complete yet.

    ``jobs`` local worker processes (default ``os.cpu_count()``), or the Dask
    scheduler at ``scheduler`` (``tcp://HOST:PORT``), or a given ``executor``
    (any :class:`concurrent.futures.Executor`; the worker writes the folders).
    ``on_start(todo, skipped)`` is called once before the first run,
    ``on_outcome`` after each. A run whose files do not match their digests is
    run again (``Stats.mismatched``). Ctrl-C cancels what has not started, lets the
    running runs end (interrupted runs are written incomplete) and re-raises
    :class:`KeyboardInterrupt`; everything complete stays complete.
    """
    stats = Stats(total=len(plan.runs))
    todo = []
    for spec in plan.runs:
        state, why = run_state(plan.run_dir(spec))
        if state == "complete":
            stats.skipped += 1
            continue
        if state == "mismatch":
            stats.mismatched[spec.name] = why
        todo.append(spec)
    if on_start is not None:
        on_start(len(todo), stats.skipped)
    if not todo:
        return stats
    inject = os.environ.get(INJECT_ENV)
    if scheduler is not None:
        _run_dask(plan, todo, scheduler, figures, inject, stats, on_outcome)
    elif executor is not None:
        _run_executor(plan, todo, executor, figures, inject, stats, on_outcome)
    else:
        _run_local(plan, todo, jobs or os.cpu_count() or 1, figures, inject, stats, on_outcome)
    return stats


def _task(plan: Plan, spec: RunSpec, figures: bool, inject: str | None, write: bool) -> dict[str, Any]:
    return {"name": spec.name, "cfg": spec.cfg, "dir": str(plan.run_dir(spec)) if write else None,
            "figures": figures, "inject": inject}


def _outcome(res: dict[str, Any]) -> Outcome:
    return Outcome(res["name"], res["status"], res.get("error"), float(res.get("wall_s", 0.0)))


def _run_executor(plan: Plan, todo: list[RunSpec], ex: Executor, figures: bool, inject: str | None,
                  stats: Stats, on_outcome: OnOutcome | None) -> None:
    futs = {ex.submit(execute, _task(plan, s, figures, inject, True)): s for s in todo}
    try:
        for f in as_completed(futs):
            spec = futs[f]
            try:
                o = _outcome(f.result())
            except Exception as e:
                o = _crash(plan, spec, f"{type(e).__name__}: {e}")
            _record(stats, o, on_outcome)
    except KeyboardInterrupt:
        for f in futs:
            f.cancel()
        stats.interrupted = True
        raise


def _run_local(plan: Plan, todo: list[RunSpec], jobs: int, figures: bool, inject: str | None,
               stats: Stats, on_outcome: OnOutcome | None) -> None:
    """Local processes. When a worker dies the pool breaks and every unfinished run
    fails with it: runs that had not started go back in the queue; of those that
    had started (their ``.started`` marker), a lone one is the culprit and is
    recorded ``crashed``, several are re-run one at a time to find it."""
    ctx = multiprocessing.get_context("spawn")  # no fork of a process with threads
    queue = list(todo)
    quarantine: list[RunSpec] = []
    blank_breaks = 0
    while queue or quarantine:
        isolated = bool(quarantine)
        if isolated:
            batch = [quarantine.pop(0)]
        else:
            batch, queue = queue, []
        for spec in batch:
            (plan.run_dir(spec) / ".started").unlink(missing_ok=True)
        handled: set[str] = set()
        broken = False
        stop = ctx.Event()
        ex = ProcessPoolExecutor(max_workers=max(1, min(jobs, len(batch))), mp_context=ctx,
                                 initializer=_init_worker, initargs=(stop, os.getpid()))
        try:
            futs: dict[Future[dict[str, Any]], RunSpec] = {
                ex.submit(execute, _task(plan, s, figures, inject, True)): s for s in batch}
            for f in as_completed(futs):
                spec = futs[f]
                try:
                    o = _outcome(f.result())
                except BrokenProcessPool:
                    broken = True
                    break
                except Exception as e:  # e.g. a result that cannot be unpickled
                    o = _crash(plan, spec, f"{type(e).__name__}: {e}")
                handled.add(spec.name)
                _record(stats, o, on_outcome)
        except KeyboardInterrupt:
            # queued runs return at once; running ones end (interrupted ones are written
            # incomplete when the workers got the Ctrl-C too, complete ones are kept)
            stop.set()
            stats.interrupted = True
            try:
                ex.shutdown(wait=True, cancel_futures=True)
            except KeyboardInterrupt:  # a second Ctrl-C: leave now
                ex.shutdown(wait=False, cancel_futures=True)
            raise
        ex.shutdown(wait=True, cancel_futures=True)
        if not broken:
            continue
        suspects: list[RunSpec] = []
        for f, spec in futs.items():
            if spec.name in handled:
                continue
            d = plan.run_dir(spec)
            if f.done() and not f.cancelled() and f.exception() is None:
                _record(stats, _outcome(f.result()), on_outcome)
            elif is_complete(d):
                _record(stats, Outcome(spec.name, "ok"), on_outcome)
            elif (d / ".started").exists():
                suspects.append(spec)
            else:
                queue.append(spec)
        if len(suspects) == 1 or (isolated and suspects):
            for spec in suspects:
                _record(stats, _crash(plan, spec, "the worker process died during this run"), on_outcome)
            blank_breaks = 0
        elif suspects:
            quarantine.extend(suspects)
            blank_breaks = 0
        else:
            blank_breaks += 1
            if blank_breaks >= 2:  # dies before any run starts: isolate them all
                quarantine.extend(queue)
                queue = []
                if isolated:
                    for spec in batch:
                        _record(stats, _crash(plan, spec, "the worker process died before the run started"),
                                on_outcome)
                    quarantine = [s for s in quarantine if s not in batch]


def _run_dask(plan: Plan, todo: list[RunSpec], address: str, figures: bool, inject: str | None,
              stats: Stats, on_outcome: OnOutcome | None) -> None:
    """On a Dask cluster: the workers simulate and return the results; this
    process writes the folders (workers need no shared file system). A worker
    that dies is retried by Dask, then the run fails with KilledWorker: crashed."""
    from distributed import Client

    with Client(address, set_as_default=False) as client:
        ex = client.get_executor(pure=False)
        futs = {ex.submit(execute, _task(plan, s, False, inject, False)): s for s in todo}
        try:
            for f in as_completed(futs):
                spec = futs[f]
                d = plan.run_dir(spec)
                try:
                    res = f.result()
                except Exception as e:  # KilledWorker, a lost connection
                    _record(stats, _crash(plan, spec, f"{type(e).__name__}: {e}"), on_outcome)
                    continue
                d.mkdir(parents=True, exist_ok=True)
                if res["status"] == "failed":
                    write_text(d / "error.txt", res["error"])
                else:
                    write_run_folder(d, spec.cfg, res["summary"], res["timeseries"], res["extra"], figures)
                _record(stats, _outcome(res), on_outcome)
        except KeyboardInterrupt:
            for f in futs:
                f.cancel()
            stats.interrupted = True
            raise


# -- results -------------------------------------------------------------------------------


def flatten_summary(s: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Every scalar of a summary, nested keys joined with dots (``packets.sent``)."""
    out: dict[str, Any] = {}
    for k, v in s.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten_summary(v, name + "."))
        elif v is None or isinstance(v, bool | int | float | str):
            out[name] = v
    return out


def _first_line(text: str) -> str:
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else ""


def collect(plan: Plan) -> list[dict[str, Any]]:
    """One row per planned run, read from its folder (grid order, then seed)."""
    by_point: dict[tuple[str, ...], list[RunSpec]] = {}
    for spec in plan.runs:
        by_point.setdefault(tuple(format_value(v) for _, v in spec.point), []).append(spec)
    rows: list[dict[str, Any]] = []
    for point in plan.points():
        specs = sorted(by_point.get(tuple(format_value(v) for _, v in point), []), key=lambda s: s.seed)
        for spec in specs:
            rows.append(read_row(plan.run_dir(spec), spec))
    return rows


def read_row(d: Path, spec: RunSpec) -> dict[str, Any]:
    """A results.csv row of one run folder."""
    row: dict[str, Any] = {"run": spec.name}
    for k, v in spec.point:
        row[k] = format_value(v)
    row["seed"] = spec.seed
    s = read_summary(d)
    err_path = d / "error.txt"
    error = err_path.read_text() if err_path.exists() else None
    state, why = run_state(d)
    if state == "complete":
        row["status"], row["error"] = "ok", ""
    elif error is not None:
        row["status"] = "crashed" if error.startswith("crashed:") else "failed"
        row["error"] = _first_line(error.removeprefix("crashed:"))
    elif state == "mismatch":  # not trusted: its measures are left out until it is run again
        row["status"], row["error"] = "pending", f"its files do not match digest.json ({why}): run again"
    elif s is not None:
        row["status"], row["error"] = "interrupted", "incomplete run (interrupted)"
    else:
        row["status"], row["error"] = "pending", ""
    if s is not None and row["status"] in ("ok", "interrupted"):
        flat = flatten_summary(s)
        flat.pop("seed", None)
        sent, lost = flat.get("packets.sent"), flat.get("packets.lost")
        if isinstance(sent, int | float) and isinstance(lost, int | float) and sent > 0:
            flat["packets.loss_ratio"] = lost / sent
        try:
            extra = json.loads((d / "extra.json").read_text())
        except (OSError, ValueError):
            extra = {}
        if isinstance(extra, dict):
            flat.update({k: v for k, v in extra.items() if v is None or isinstance(v, int | float)})
        row.update(flat)
    return row


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def results_columns(rows: Sequence[Mapping[str, Any]], axes: Sequence[str]) -> list[str]:
    cols = ["run", *axes, *AFTER_AXES]
    seen = set(cols)
    extra: list[str] = []
    for r in rows:
        for k in r:
            if k not in seen:
                seen.add(k)
                extra.append(k)
    return cols + sorted(extra)


def to_csv(rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in columns])
    return buf.getvalue()


def write_results(path: Path, rows: Sequence[Mapping[str, Any]], axes: Sequence[str]) -> Path:
    """results.csv, atomically: ``run``, the axes, ``seed``, ``status``, ``error``, the measures."""
    return write_text(path, to_csv(rows, results_columns(rows, axes)))


@dataclass
class Results:
    """results.csv read back: the axis names (the columns between ``run`` and
    ``seed``) and the rows as strings."""

    axes: list[str]
    columns: list[str]
    rows: list[dict[str, str]]


def read_results(path: str | Path) -> Results:
    """Read a results.csv written by :func:`write_results`."""
    p = Path(path)
    try:
        with p.open(newline="") as f:
            reader = csv.DictReader(f)
            columns = list(reader.fieldnames or [])
            rows = list(reader)
    except FileNotFoundError:
        raise ConfigError(f"no results.csv at {str(p)!r}") from None
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise ConfigError(f"{str(p)!r} cannot be read as a sweep's results.csv: "
                          f"{getattr(e, 'strerror', None) or e}") from None
    if not columns or columns[0] != "run" or "seed" not in columns:
        raise ConfigError(f"{str(p)!r} is not a sweep's results.csv (columns run, axes..., seed, ...)")
    axes = columns[1:columns.index("seed")]
    return Results(axes, columns, rows)


def _num(s: str | None) -> float | None:
    if s is None or s == "":
        return None
    if s in ("true", "True"):
        return 1.0
    if s in ("false", "False"):
        return 0.0
    try:
        v = float(s)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def measure_columns(res: Results) -> list[str]:
    """The numeric measures of results.csv (columns after ``error`` whose every
    non-empty cell is a number or a boolean; a column with no value at all counts)."""
    start = res.columns.index("error") + 1 if "error" in res.columns else len(res.columns)
    out = []
    for c in res.columns[start:]:
        if c in NOT_MEASURES:
            continue
        cells = [r.get(c, "") for r in res.rows if r.get(c, "") != ""]
        # a column empty in every row is kept: e.g. convergence_time_s when no run converged (n = 0)
        if all(_num(x) is not None or x.lower() in ("nan", "inf", "-inf") for x in cells):
            out.append(c)
    return out


def t_ci95(values: Sequence[float]) -> tuple[float, float | None]:
    """Mean and half-width of the 95 % Student-t confidence interval (None for n < 2)."""
    from scipy import stats

    a = np.asarray(values, dtype=np.float64)
    mean = float(a.mean())
    if a.size < 2:
        return mean, None
    half = float(stats.t.ppf(0.975, a.size - 1) * a.std(ddof=1) / math.sqrt(a.size))
    return mean, half


def point_order(res: Results) -> list[tuple[str, ...]]:
    """The grid points in the order of their first row."""
    seen: dict[tuple[str, ...], None] = {}
    for r in res.rows:
        seen.setdefault(tuple(r[a] for a in res.axes), None)
    return list(seen)


def aggregate(res: Results) -> tuple[list[str], list[dict[str, Any]]]:
    """aggregate.csv: per grid point, ``runs``, ``ok``, ``failed``, and per measure
    ``M.mean``, ``M.ci95`` (half-width, Student t over the seeds) and ``M.n``
    (runs with a value: e.g. ``convergence_time_s`` is empty when a run never converged)."""
    measures = measure_columns(res)
    cols = [*res.axes, "runs", "ok", "failed"]
    for m in measures:
        cols += [f"{m}.mean", f"{m}.ci95", f"{m}.n"]
    groups: dict[tuple[str, ...], list[dict[str, str]]] = {}
    for r in res.rows:
        groups.setdefault(tuple(r[a] for a in res.axes), []).append(r)
    out: list[dict[str, Any]] = []
    for pt in point_order(res):
        rs = groups[pt]
        ok = [r for r in rs if r.get("status") == "ok"]
        row: dict[str, Any] = dict(zip(res.axes, pt, strict=True))
        row.update(runs=len(rs), ok=len(ok), failed=sum(r.get("status") in ("failed", "crashed") for r in rs))
        for m in measures:
            vals = [v for v in (_num(r.get(m)) for r in ok) if v is not None]
            if vals:
                mean, half = t_ci95(vals)
                row[f"{m}.mean"], row[f"{m}.ci95"] = mean, half
            row[f"{m}.n"] = len(vals)
        out.append(row)
    return cols, out


def write_aggregate(path: Path, res: Results) -> tuple[list[str], list[dict[str, Any]]]:
    cols, rows = aggregate(res)
    write_text(path, to_csv(rows, cols))
    return cols, rows


# -- figures -------------------------------------------------------------------------------


def _axis_positions(values: Sequence[str]) -> tuple[list[float], list[str] | None]:
    """x positions of axis values: the numbers, or 0, 1, ... with labels."""
    nums = [_num(v) for v in values]
    if all(v is not None for v in nums) and not all(v in ("true", "false") for v in values):
        return [float(v) for v in nums if v is not None], None
    return list(range(len(values))), list(values)


def _safe(name: str) -> str:
    return _UNSAFE.sub("_", name)


def _label(metric: str) -> str:
    units = {"_s": "s", "_m": "m"}
    for suf, u in units.items():
        if metric.endswith(suf):
            return f"{metric} ({u})"
    if metric.startswith("spacing_") or metric.startswith("tail_spacing"):
        return f"{metric} (m)"
    if metric.startswith("hull_area"):
        return f"{metric} (m²)"
    if metric == "tail_speed_rms":
        return f"{metric} (m/s)"
    return metric


def draw_figures(res: Results, agg: Sequence[Mapping[str, Any]], out_dir: Path,
                 metrics: Sequence[str] = DEFAULT_METRICS, dpi: int = 100) -> list[Path]:
    """Each measure of ``metrics`` present against each axis (mean and 95 % band,
    one line per combination of the other axes) and, for a two-axis grid, a
    heatmap of its mean. Returns the files written (PNG, atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cosim.outputs.io import save_figure

    present = set(measure_columns(res))
    wanted = [m for m in metrics if m in present]
    written: list[Path] = []
    axes = res.axes
    if not axes:
        return written
    levels = {a: list(dict.fromkeys(r[a] for r in res.rows)) for a in axes}
    for a in axes:
        xs, labels = _axis_positions(levels[a])
        order = sorted(range(len(xs)), key=lambda i: xs[i]) if labels is None else list(range(len(xs)))
        others = [b for b in axes if b != a]
        combos = list(dict.fromkeys(tuple(r[b] for b in others) for r in agg))
        for m in wanted:
            fig, ax = plt.subplots(figsize=(6.0, 4.0))
            for combo in combos:
                line = {r[a]: r for r in agg if tuple(r[b] for b in others) == combo}
                px, py, lo, hi = [], [], [], []
                for i in order:
                    r = line.get(levels[a][i])
                    if r is None or r.get(f"{m}.mean") is None:
                        continue
                    mean = float(r[f"{m}.mean"])
                    half = r.get(f"{m}.ci95")
                    h = float(half) if half is not None else 0.0
                    px.append(xs[i])
                    py.append(mean)
                    lo.append(mean - h)
                    hi.append(mean + h)
                if not px:
                    continue
                lab = ", ".join(f"{b}={v}" for b, v in zip(others, combo, strict=True)) or None
                if labels is None:  # numbers: a line and a band
                    (ln,) = ax.plot(px, py, marker="o", label=lab)
                    ax.fill_between(px, lo, hi, color=ln.get_color(), alpha=0.2, linewidth=0)
                else:  # categories: points with error bars, side by side
                    k = combos.index(combo)
                    off = 0.3 * (k - (len(combos) - 1) / 2) / max(1, len(combos))
                    ax.errorbar([x + off for x in px], py, yerr=[[m_ - lo_ for m_, lo_ in zip(py, lo, strict=True)],
                                [hi_ - m_ for m_, hi_ in zip(py, hi, strict=True)]],
                                fmt="o", capsize=4, label=lab)
            ax.set_xlabel(a)
            ax.set_ylabel(_label(m))
            if labels is not None:
                ax.set_xticks(xs, labels)
            elif min(xs) > 0 and max(xs) >= 30 * min(xs):  # e.g. 10 Hz to 1 kHz: a log axis
                ax.set_xscale("log")
            ax.set_title(f"{m} vs {a} (mean, 95 % CI)", fontsize=10)
            ax.grid(True, alpha=0.3)
            if others and len(combos) > 1:
                ax.legend(fontsize=7)
            fig.tight_layout()
            written.append(save_figure(fig, out_dir / f"{_safe(m)}__vs__{_safe(a)}.png", dpi=dpi))
            plt.close(fig)
    if len(axes) == 2:
        a, b = axes
        xa, la = _axis_positions(levels[a])
        xb, lb = _axis_positions(levels[b])
        ia = sorted(range(len(xa)), key=lambda i: xa[i]) if la is None else list(range(len(xa)))
        ib = sorted(range(len(xb)), key=lambda i: xb[i]) if lb is None else list(range(len(xb)))
        cell = {(r[a], r[b]): r for r in agg}
        for m in wanted:
            z = np.full((len(ib), len(ia)), np.nan)
            for yi, j in enumerate(ib):
                for xi, i in enumerate(ia):
                    r = cell.get((levels[a][i], levels[b][j]))
                    if r is not None and r.get(f"{m}.mean") is not None:
                        z[yi, xi] = float(r[f"{m}.mean"])
            fig, ax = plt.subplots(figsize=(6.0, 4.0))
            im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
            ax.set_xticks(range(len(ia)), [levels[a][i] for i in ia])
            ax.set_yticks(range(len(ib)), [levels[b][j] for j in ib])
            ax.set_xlabel(a)
            ax.set_ylabel(b)
            finite = z[np.isfinite(z)]
            mid = float(np.mean(finite)) if finite.size else 0.0
            for yi in range(z.shape[0]):
                for xi in range(z.shape[1]):
                    if np.isfinite(z[yi, xi]):
                        ax.text(xi, yi, f"{z[yi, xi]:.3g}", ha="center", va="center", fontsize=7,
                                color="white" if z[yi, xi] < mid else "black")
            fig.colorbar(im, ax=ax, label=_label(m))
            ax.set_title(f"{m} (mean over seeds)", fontsize=10)
            fig.tight_layout()
            written.append(save_figure(fig, out_dir / f"{_safe(m)}__heatmap.png", dpi=dpi))
            plt.close(fig)
    return written


def report(out: str | Path, metrics: Sequence[str] = DEFAULT_METRICS, figures: bool = True
           ) -> tuple[Results, list[str], list[dict[str, Any]], list[Path]]:
    """From ``out/results.csv`` alone: write ``out/aggregate.csv`` and redraw ``out/figures``."""
    d = Path(out)
    res = read_results(d / "results.csv")
    cols, agg = write_aggregate(d / "aggregate.csv", res)
    files = draw_figures(res, agg, d / "figures", metrics) if figures else []
    return res, cols, agg, files
