"""What a run writes into its folder, each file atomically.

* ``config.toml``: the resolved configuration, seed included (reproduces the run);
* ``summary.json``: the measures (SPEC 4) and packet counters;
* ``timeseries.npz``: the time series (see :mod:`cosim.sim.recorder`);
* ``figures/``: formation.png, estimates.png, outage.png;
* ``digest.json``, written last: the SHA-256 of every file above (and of
  ``extra.json`` in a sweep's run), so a truncated or altered file is caught
  (:func:`cosim.outputs.io.check_digest`).

:func:`read_run` and :func:`load_timeseries` read a run folder back, checked: a tampered or
truncated file is a :class:`~cosim.config.ConfigError` naming it and the fault (``cosim
report --html`` and ``cosim export`` exit 2 on it, one line).

:func:`write_outputs` is how every command that runs a scenario (``cosim run``,
``cosim deploy``, ``cosim coordinator``) writes them at its end: into its folder, or
into a fallback folder when they cannot be written there (a full disk).
"""

from __future__ import annotations

import errno
import io
import json
import math
import os
import stat
import time
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from cosim import config
from cosim.config import ConfigError
from cosim.outputs.io import DIGEST, atomic_write, write_digest, write_json, write_text
from cosim.outputs.outdir import Written, write_with_fallback
from cosim.sim.kernel import Result


def fresh_dir(root: str | Path = "runs") -> Path:
    """A new folder under ``root`` named by the time (and a counter if taken)."""
    base = Path(root) / time.strftime("%Y%m%d-%H%M%S")
    base.parent.mkdir(parents=True, exist_ok=True)
    p, k = base, 1
    while True:
        try:
            p.mkdir()
            return p
        except FileExistsError:  # taken, maybe by another run starting in the same second
            k += 1
            p = base.with_name(f"{base.name}-{k}")


def write_timeseries(path: Path, ts: dict[str, Any], seed: int) -> None:
    buf = io.BytesIO()
    np.savez_compressed(buf, seed=np.int64(seed), **ts)
    atomic_write(path, lambda f: f.write(buf.getvalue()))


def write_run(out: str | Path, result: Result, figures: bool = True,
              extra: Mapping[str, Any] | None = None) -> Path:
    """Write a run folder (see the module docstring; ``extra`` as ``extra.json``),
    each file atomically, ``digest.json`` last. A stale digest is removed first, so a
    folder whose writing was cut short never checks."""
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    (d / DIGEST).unlink(missing_ok=True)
    files = [write_text(d / "config.toml", config.dumps(result.cfg))]
    if extra is not None:
        files.append(write_json(d / "extra.json", dict(extra)))
    write_timeseries(d / "timeseries.npz", result.timeseries, result.summary["seed"])
    files += [d / "timeseries.npz", write_json(d / "summary.json", result.summary)]
    if figures:
        from cosim.outputs import figures as fig

        files += fig.draw_all(result.timeseries, result.summary["r_star"], d / "figures")
    write_digest(d, files)
    return d


def write_outputs(out: str | Path, result: Result, figures: bool = True,
                  also: Callable[[Path], object] | None = None, prefix: str = "cosim-run-") -> Written:
    """The outputs of a finished run: :func:`write_run` into ``out``, then ``also(folder)``
    (e.g. ``run.mcap``); when either raises OSError (disk full, the folder replaced by a
    file), all of it into a fresh folder ``prefix...`` under the system temp dir instead
    (:func:`cosim.outputs.outdir.write_with_fallback`). Where they went, and why."""

    def write(d: Path) -> None:
        write_run(d, result, figures=figures)
        if also is not None:
            also(d)

    return write_with_fallback(Path(out), write, prefix=prefix)


#: the arrays of ``timeseries.npz`` every reader needs (a deployment's partial snapshot has
#: them too), by kind: ``f`` float, ``i`` integer, ``b`` bool; then those it may hold
SERIES = {"t": "f", "positions": "f", "link_sample": "i", "link_i": "i", "link_j": "i", "r_hat": "f",
          "outage_est": "f"}
OPTIONAL_SERIES = {"alive": "b", "spacing": "f", "outage_true": "f", "seed": "i", "link_sought": "b"}


