"""What a run writes into its folder, each file atomically.

* ``config.toml``: the resolved configuration, seed included (reproduces the run);
* ``summary.json``: the measures (SPEC 4) and packet counters;
* ``timeseries.npz``: the time series (see :mod:`cosim.recorder`);
* ``figures/``: formation.png, estimates.png, outage.png.
"""

from __future__ import annotations

import io
import time
from pathlib import Path
from typing import Any

import numpy as np

from cosim import config
from cosim.io import atomic_write, write_json, write_text
from cosim.kernel import Result


def fresh_dir(root: str | Path = "runs") -> Path:
    """A new folder under ``root`` named by the time (and a counter if taken)."""
    base = Path(root) / time.strftime("%Y%m%d-%H%M%S")
    p, k = base, 1
    while p.exists():
        k += 1
        p = base.with_name(f"{base.name}-{k}")
    p.mkdir(parents=True)
    return p


def write_timeseries(path: Path, ts: dict[str, Any], seed: int) -> None:
    buf = io.BytesIO()
    np.savez_compressed(buf, seed=np.int64(seed), **ts)
    atomic_write(path, lambda f: f.write(buf.getvalue()))


def write_run(out: str | Path, result: Result, figures: bool = True) -> Path:
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    write_text(d / "config.toml", config.dumps(result.cfg))
    write_timeseries(d / "timeseries.npz", result.timeseries, result.summary["seed"])
    write_json(d / "summary.json", result.summary)
    if figures:
        from cosim import figures as fig

        fig.draw_all(result.timeseries, result.summary["r_star"], d / "figures")
    return d


def load_timeseries(path: str | Path) -> dict[str, np.ndarray]:
    with np.load(Path(path)) as z:
        return {k: z[k] for k in z.files}
