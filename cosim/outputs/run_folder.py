"""What a run writes into its folder, each file atomically.

* ``config.toml``: the resolved configuration, seed included (reproduces the run);
* ``summary.json``: the measures (SPEC 4) and packet counters;
* ``timeseries.npz``: the time series (see :mod:`cosim.sim.recorder`);
* ``figures/``: formation.png, estimates.png, outage.png;
* ``digest.json``, written last: the SHA-256 of every file above (and of
  ``extra.json`` in a sweep's run), so a truncated or altered file is caught
  (:func:`cosim.outputs.io.check_digest`).

:func:`write_outputs` is how every command that runs a scenario (``cosim run``,
``cosim deploy``, ``cosim coordinator``) writes them at its end: into its folder, or
into a fallback folder when they cannot be written there (a full disk).
"""

from __future__ import annotations

import io
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from cosim import config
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


def load_timeseries(path: str | Path) -> dict[str, np.ndarray]:
    with np.load(Path(path)) as z:
        return {k: z[k] for k in z.files}
