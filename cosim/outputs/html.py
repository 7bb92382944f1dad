"""``report.html``: one self-contained page for a run folder or a sweep folder
(``cosim report DIR --html``), rendered from the Jinja2 templates in ``cosim/outputs/templates``
(autoescaped), with every figure embedded as a base64 PNG: nothing else is loaded.

A run: the summary table, the configuration, the figures, the packet accounting and the
fault events. A sweep: the aggregate table, the sweep's settings, its figures, each run's
status and packet counters, and the fault events of its runs. Needs the ``viz`` extra
(``jinja2``).
"""

from __future__ import annotations

import base64
import json
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from cosim.outputs.io import write_text

NAME = "report.html"
#: figures shown first, in this order (then the others by name)
FIRST = ("formation", "estimates", "outage")
PACKET_KEYS = ("sent", "delivered", "lost", "rejected", "in_flight")


def is_run_folder(d: Path) -> bool:
    """A run's folder (``summary.json``), not a sweep's (``results.csv``)."""
    return (d / "summary.json").is_file() and not (d / "results.csv").exists()


def fmt(v: Any) -> str:
    """A value for a table cell: floats to 4 significant digits, None as a dash."""
    if v is None or v == "":
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else str(v)
    if isinstance(v, list | dict):
        return json.dumps(v)
    return str(v)


def figures(folder: Path, caption: Callable[[str], str | None]) -> list[dict[str, str]]:
    """Every PNG in ``folder`` as ``{name, caption, src}`` (``name`` the file's, ``src`` a data
    URI), the run's main figures first; ``caption(stem)`` says what it shows (else the stem,
    its ``__`` read as ``·``)."""
    files = sorted(folder.glob("*.png"), key=lambda p: (FIRST.index(p.stem) if p.stem in FIRST else len(FIRST), p.name))
    return [{"name": p.name, "caption": caption(p.stem) or p.stem.replace("__", " · "),
             "src": "data:image/png;base64," + base64.b64encode(p.read_bytes()).decode("ascii")} for p in files]


def _env() -> Any:
    import jinja2

    env = jinja2.Environment(loader=jinja2.PackageLoader("cosim.outputs", "templates"), autoescape=True,
                             undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    env.filters["fmt"] = fmt
    return env


def render(template: str, **context: Any) -> str:
    """The page of ``template`` (a file of ``cosim/outputs/templates``) with ``context``."""
    return str(_env().get_template(template).render(**context))


def packet_rows(p: Mapping[str, Any]) -> list[tuple[str, Any, int]]:
    """(label, count, depth) rows of a run's ``packets``: each total then its parts by cause or reason."""
    rows: list[tuple[str, Any, int]] = []
    for k in ("sent", "duplicated", "delivered", "lost", "rejected", "in_flight", "late", "foreign"):
        if k not in p:
            continue
        rows.append((k, p[k], 0))
        parts = p.get(f"{k}_by_cause" if k == "lost" else f"{k}_by_reason", {})
        rows += [(c, n, 1) for c, n in sorted(parts.items()) if n]
    return rows


def balance(p: Mapping[str, Any]) -> dict[str, Any] | None:
    """Both sides of ``sent + duplicated = delivered + lost + rejected + in_flight`` (None if a count is missing)."""
    try:
        left = int(p["sent"]) + int(p.get("duplicated", 0))
        right = int(p["delivered"]) + int(p["lost"]) + int(p["rejected"]) + int(p["in_flight"])
    except (KeyError, TypeError, ValueError):
        return None
    return {"left": left, "right": right, "holds": left == right}


def config_sections(cfg: Mapping[str, Any]) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The configuration (parsed ``config.toml``) as tables (section, rows of key and value)
    and its ``[[faults]]`` list (its tables only)."""
    sections = [{"name": k, "rows": [(kk, fmt(vv)) for kk, vv in v.items()]}
                for k, v in cfg.items() if isinstance(v, dict)]
    faults = cfg.get("faults", [])
    return sections, [f for f in faults if isinstance(f, dict)] if isinstance(faults, list) else []


def run_page(d: Path) -> str:
    """The report page of run folder ``d``."""
    from cosim.outputs.figures import CAPTIONS
    from cosim.outputs.run_folder import read_run

    run = read_run(d)  # checked: ConfigError naming a tampered file
    s = run.summary
    sections, faults_cfg = config_sections(run.config) if run.config is not None else ([], [])
    scalars = [(k, v) for k, v in sorted(s.items()) if not isinstance(v, dict | list)]
    p = s.get("packets", {})
    f = s.get("faults", {})
    return render("run.html.j2", title=f"cosim run {d.name}", s=s, scalars=scalars, sections=sections,
                  faults_cfg=faults_cfg, figures=figures(d / "figures", CAPTIONS.get), packets=packet_rows(p),
                  balance=balance(p), injected=f.get("injected", []), events=f.get("events", []))


def write_run(d: str | Path) -> Path:
    """``d/report.html`` for run folder ``d``."""
    d = Path(d)
    return write_text(d / NAME, run_page(d))


def sweep_page(d: Path, res: Any, agg: Sequence[Mapping[str, Any]], metrics: Sequence[str]) -> str:
    """The report page of sweep folder ``d`` (``res``, ``agg``: :func:`cosim.sweep.report`'s)."""
    from cosim import sweep

    present = set(sweep.measure_columns(res))
    shown = [m for m in metrics if m in present]
    table = [{"axes": [r[a] for a in res.axes], "ok": f"{r['ok']}/{r['runs']}",
              "cells": [sweep.aggregate_cell(r, m) for m in shown]} for r in agg]
    plain = any(sweep.without_interval(c) for r in table for c in r["cells"])
    try:
        info = json.loads((d / "sweep.json").read_text())
    except (OSError, ValueError):
        info = {}
    info = info if isinstance(info, dict) else {}
    seeds = info.get("seeds")
    seeds = ", ".join(map(str, seeds)) if isinstance(seeds, list) else seeds
    pk = [c for c in (f"packets.{k}" for k in PACKET_KEYS) if c in res.columns]
    runs = [{"run": r["run"], "axes": [r[a] for a in res.axes], "seed": r.get("seed", ""),
             "status": r.get("status", ""), "error": r.get("error", ""),
             "packets": [r.get(c, "") for c in pk]} for r in res.rows]
    events = []
    for r in res.rows:
        summary = sweep.read_summary(d / "runs" / r["run"])
        for e in (summary or {}).get("faults", {}).get("events", []):
            events.append({"run": r["run"], **e})
    return render("sweep.html.j2", title=f"cosim sweep {d.name}", axes=res.axes, metrics=shown, table=table,
                  no_interval=sweep.NO_INTERVAL if plain else "", info=info, seeds=seeds,
                  figures=figures(d / "figures", lambda stem: sweep.figure_caption(stem, res.axes)),
                  packet_columns=[c.removeprefix("packets.") for c in pk], runs=runs, events=events)


def write_sweep(d: str | Path, res: Any, agg: Sequence[Mapping[str, Any]], metrics: Sequence[str]) -> Path:
    """``d/report.html`` for sweep folder ``d``."""
    d = Path(d)
    return write_text(d / NAME, sweep_page(d, res, agg, metrics))
