"""``cosim run [CONFIG] --set section.key=value ... --seed N --out DIR [--force]``.

Before anything runs, the output folder is claimed (:func:`cosim.outputs.outdir.claim`):
created if missing, checked writable, locked for the whole run (a second run into
it is refused), and refused when it holds something other than this run's own
earlier outputs (its ``config.toml`` the same resolved configuration) unless
``--force``; the configuration is checked and the simulation built before that, so that
a refusal leaves nothing behind. SIGINT and SIGTERM end the ticks, never the making of
the result or the writing (:mod:`cosim.cli.signals`). Exit codes: :mod:`cosim.cli.errors`.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cosim import config
from cosim.cli import errors, viz

if TYPE_CHECKING:
    from cosim.cli.signals import RunSignals
    from cosim.outputs.outdir import Claim, Written
    from cosim.sim.kernel import Simulation
    from cosim.sim.pacing import Pacer


def add_config_arguments(p: argparse.ArgumentParser) -> None:
    """The flags every command that takes a configuration shares."""
    p.add_argument("config", nargs="?", metavar="CONFIG", help="TOML configuration (default: the paper's scenario)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override one key (repeatable); the value is read as TOML, else as a string "
                        "(no quotes needed: --set esc.j_source=packets)")
    p.add_argument("--seed", type=int, default=None, help="the run's seed (overrides run.seed)")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_config_arguments(p)
    p.add_argument("--out", default=None, help="output folder (default: a fresh folder under runs/)")
    p.add_argument("--force", action="store_true",
                   help="write into --out even when it holds other outputs (they are overwritten)")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no table")
    p.add_argument("--no-figures", action="store_true", help="do not draw the figures")
    p.add_argument("--realtime", nargs="?", type=float, const=1.0, default=None, metavar="FACTOR",
                   help="pace simulated time at FACTOR times the wall clock (default 1: real time)")
    viz.add_arguments(p)


def load_config(args: argparse.Namespace) -> dict[str, dict[str, Any]]:
    """The resolved and checked configuration of a command's flags, or
    :class:`~cosim.config.ConfigError` (the command exits 2 with nothing run)."""
    from cosim.config import build

    cfg = config.load(args.config, args.sets, args.seed)
    build.validate(cfg)
    if config.spec(cfg).execution.transport == "zenoh":
        from cosim.net.zenoh_transport import check_environment

        check_environment()
    return cfg


def announce(args: argparse.Namespace, cfg: dict[str, dict[str, Any]], processes: int = 1) -> None:
    """Check that the run fits in memory on ``processes`` processes, then print each of
    the configuration's warnings once and, for a large run, its estimate (stderr)."""
    from cosim.config import budget

    prog = f"cosim {getattr(args, 'command', 'run')}"
    est = budget.check(cfg, processes)
    for w in dict.fromkeys(config.warnings_for(cfg)):
        errors.warning(prog, w)
    if est.large:
        errors.note(prog, f"a large run: {est.describe()}")


def same_run(cfg: dict[str, dict[str, Any]]) -> Callable[[Path], str | None]:
    """A :data:`cosim.outputs.outdir.Check`: a folder holds this run's own outputs when its
    ``config.toml`` is the same resolved configuration (seed included), so that
    rewriting it reproduces what it held."""
    import tomllib

    want = tomllib.loads(config.dumps(cfg))

    def check(d: Path) -> str | None:
        try:
            have = tomllib.loads((d / "config.toml").read_text())
        except FileNotFoundError:
            why = "holds other files and no config.toml"
        except (OSError, ValueError):
            why = "holds an unreadable config.toml"
        else:
            if have == want:
                return None
            why = "holds the outputs of another configuration"
        return f"output folder {d} is not empty: it {why}; choose another --out, or --force to overwrite it"

    return check