@dataclass(frozen=True)
class RunFolder:
    """A run folder read back and checked by :func:`read_run`: what ``cosim report --html``
    and ``cosim export`` read."""

    path: Path
    summary: dict[str, Any]  #: ``summary.json``
    config_text: str | None  #: ``config.toml`` as written (None: the folder has none)
    config: dict[str, Any] | None  #: the same, parsed


def _bad(path: Path, fault: str) -> ConfigError:
    return ConfigError(f"{str(path)!r} {fault}")


LINK_REFUSED = "is a symbolic link: not followed (a run folder's files are its own)"


class NotOwnFile(OSError):
    """A run folder's entry that is not a regular file of its own (a folder, a FIFO, a device)."""


def open_own(path: str | Path, dir_fd: int | None = None) -> IO[bytes]:
    """``path`` (relative to the folder open as ``dir_fd``, if given) open for reading when it
    is a regular file itself: a symbolic link is never followed (OSError ``ELOOP``), so a
    run folder's link to a file elsewhere (``/etc/passwd``) is never read, and a FIFO or a
    device is refused (:class:`NotOwnFile`) without waiting on it."""
    fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, dir_fd=dir_fd)
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        raise NotOwnFile("is a folder, not a file" if stat.S_ISDIR(mode) else
                         "is not a regular file (a FIFO, a socket or a device)")
    os.set_blocking(fd, True)
    return os.fdopen(fd, "rb")


def why_not_read(e: OSError) -> str:
    """What :func:`open_own` refused, in a few words."""
    if isinstance(e, NotOwnFile):
        return str(e)
    if e.errno == errno.ELOOP:
        return LINK_REFUSED
    if isinstance(e, FileNotFoundError):
        return "is missing"
    return f"cannot be read: {e.strerror or e}"


def _text(path: Path) -> str:
    try:
        with open_own(path) as f:
            data = f.read()
    except OSError as e:
        raise _bad(path, why_not_read(e)) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise _bad(path, "is not text (UTF-8): a binary file?") from None


def _number(v: Any) -> bool:
    """A finite JSON number (not a boolean)."""
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def check_summary(s: Any, path: Path) -> dict[str, Any]:
    """``s``, the contents of ``summary.json`` at ``path``, if it has the shape its readers
    (the report page, the MCAP recording) rely on: an object; ``sim_time_s`` a finite
    number >= 0 (s); ``packets`` an object whose ``*_by_cause`` and ``*_by_reason`` are
    objects; ``faults`` an object whose ``events`` are objects each with a finite time
    ``t`` (s) and whose ``injected`` are objects. Else :class:`ConfigError` naming the
    file and the key."""
    if not isinstance(s, dict):
        raise _bad(path, f"is a JSON {type(s).__name__.replace('dict', 'object')}, not an object (a run's summary)")
    t = s.get("sim_time_s", 0.0)
    if not (_number(t) and t >= 0):
        raise _bad(path, f"has sim_time_s = {json.dumps(t)}: want a finite number of seconds >= 0")
    packets = s.get("packets", {})
    if not isinstance(packets, dict):
        raise _bad(path, f"has packets = {json.dumps(packets)[:80]}: want an object of counters")
    for k, v in packets.items():
        if ("_by_" in k) and not isinstance(v, dict):
            raise _bad(path, f"has packets.{k} = {json.dumps(v)[:80]}: want an object of counters")
    faults = s.get("faults", {})
    if not isinstance(faults, dict):
        raise _bad(path, f"has faults = {json.dumps(faults)[:80]}: want an object")
    for key in ("events", "injected"):
        items = faults.get(key, [])
        if not (isinstance(items, list) and all(isinstance(e, dict) for e in items)):
            raise _bad(path, f"has faults.{key} = {json.dumps(items)[:80]}: want a list of objects")
    for k, e in enumerate(faults.get("events", [])):
        if not _number(e.get("t")):
            raise _bad(path, f"has faults.events[{k}].t = {json.dumps(e.get('t'))}: want a finite number of seconds")
    for k, f in enumerate(faults.get("injected", [])):
        if not isinstance(f.get("effects", {}), dict):
            raise _bad(path, f"has faults.injected[{k}].effects = {json.dumps(f['effects'])[:80]}: want an object")
    return s


