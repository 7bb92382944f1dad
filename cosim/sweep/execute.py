"""Running a plan: local worker processes (which die with the sweep) or a Dask cluster; one run per task, its folder written, failures and crashes recorded, Ctrl-C and resume."""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Mapping
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.outputs.io import write_text
from cosim.sweep.grid import Cfg
from cosim.sweep.measures import extra_measures
from cosim.sweep.plan import SweepPlan, SweepRun, is_complete, linked, run_state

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
    """Run one task in a worker: ``{"name", "cfg", "dir" (or None), "figures"}``.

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
    try:
        if d is not None:
            _check_own(d)
            d.mkdir(parents=True, exist_ok=True)
            (d / "error.txt").unlink(missing_ok=True)
            write_text(d / ".started", f"{os.getpid()}\n")
        sim = Simulation(task["cfg"])
        try:
            result = sim.run()
        finally:
            sim.close()
        extra = extra_measures(result.timeseries)
        status = "ok" if result.summary.get("complete") else "interrupted"
        out: dict[str, Any] = {"name": name, "status": status, "error": None}
        if d is not None:
            _check_own(d)
            write_run_folder(d, result.cfg, result.summary, result.timeseries, extra, task.get("figures", False))
        else:
            out.update(summary=result.summary, timeseries=result.timeseries, extra=extra)
    except Exception:  # the run failed, or its folder cannot be written (a full disk): recorded, the sweep goes on
        tb = traceback.format_exc()
        if d is not None:
            _note_error(d, tb)
        out = {"name": name, "status": "failed", "error": tb}
    out["wall_s"] = time.perf_counter() - t0
    return out


class LinkedRunFolder(OSError):
    """A run's folder (or its ``runs/``, or its ``figures/``) turned into a symbolic link: never written through."""


def _check_own(d: Path) -> None:
    """Raise :class:`LinkedRunFolder` when run folder ``d`` (``SWEEP/runs/NAME``), its
    ``figures/`` or ``runs/`` is a symbolic link (:func:`cosim.sweep.plan.linked`), which
    the sweep refuses before it starts and which may have been made since."""
    link = linked(d.parent.parent, d / "figures")
    if link is not None:
        raise LinkedRunFolder(f"{link} is a symbolic link (to {os.readlink(link)}): not written through")


def _note_error(d: Path, text: str) -> None:
    """``d/error.txt`` holding ``text``, if it can be written (on a full disk it cannot:
    the outcome carries the error to results.csv all the same; nor through a link)."""
    try:
        _check_own(d)
        d.mkdir(parents=True, exist_ok=True)
        write_text(d / "error.txt", text)
        (d / ".started").unlink(missing_ok=True)
    except OSError:
        pass


def write_run_folder(d: Path, cfg: Cfg, summary: dict[str, Any], ts: dict[str, Any],
                     extra: Mapping[str, Any], figures: bool) -> None:
    """Write a run folder (``cosim run``'s files, plus ``extra.json``); digest.json last."""
    from cosim.outputs.run_folder import write_run
    from cosim.sim.kernel import Result

    write_run(d, Result(cfg, summary, ts), figures=figures, extra=extra)
    (d / "error.txt").unlink(missing_ok=True)
    (d / ".started").unlink(missing_ok=True)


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


def _crash(plan: SweepPlan, spec: SweepRun, msg: str) -> Outcome:
    _note_error(plan.run_dir(spec), f"crashed: {msg}\n")
    return Outcome(spec.name, "crashed", msg)