def claim_out(args: argparse.Namespace, cfg: dict[str, dict[str, Any]]) -> Claim:
    """Claim ``--out`` (or a fresh folder under runs/) for this run; raise
    :class:`cosim.outputs.outdir.OutDirRefused` with the reason."""
    from cosim.outputs import outdir
    from cosim.outputs.run_folder import fresh_dir

    if args.out:
        return outdir.claim(args.out, same_run(cfg), force=args.force)
    try:
        d = fresh_dir()
    except OSError as e:
        raise outdir.OutDirRefused(f"cannot create an output folder under runs/: {e.strerror or e}") from None
    return outdir.claim(d, new=True)


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from cosim.cli.signals import RunSignals, name
    from cosim.model.components import ComponentError
    from cosim.net.zenoh_transport import TransportError
    from cosim.net.zsession import SessionError
    from cosim.outputs import outdir
    from cosim.sim.kernel import Simulation

    cfg = load_config(args)
    pacer = make_pacer(args.realtime, config.spec(cfg).time.dt, "cosim run")
    announce(args, cfg)
    if viz.refused(args, Console(stderr=True), "cosim run"):
        return errors.BAD_INPUT
    try:  # before the folder is claimed: what only building the run can refuse refuses it with nothing made
        sim = Simulation(cfg)
    except ComponentError as e:  # user code failed as the agents were built: nothing run
        return errors.fail("cosim run", e, errors.FAILED)
    except (SessionError, TransportError) as e:
        return errors.fail("cosim run", str(e), errors.MIDDLEWARE)
    with contextlib.closing(sim):
        try:
            lock = claim_out(args, cfg)
        except outdir.OutDirRefused as e:
            return errors.fail("cosim run", e)
        with RunSignals() as sig, lock:
            try:
                result = _simulate(sim, args, sig, pacer, lock)
            except KeyboardInterrupt:
                lock.release(undo=not outdir.contents(lock.path))
                return errors.fail("cosim run", BEFORE, sig.code or errors.INTERRUPTED)
            except (SessionError, TransportError) as e:
                lock.release(undo=not outdir.contents(lock.path))
                return errors.fail("cosim run", str(e), errors.MIDDLEWARE)
            except config.ConfigError:  # refused once claimed (a busy --live-port): nothing written
                lock.release(undo=not outdir.contents(lock.path))
                raise
            written = _write(lock.path, result, args)
    if written.path is not None and not args.quiet:
        print_table(result.summary, written.path, Console())
    if written.error is not None:
        return errors.fail("cosim run", written.message(lock.path), errors.FAILED)
    if "error" in result.summary:  # a component failed: what was done is written, complete: false
        return errors.fail("cosim run", result.summary["error"], errors.FAILED)
    if not result.summary["complete"]:
        return sig.code or errors.INTERRUPTED
    if sig.signum is not None:  # it came after the last tick: nothing was lost
        errors.note("cosim run", f"{name(sig.signum)} came after the last tick: the run is complete and written")
    return errors.OK


#: what ``cosim run`` says when a signal stops it before its first tick
BEFORE = "stopped before the run started: nothing was run or written"


def make_pacer(factor: float | None, dt: float, prog: str) -> Pacer | None:
    """The pacer of ``--realtime FACTOR`` (None without the flag), which warns once, early
    in the run, when the run is too slow to keep that pace; a bad factor is bad input."""
    from cosim.sim.pacing import HEADROOM, SPIN_S, Pacer

    if factor is None:
        return None

    def slow(rtf: float) -> None:
        errors.warning(prog, f"this run computes at {rtf:.2f} times real time unpaced, below {HEADROOM:g} x "
                             f"--realtime {factor:g}: it will fall behind the wall clock (see summary realtime)")

    try:
        return Pacer(dt, factor, on_slow=slow, spin_s=SPIN_S)
    except ValueError as e:  # the pacer's own check of the factor
        raise config.ConfigError(str(e)) from None


def _simulate(sim: Simulation, args: argparse.Namespace, sig: RunSignals, pacer: Pacer | None,
              lock: Claim) -> Any:
    """The run of ``sim``: a signal during the set-up (compiling, the live view's wait)
    raises KeyboardInterrupt, nothing run; one during the ticks ends them, the result as
    it stands (:mod:`cosim.cli.signals`); none can interrupt the making of the result."""
    import functools

    from rich.console import Console

    from cosim.cli.compiling import Compiling
    from cosim.outputs import outdir

    err = Console(stderr=True)

    def before(why: str) -> None:  # the watchdog's, during the set-up: nothing to write
        lock.release(undo=not outdir.contents(lock.path))
        errors.error("cosim run", f"{why}: {BEFORE}")

    with contextlib.ExitStack() as stack:
        with sig.armed(on_stuck=before):
            with Compiling("cosim run", err, quiet=args.quiet) as shown:
                sim.warm_up(shown)  # numba's cache, or compiling: not the run's wall time
            feed = stack.enter_context(viz.live_run(args, err, sim))
        if sig.received:  # taken by the warm-up's own run: still before this one
            raise KeyboardInterrupt
        ticks = functools.partial(sig.armed, on_stop=sim.user.halt,
                                  on_stuck=lambda why: _left(why, sim, lock.path))
        if args.quiet:
            return sim.run(feed, pace=pacer, interruptible=ticks)
        return _run_with_progress(sim, err, feed, pacer, ticks)