def read_run(d: str | Path) -> RunFolder:
    """The run folder ``d``'s ``summary.json`` (checked: :func:`check_summary`) and
    ``config.toml`` (if any; valid TOML), each a regular file of the folder's own (a
    symbolic link is refused, never followed: :func:`open_own`), or :class:`ConfigError` naming the file and
    the fault (a command exits 2 on it: one line, nothing written)."""
    folder = Path(d)
    path = folder / "summary.json"
    try:
        s = json.loads(_text(path))
    except json.JSONDecodeError as e:
        raise _bad(path, f"is not valid JSON: {e}") from None
    summary = check_summary(s, path)
    cfg_path = folder / "config.toml"
    if not os.path.lexists(cfg_path):
        return RunFolder(folder, summary, None, None)
    text = _text(cfg_path)
    try:
        cfg = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise _bad(cfg_path, f"is not valid TOML: {e}") from None
    return RunFolder(folder, summary, text, cfg)


def load_timeseries(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a run's ``timeseries.npz``, checked (:func:`check_timeseries`); a file
    that cannot be read as one (truncated, not an npz, pickled objects, which are never
    loaded, a symbolic link, which is never followed) is :class:`ConfigError` naming it."""
    p = Path(path)
    try:
        f = open_own(p)
    except OSError as e:
        raise _bad(p, why_not_read(e)) from None
    with f:
        try:
            z = np.load(f, allow_pickle=False)
        except ValueError:  # numpy takes what is neither npy nor zip for a pickle, and refuses it
            raise _bad(p, "is not an npz archive (another kind of file)") from None
        except Exception as e:  # a damaged archive: zipfile and numpy's header parser raise many kinds
            raise _bad(p, f"is not an npz archive (truncated?): {e}") from None
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise _bad(p, "is a single array, not an npz archive of a run's time series")
        try:
            with z:
                ts = {k: z[k] for k in z.files}
        except Exception as e:  # a damaged member: zipfile, zlib and numpy's header parser raise many kinds
            why = "holds pickled objects (never loaded)" if "allow_pickle" in str(e) else f"cannot be read: {e}"
            raise _bad(p, why) from None
    return check_timeseries(ts, p)


def check_timeseries(ts: dict[str, np.ndarray], path: Path) -> dict[str, np.ndarray]:
    """``ts`` if it has the arrays of :data:`SERIES` (and of :data:`OPTIONAL_SERIES` it holds)
    of their kinds and consistent shapes: ``t`` (n,), ``positions`` (n, agents, 2), or (n,
    agents, 3) for a team in space, ``alive``
    (n, agents), the link columns all (m,), with ``link_sample`` in [0, n) and ``link_i``,
    ``link_j`` in [0, agents); ``t`` finite. Else :class:`ConfigError` naming the file."""
    missing = [k for k in SERIES if k not in ts]
    if missing:
        raise _bad(path, f"lacks {', '.join(missing)}: not a run's time series")
    for k, kind in {**SERIES, **OPTIONAL_SERIES}.items():
        if k in ts and ts[k].dtype.kind not in {"f": "fiu", "i": "iu", "b": "b"}[kind]:
            raise _bad(path, f"has {k} of type {ts[k].dtype}: want {dict(f='float', i='integer', b='bool')[kind]}")
    t, pos = ts["t"], ts["positions"]
    if t.ndim != 1:
        raise _bad(path, f"has t of shape {t.shape}: want one time per sample")
    if not np.isfinite(t).all():
        raise _bad(path, f"has t holding {t[~np.isfinite(t)][0]}: want finite times (s)")
    n = t.shape[0]
    if pos.ndim != 3 or pos.shape[0] != n or pos.shape[2] not in (2, 3):
        raise _bad(path, f"has positions of shape {pos.shape}: want ({n}, agents, 2), or ({n}, agents, 3) in space")
    agents = pos.shape[1]
    if "alive" in ts and ts["alive"].shape != (n, agents):
        raise _bad(path, f"has alive of shape {ts['alive'].shape}: want ({n}, {agents})")
    cols = [k for k in ("link_sample", "link_i", "link_j", "r_hat", "outage_est", "spacing", "outage_true",
                        "link_sought") if k in ts]
    m = ts["link_sample"].shape
    for k in cols:
        if ts[k].shape != m or len(m) != 1:
            raise _bad(path, f"has {k} of shape {ts[k].shape}: want one value per link row, like link_sample {m}")
    for k, bound in (("link_sample", n), ("link_i", agents), ("link_j", agents)):
        v = ts[k]
        if v.size and (v.min() < 0 or v.max() >= bound):
            raise _bad(path, f"has {k} outside [0, {bound})")
    return ts