def run_plan(
    plan: SweepPlan,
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
    if scheduler is not None:
        _run_dask(plan, todo, scheduler, figures, stats, on_outcome)
    elif executor is not None:
        _run_executor(plan, todo, executor, figures, stats, on_outcome)
    else:
        _run_local(plan, todo, jobs or os.cpu_count() or 1, figures, stats, on_outcome)
    return stats


def _task(plan: SweepPlan, spec: SweepRun, figures: bool, write: bool) -> dict[str, Any]:
    return {"name": spec.name, "cfg": spec.cfg, "dir": str(plan.run_dir(spec)) if write else None,
            "figures": figures}


def _outcome(res: dict[str, Any]) -> Outcome:
    return Outcome(res["name"], res["status"], res.get("error"), float(res.get("wall_s", 0.0)))


def _run_executor(plan: SweepPlan, todo: list[SweepRun], ex: Executor, figures: bool,
                  stats: Stats, on_outcome: OnOutcome | None) -> None:
    futs = {ex.submit(execute, _task(plan, s, figures, True)): s for s in todo}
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


def _run_local(plan: SweepPlan, todo: list[SweepRun], jobs: int, figures: bool,
               stats: Stats, on_outcome: OnOutcome | None) -> None:
    """Local processes. When a worker dies the pool breaks and every unfinished run
    fails with it: runs that had not started go back in the queue; of those that
    had started (their ``.started`` marker), a lone one is the culprit and is
    recorded ``crashed``, several are re-run one at a time to find it."""
    ctx = multiprocessing.get_context("spawn")  # no fork of a process with threads
    queue = list(todo)
    quarantine: list[SweepRun] = []
    blank_breaks = 0
    while queue or quarantine:
        isolated = bool(quarantine)
        if isolated:
            batch = [quarantine.pop(0)]
        else:
            batch, queue = queue, []
        for spec in batch:
            (plan.run_dir(spec) / ".started").unlink(missing_ok=True)
        futs, handled, broken = _pool(ctx, plan, batch, jobs, figures, stats, on_outcome)
        if not broken:
            continue
        suspects, again = _unfinished(plan, futs, handled, stats, on_outcome)
        queue += again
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


Futures = dict[Future[dict[str, Any]], SweepRun]


def _pool(ctx: Any, plan: SweepPlan, batch: list[SweepRun], jobs: int, figures: bool, stats: Stats,
          on_outcome: OnOutcome | None) -> tuple[Futures, set[str], bool]:
    """Run ``batch`` on a pool of ``jobs`` spawned workers, recording each outcome: the
    futures, the names handled, and whether the pool broke (a worker died)."""
    handled: set[str] = set()
    broken = False
    stop = ctx.Event()
    ex = ProcessPoolExecutor(max_workers=max(1, min(jobs, len(batch))), mp_context=ctx,
                             initializer=_init_worker, initargs=(stop, os.getpid()))
    try:
        futs: Futures = {ex.submit(execute, _task(plan, s, figures, True)): s for s in batch}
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
    return futs, handled, broken


def _unfinished(plan: SweepPlan, futs: Futures, handled: set[str], stats: Stats,
                on_outcome: OnOutcome | None) -> tuple[list[SweepRun], list[SweepRun]]:
    """After a pool broke, the runs not yet handled: those that finished are recorded;
    the ones that had started are the suspects, the others go back in the queue."""
    suspects: list[SweepRun] = []
    again: list[SweepRun] = []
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
            again.append(spec)
    return suspects, again


def _run_dask(plan: SweepPlan, todo: list[SweepRun], address: str, figures: bool,
              stats: Stats, on_outcome: OnOutcome | None) -> None:
    """On a Dask cluster: the workers simulate and return the results; this
    process writes the folders (workers need no shared file system). A worker
    that dies is retried by Dask, then the run fails with KilledWorker: crashed."""
    from distributed import Client

    with Client(address, set_as_default=False) as client:
        ex = client.get_executor(pure=False)
        futs = {ex.submit(execute, _task(plan, s, False, False)): s for s in todo}
        try:
            for f in as_completed(futs):
                spec = futs[f]
                d = plan.run_dir(spec)
                try:
                    res = f.result()
                except Exception as e:  # KilledWorker, a lost connection
                    _record(stats, _crash(plan, spec, f"{type(e).__name__}: {e}"), on_outcome)
                    continue
                if res["status"] == "failed":
                    _note_error(d, res["error"])
                else:
                    try:
                        _check_own(d)
                        write_run_folder(d, spec.cfg, res["summary"], res["timeseries"], res["extra"], figures)
                    except OSError:  # a full disk, a link: failed, like a worker's run that cannot be written
                        res = {**res, "status": "failed", "error": traceback.format_exc()}
                        _note_error(d, res["error"])
                _record(stats, _outcome(res), on_outcome)
        except KeyboardInterrupt:
            for f in futs:
                f.cancel()
            stats.interrupted = True
            raise