def _left(why: str, sim: Any, out: Path) -> None:
    """What the watchdog does when user code holds the run past a signal (another thread):
    the result as it stands, from memory (no figures), and one line saying so."""
    from cosim.outputs.run_folder import write_outputs

    held = sim.user.describe()
    sim.complete = False
    result = sim.result()
    written = write_outputs(out, result, figures=False)
    what = f"the outputs up to t = {result.summary['sim_time_s']:.6g} s"
    where = (f"{what} written to {written.path} (complete: false, no figures)" if written.error is None
             else written.message(out, what))
    errors.error("cosim run", f"{why}{f' ({held})' if held else ''}: left at once; {where}")


def _write(out: Path, result: Any, args: argparse.Namespace) -> Written:
    from rich.console import Console

    from cosim.outputs.run_folder import write_outputs

    return write_outputs(out, result, figures=not args.no_figures,
                         also=lambda d: viz.write_files(d, args, Console(stderr=True), result))


def _run_with_progress(sim: Any, console: Any, also: Any = None, pace: Pacer | None = None,
                       interruptible: Any = None) -> Any:
    """The run with a progress bar on a terminal; elsewhere (a pipe, a log) one plain
    line after the first chunk of ticks and one per tenth of the horizon. ``also``: a
    second progress callback (the live view's); ``interruptible``: as :meth:`Simulation.run`'s."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from cosim.outputs.live import chain

    dt = sim.dt
    if not console.is_terminal:
        shown = [-1]

        def line(tick: int, total: int, wall: float) -> None:
            tenth = 10 * tick // total
            if tenth > shown[0]:
                shown[0] = tenth
                console.print(f"cosim run: {tick * dt:.2f} / {total * dt:.2f} s simulated, "
                              f"{wall:.1f} s wall", soft_wrap=True, highlight=False)

        return sim.run(chain(line, also), pace=pace, interruptible=interruptible)
    with Progress(
        TextColumn("[bold]cosim run[/]"),
        BarColumn(),
        TextColumn("{task.fields[simt]:>7.2f} / {task.fields[horizon]:.2f} s sim"),
        TextColumn("RTF {task.fields[rtf]:>6.2f}"),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    ) as bar:
        task = bar.add_task("run", total=sim.total_ticks, simt=0.0, horizon=sim.total_ticks * dt, rtf=0.0)

        def progress(tick: int, total: int, wall: float) -> None:
            bar.update(task, completed=tick, simt=tick * dt, rtf=(tick * dt / wall) if wall > 0 else 0.0)

        return sim.run(chain(progress, also), pace=pace, interruptible=interruptible)


def _fmt(v: Any) -> str:
    if v is None:
        return "never" if v is None else ""
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def medium_rows(m: dict[str, Any] | None) -> list[tuple[str, str]]:
    """The table's rows of the ``medium`` section (none without a MAC or shadowing)."""
    if m is None:
        return []
    rows = []
    if m["mac"] == "ns3":
        rows.append(("ns-3: frames offered / on the air / received, busy (s)",
                     f"{m['ns3_frames']} / {m['ns3_transmissions']} / {m['ns3_receptions']}, {_fmt(m['ns3_busy_s'])}"))
    elif m["mac"] != "none":
        ov = m["frames_overlapped"]
        rows += [(f"MAC {m['mac']}: airtime (s) / busy fraction", f"{_fmt(m['airtime_s'])} / {_fmt(m['busy_fraction'])}"),
                 ("frames offered / sent / queue-dropped", f"{m['frames_offered']} / {m['frames_sent']} / "
                                                           f"{m['frames_queue_dropped']}"),
                 ("frames overlapped: sensed / hidden / slot", f"{ov['sensed']} / {ov['hidden']} / {ov['slot']}"),
                 ("MAC delay mean / max (ms)", f"{_fmt(m['mac_delay_mean_ms'])} / {_fmt(m['mac_delay_max_ms'])}")]
    if m["shadowing_db"] > 0:
        rows.append((f"outage faced (shadowing {m['shadowing_db']:g} dB)", _fmt(m["outage_faced"])))
    return rows


