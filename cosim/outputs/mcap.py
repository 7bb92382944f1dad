"""``run.mcap``: a run as an MCAP recording that opens in Foxglove with no setup.

The channels are those of :mod:`cosim.outputs.foxglove` (``/tf``, ``/scene``, ``/links``
every sample; ``/faults`` at each fault event, in a run that had one; ``/packets`` once,
with the final counters at the end of the run), stamped with simulated time. ``config.toml`` and ``summary.json``
are attached, and a metadata record ``cosim`` holds the seed, r* and whether the run
completed. Written with foxglove-sdk's MCAP writer (the ``viz`` extra), atomically.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

import numpy.typing as npt

from cosim.outputs.io import atomic_write

NAME = "run.mcap"


def write(path: str | Path, ts: Mapping[str, npt.NDArray[Any]], summary: Mapping[str, Any],
          config_text: str | None = None) -> Path:
    """Write the recording of a run (its time series, summary and configuration text) to ``path``."""
    import foxglove
    from foxglove.mcap import MCAPWriteOptions

    from cosim.outputs.foxglove import Topics, ns, samples_of

    ctx = foxglove.Context()  # this file's own: nothing else logs into it
    events = sorted(summary.get("faults", {}).get("events", []), key=lambda e: float(e["t"]))
    topics = Topics(ctx, faults=bool(events))
    t_end = float(summary.get("sim_time_s", ts["t"][-1] if len(ts["t"]) else 0.0))

    def body(f: IO[bytes]) -> None:
        with foxglove.open_mcap(f, context=ctx, writer_options=MCAPWriteOptions(profile="")) as w:
            k = 0
            for s in samples_of(ts):
                while k < len(events) and float(events[k]["t"]) <= s.t:
                    topics.fault(events[k])
                    k += 1
                topics.sample(s)
            for e in events[k:]:
                topics.fault(e)
            if "packets" in summary:
                topics.packet_counters(t_end, summary["packets"])
            stamp = ns(t_end)
            if config_text is not None:
                w.attach(log_time=0, create_time=0, name="config.toml", media_type="application/toml",
                         data=config_text.encode())
            w.attach(log_time=stamp, create_time=stamp, name="summary.json", media_type="application/json",
                     data=json.dumps(summary, indent=2, sort_keys=True).encode())
            w.write_metadata("cosim", {k: json.dumps(summary.get(k)) for k in ("seed", "r_star", "complete",
                                                                                  "sim_time_s", "n_agents")})
        topics.close()

    return atomic_write(path, body)


def write_folder(run_dir: str | Path) -> Path:
    """``run_dir/run.mcap`` from the run folder's ``timeseries.npz``, ``summary.json`` and
    ``config.toml`` (``cosim export RUN --mcap``), read and checked by
    :func:`cosim.outputs.run_folder.read_run` and :func:`~cosim.outputs.run_folder.load_timeseries`."""
    from cosim.outputs.run_folder import load_timeseries, read_run

    d = Path(run_dir)
    run = read_run(d)  # both checked (ConfigError naming a tampered file) before anything is written
    ts = load_timeseries(d / "timeseries.npz")
    return write(d / NAME, ts, run.summary, run.config_text)
