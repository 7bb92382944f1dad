"""Sweeps: one configuration run over a grid of keys and a range of seeds.

A sweep is a :class:`SweepPlan`: every combination of the grid's axis values (each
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

Local worker processes die with the sweep's process, even when it is killed with
SIGKILL (:func:`_die_with_parent`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from cosim.sweep.aggregate import (  # noqa: F401
    NO_INTERVAL,
    aggregate,
    aggregate_cell,
    interval_text,
    point_order,
    t_ci95,
    without_interval,
    write_aggregate,
)
from cosim.sweep.execute import (  # noqa: F401
    PR_SET_PDEATHSIG,
    WATCH_PERIOD_S,
    OnOutcome,
    Outcome,
    Stats,
    execute,
    run_plan,
    write_run_folder,
)
from cosim.sweep.figures import caption as figure_caption  # noqa: F401
from cosim.sweep.figures import draw_figures
from cosim.sweep.folder import check_folder, linked_folder, recorded_runs  # noqa: F401
from cosim.sweep.grid import (  # noqa: F401
    SWEEP_KEYS,
    Axis,
    Cfg,
    axes_from_table,
    check_sweep_table,
    format_value,
    merge_axes,
    parse_grid,
)
from cosim.sweep.measures import (  # noqa: F401
    DEFAULT_METRICS,
    MEASURE_FAMILIES,
    MEASURES,
    check_metrics,
    extra_measures,
    outage_lag,
)
from cosim.sweep.plan import (  # noqa: F401
    RUN_FILES,
    SweepPlan,
    SweepRun,
    is_complete,
    make_plan,
    plan_json,
    read_summary,
    run_name,
    run_state,
)
from cosim.sweep.results import (  # noqa: F401
    AFTER_AXES,
    FIXED_COLUMNS,
    NOT_MEASURES,
    STATUSES,
    Results,
    collect,
    flatten_summary,
    measure_columns,
    read_results,
    read_row,
    results_columns,
    to_csv,
    write_results,
)


def report(out: str | Path, metrics: Sequence[str] = DEFAULT_METRICS, figures: bool = True
           ) -> tuple[Results, list[str], list[dict[str, Any]], list[Path]]:
    """From ``out/results.csv`` alone: write ``out/aggregate.csv`` and redraw ``out/figures``."""
    d = Path(out)
    res = read_results(d / "results.csv")
    cols, agg = write_aggregate(d / "aggregate.csv", res)
    files = draw_figures(res, agg, d / "figures", metrics) if figures else []
    return res, cols, agg, files