def tuning_rows(t: dict[str, Any] | None) -> list[tuple[str, str]]:
    """The table's rows of the ``tuning`` section: the estimator, the dither, the gains and
    the link hold that ran, each with the rule that chose it (:func:`cosim.config.tuning.explain`)."""
    if t is None:
        return []
    e, d, g, n = t["estimator"], t["dither"], t["gains"], t["links"]
    rows = [(f"tuning ({t['tuning']}, J from {t['j_source']})", t.get("rule", "each value's rule below")),
            ("estimator", f"{e['kind']}, tau {_fmt(e['tau'])} s, mean lag {_fmt(e['lag_s'])} s, memory {e['memory']}"),
            ("  why", e["why"]),
            *coherence_rows(e.get("coherence_s")),
            ("dither", f"a {_fmt(d['a'])} m ({d.get('per_link', 'fixed')}), omega0 {_fmt(d['omega0'])} rad/s, "
                       f"spread {_fmt(d['freq_spread'])}"),
            ("  why", d["why"]),
            *amplitude_rows(d.get("a_links_m")),
            ("gains", f"{g['variant']}, k {_fmt(g['k'])}, omega_l {_fmt(g['omega_l'])} rad/s, omega_h "
                      f"{_fmt(g['omega_h'])} rad/s, k_decay {_fmt(g['k_decay'])} s ({g['decay_clock']} clock), "
                      f"rate_max {_fmt(g['rate_max'])} m/s"),
            ("  why", g["why"]),
            ("neighbour timeout / hold (s) / fade hold (mean silences)",
             f"{_fmt(n['timeout'])} / {_fmt(n['hold'])} / {_fmt(n['fade_hold'])}"),
            ("  why", n["why"])]
    return rows


def amplitude_rows(m: dict[str, Any] | None) -> list[tuple[str, str]]:
    """The row of the dither amplitudes the links ran (m)."""
    if m is None:
        return []
    return [("dither a (m) the links ran", f"median {_fmt(m['median'])}, 10-90 % {_fmt(m['q10'])} to {_fmt(m['q90'])} "
                                          f"over {m['links']} links" if m["links"] else "no link")]


def coherence_rows(c: dict[str, Any] | None) -> list[tuple[str, str]]:
    """The row of the coherence time the links measured, beside the configured radio's (s)."""
    if c is None:
        return []
    m = c["measured"]
    measured = (f"median {_fmt(m['median'])}, 10-90 % {_fmt(m['q10'])} to {_fmt(m['q90'])} over {m['links']} links"
                if m["links"] else "no link")
    return [("coherence time (s): configured / measured",
             f"{'static' if c['configured'] is None else _fmt(c['configured'])} / {measured}")]


def print_table(s: dict[str, Any], out: Path, console: Any) -> None:
    from rich.table import Table

    t = Table(title=f"run {'complete' if s['complete'] else 'INTERRUPTED'}: {out}", show_header=False)
    rows = [
        ("seed", s["seed"]), ("J source", s["j_source"]), ("transport", s["transport"]),
        ("simulated / wall (s)", f"{s['sim_time_s']:.3g} / {s['wall_time_s']:.3g} (RTF {_fmt(s['rtf'])})"),
        ("kernels loaded or compiled (s, not in wall)", _fmt(s["compile_s"])),
        ("r* (m)", s["r_star"]), ("links at end", s["links_final"]),
        ("estimate error median / max", f"{_fmt(s['estimate_error_median'])} / {_fmt(s['estimate_error_max'])}"),
        ("convergence time (s)", _fmt(s["convergence_time_s"])),
        ("spacing min / median / max (m)",
         f"{_fmt(s['spacing_min'])} / {_fmt(s['spacing_median'])} / {_fmt(s['spacing_max'])}"),
        (f"connected throughout (from {_fmt(s['settle_s'])} s)", s["connected_throughout"]),
        ("lambda2 min", _fmt(s["lambda2_min"])),
        ("hull area start / end (m^2)", f"{_fmt(s['hull_area_initial'])} / {_fmt(s['hull_area_final'])}"),
        ("packets sent / delivered / lost", f"{s['packets']['sent']} / {s['packets']['delivered']} / {s['packets']['lost']}"),
        ("outage estimate bias / RMS (pooled)",
         f"{_fmt(s['outage_estimate_bias'])} / {_fmt(s['outage_estimate_rms'])}"),
        *medium_rows(s.get("medium")),
        *tuning_rows(s.get("tuning")),
    ]
    for k, v in rows:
        t.add_row(k, str(v))
    console.print(t)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(1)
