"""A sweep folder's ``report.html`` (``cosim report DIR --html``): the sweep's tables read
here, rendered by :mod:`cosim.outputs.html` (its template ``sweep.html.j2``, its embedded
figures), which knows nothing of sweeps."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from cosim.outputs import html
from cosim.outputs.html import Warn
from cosim.outputs.io import write_text
from cosim.sweep.aggregate import NO_INTERVAL, aggregate_cell, without_interval
from cosim.sweep.figures import caption
from cosim.sweep.plan import read_summary
from cosim.sweep.results import measure_columns


def page(d: Path, res: Any, agg: Sequence[Mapping[str, Any]], metrics: Sequence[str],
         warn: Warn | None = None) -> str:
    """The report page of sweep folder ``d`` (``res``, ``agg``: :func:`cosim.sweep.report`'s;
    ``warn``: told of each figure not embedded)."""
    present = set(measure_columns(res))
    shown = [m for m in metrics if m in present]
    table = [{"axes": [r[a] for a in res.axes], "ok": f"{r['ok']}/{r['runs']}",
              "cells": [aggregate_cell(r, m) for m in shown]} for r in agg]
    plain = any(without_interval(c) for r in table for c in r["cells"])
    try:
        info = json.loads((d / "sweep.json").read_text())
    except (OSError, ValueError):
        info = {}
    info = info if isinstance(info, dict) else {}
    seeds = info.get("seeds")
    seeds = ", ".join(map(str, seeds)) if isinstance(seeds, list) else seeds
    pk = [c for c in (f"packets.{k}" for k in html.PACKET_KEYS) if c in res.columns]
    runs = [{"run": r["run"], "axes": [r[a] for a in res.axes], "seed": r.get("seed", ""),
             "status": r.get("status", ""), "error": r.get("error", ""),
             "packets": [r.get(c, "") for c in pk]} for r in res.rows]
    events = []
    for r in res.rows:
        summary = read_summary(d / "runs" / r["run"])
        for e in (summary or {}).get("faults", {}).get("events", []):
            events.append({"run": r["run"], **e})
    return html.render("sweep.html.j2", title=f"cosim sweep {d.name}", axes=res.axes, metrics=shown, table=table,
                       no_interval=NO_INTERVAL if plain else "", info=info, seeds=seeds,
                       figures=html.figures(d / "figures", lambda stem: caption(stem, res.axes), warn),
                       packet_columns=[c.removeprefix("packets.") for c in pk], runs=runs, events=events)


def write(d: str | Path, res: Any, agg: Sequence[Mapping[str, Any]], metrics: Sequence[str],
          warn: Warn | None = None) -> Path:
    """``d/report.html`` for sweep folder ``d`` (see :func:`page`)."""
    d = Path(d)
    return write_text(d / html.NAME, page(d, res, agg, metrics, warn))
