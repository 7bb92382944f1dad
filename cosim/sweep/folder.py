"""A sweep's folder: which runs it holds (its ``sweep.json``, or for an older sweep its
``results.csv`` and run folders), and whether a plan may run in it: the same sweep (a
resume), or with ``--extend`` one that only adds runs."""

from __future__ import annotations

import json
import os
from pathlib import Path

from cosim.config.errors import ConfigError
from cosim.sweep.plan import SweepPlan, first_link
from cosim.sweep.results import read_results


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


def linked_folder(d: Path) -> str | None:
    """None when sweep folder ``d`` holds no symbolic link (:func:`cosim.sweep.plan.first_link`),
    else the one line saying which (a run folder replaced by a link to another folder would
    be read and written through; so would ``figures/``)."""
    link = first_link(d)
    if link is None:
        return None
    return (f"sweep folder {d} holds a symbolic link, {link.relative_to(d)} (to {os.readlink(link)}): a sweep "
            f"reads and writes only its own files, never through a link")


def check_folder(plan: SweepPlan, extend: bool = False) -> str | None:
    """None when the sweep ``plan`` may write into its folder: missing or empty, or
    holding this same sweep (the same runs: a resume), or with ``extend`` a sweep
    all of whose runs are in ``plan`` (more seeds or grid values: they are kept), and
    holding no symbolic link (:func:`cosim.sweep.plan.first_link`: a run folder replaced by a
    link to another folder would be written through). Otherwise why not, in one line saying
    what to do instead."""
    from cosim.outputs.outdir import contents

    d = plan.out
    if d.exists() and not d.is_dir():
        return f"sweep folder {d} exists and is not a folder"
    if not contents(d):
        return None
    refused = linked_folder(d)
    if refused is not None:
        return f"{refused}: remove it (a run it held is run again) or choose another --out"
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
