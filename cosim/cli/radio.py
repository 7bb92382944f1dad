"""``cosim radio``: the paper's channel reference numbers, and its Fig. 1 and Fig. 2.

Prints the outage probability at the paper's points A, B and C (68, 105 and
150 m), the optimum spacing r* of the index J for each ``--r-min``, and the range
r_x that a worst tolerable outage ``--zeta`` allows (eq. 7). Writes
``fig1_outage.png`` (P_out against distance, points A, B, C marked) and
``fig2_index.png`` (J against distance for each r_min, maxima marked) into
``--out``. Every :class:`radios.ChannelParams` field is a flag.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from rich.table import Table

from radios import ChannelParams, index, outage, r_star, r_x_from_zeta

#: the paper's points of Fig. 1: label, distance (m), outage printed in SPEC 1
POINTS: tuple[tuple[str, float, float], ...] = (
    ("A", 68.0, 0.090),
    ("B", 105.0, 0.293),
    ("C", 150.0, 0.637),
)
#: SPEC 1: r* (m) for r_min = 50 and 100 with the default channel (r_x = 150, nu_s = 4)
REFERENCE_R_STAR: dict[float, float] = {50.0: 68.11, 100.0: 105.38}
#: the paper's "an outage probability of no worse than 60 % yields r_x <= 150"
DEFAULT_ZETA = 0.6

#: ChannelParams field -> flag (for error messages and the parser)
FLAGS: dict[str, str] = {
    "delta": "--delta",
    "nu_p": "--nu-p",
    "r0": "--r0",
    "snr0": "--snr0",
    "r_x": "--r-x",
    "nu_s": "--nu-s",
    "j_scale": "--j-scale",
    "r_min": "--r-min",
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    d = ChannelParams()
    g = p.add_argument_group("channel (eqs. 6-8)")
    g.add_argument("--delta", type=float, default=d.delta, metavar="BITS",
                   help=f"rate threshold delta of the outage event, bit/s/Hz (default {d.delta:g})")
    g.add_argument("--nu-p", type=float, default=d.nu_p, metavar="X",
                   help=f"path-loss exponent of eq. (6) (default {d.nu_p:g})")
    g.add_argument("--r0", type=float, default=d.r0, metavar="M",
                   help=f"reference distance, m (default {d.r0:g})")
    g.add_argument("--snr0", type=float, default=d.snr0, metavar="LIN",
                   help=f"SNR P0/sigma^2 at the reference distance, linear (default {d.snr0:g})")
    g.add_argument("--r-x", type=float, default=d.r_x, metavar="M",
                   help=f"spacing of the worst tolerable outage in eq. (8), m (default {d.r_x:g})")
    g.add_argument("--nu-s", type=float, default=d.nu_s, metavar="X",
                   help=f"shape exponent of eq. (8) (default {d.nu_s:g})")
    g.add_argument("--j-scale", type=float, default=1.0, metavar="X",
                   help="scale factor on J; 100 means J in percent (default 1: J as the paper's Fig. 2 "
                        "prints it)")
    g.add_argument("--r-min", type=float, nargs="+", default=[50.0, 100.0], metavar="M",
                   help="minimum preferred spacing(s) of eq. (8), m, one curve each "
                        "(default 50 100)")
    g.add_argument("--zeta", type=float, default=DEFAULT_ZETA, metavar="P",
                   help="worst tolerable outage probability in (0, 1) for r_x of eq. (7) "
                        f"(default {DEFAULT_ZETA:g})")
    p.add_argument("--out", type=Path, default=Path("runs/radio"), metavar="DIR",
                   help="directory for fig1_outage.png and fig2_index.png (default runs/radio)")


def _error(msg: str) -> int:
    for name, flag in FLAGS.items():
        if f"channel.{name} " in msg:
            msg = f"{flag}: {msg}"
            break
    else:
        if msg.startswith("zeta "):
            msg = f"--zeta: {msg}"
    from cosim.cli import errors

    return errors.fail("cosim radio", msg, errors.BAD_INPUT)


def _is_default(p: ChannelParams) -> bool:
    """True when the channel (j_scale and r_min aside) is the paper's."""
    return replace(p, j_scale=ChannelParams.j_scale, r_min=ChannelParams.r_min) == ChannelParams()


def _fmt_ref(x: float | None, fmt: str) -> str:
    return "—" if x is None else format(x, fmt)


def run(args: argparse.Namespace) -> int:
    try:
        base = ChannelParams(delta=args.delta, nu_p=args.nu_p, r0=args.r0, snr0=args.snr0,
                             r_x=args.r_x, nu_s=args.nu_s, j_scale=args.j_scale)
        chans = [replace(base, r_min=r) for r in args.r_min]
        r_x_zeta = r_x_from_zeta(args.zeta, base)
    except ValueError as e:
        return _error(str(e))

    import matplotlib

    matplotlib.use("Agg")
    from rich.console import Console

    from cosim.outputs.io import save_figure

    console = Console()
    paper = _is_default(base)

    console.print(_outage_table(base, paper))
    t2, stars = _optimum_table(base, chans, paper)
    console.print(t2)
    console.print(_zeta_table(args.zeta, r_x_zeta, base))

    out = Path(args.out)
    try:
        f1 = save_figure(_fig_outage(base), out / "fig1_outage.png")
        f2 = save_figure(_fig_index(chans, stars), out / "fig2_index.png")
    except OSError as e:
        sys.stderr.write(f"cosim radio: error: --out: cannot write figures to {out}: {e}\n")
        return 1
    console.print(f"wrote {f1}")
    console.print(f"wrote {f2}")
    return 0


def _outage_table(base: ChannelParams, paper: bool) -> Table:
    t = Table(title="P_out(r), corrected eq. (6)")
    for col, just in (("point", "left"), ("r (m)", "right"), ("P_out", "right"), ("paper", "right")):
        t.add_column(col, justify=just)  # type: ignore[arg-type]
    for label, r, ref in POINTS:
        t.add_row(label, f"{r:g}", f"{float(outage(r, base)):.3f}", _fmt_ref(ref if paper else None, ".3f"))
    return t


def _optimum_table(base: ChannelParams, chans: list[ChannelParams], paper: bool) -> tuple[Table, list[float]]:
    """The table of r* = argmax J (m) per r_min, and the r*."""
    t = Table(title=f"Optimum spacing r* = argmax J (r_x = {base.r_x:g} m, ν_s = {base.nu_s:g})")
    for col in ("r_min (m)", "r* (m)", "paper", "J(r*)", "P_out(r*)"):
        t.add_column(col, justify="right")
    stars = []
    for ch in chans:
        rs = r_star(ch)
        stars.append(rs)
        ref_star = REFERENCE_R_STAR.get(ch.r_min) if paper else None
        t.add_row(f"{ch.r_min:g}", f"{rs:.2f}", _fmt_ref(ref_star, ".2f"),
                  f"{float(index(rs, ch)):.4g}", f"{float(outage(rs, ch)):.3f}")
    return t, stars


def _zeta_table(zeta: float, r_x_zeta: float, base: ChannelParams) -> Table:
    t = Table(title="r_x for the worst tolerable outage ζ, eq. (7)")
    for col in ("ζ", "r_x (m)", "P_out at configured r_x"):
        t.add_column(col, justify="right")
    t.add_row(f"{zeta:g}", f"{r_x_zeta:.2f}", f"{float(outage(base.r_x, base)):.3f} (r_x = {base.r_x:g} m)")
    return t


def _grid(r_max: float) -> np.ndarray:
    r = np.linspace(0.0, r_max, 1001)
    r[0] = r[1] * 1e-6  # outage and J are defined for r > 0; both vanish at 0
    return r


def _fig_outage(p: ChannelParams) -> Any:
    from matplotlib.figure import Figure

    r_max = max(200.0, 1.1 * max(x for _, x, _ in POINTS))
    r = _grid(r_max)
    fig = Figure(figsize=(6.0, 4.2))
    ax = fig.add_subplot()
    ax.plot(r, outage(r, p), color="C0", lw=1.8)
    for label, x, _ in POINTS:
        y = float(outage(x, p))
        ax.plot([x], [y], "o", color="C3", ms=6, zorder=3)
        ax.vlines(x, 0.0, y, colors="0.6", linestyles=":", lw=1)
        ax.annotate(f"{label} ({x:g} m, {y:.1%})", (x, y), xytext=(-8, 8),
                    textcoords="offset points", ha="right")
    ax.set_xlim(0.0, r_max)
    ax.set_ylim(0.0, 1.0)
    ax.set_xlabel("distance r (m)")
    ax.set_ylabel("outage probability $P_{out}(r)$")
    ax.set_title(f"Fig. 1: outage, δ={p.delta:g}, ν_p={p.nu_p:g}, P0/σ²={p.snr0:g}")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def _fig_index(chans: list[ChannelParams], stars: list[float]) -> Any:
    from matplotlib.figure import Figure

    r_max = max(200.0, 1.25 * max([*stars, chans[0].r_x]))
    r = _grid(r_max)
    fig = Figure(figsize=(6.0, 4.2))
    ax = fig.add_subplot()
    for k, (ch, rs) in enumerate(zip(chans, stars, strict=True)):
        color = f"C{k}"
        ax.plot(r, index(r, ch), color=color, lw=1.8, label=f"$r_{{min}}$ = {ch.r_min:g} m")
        j = float(index(rs, ch))
        ax.plot([rs], [j], "o", color=color, ms=6, zorder=3)
        ax.annotate(f"r* = {rs:.2f} m", (rs, j), xytext=(6, 6), textcoords="offset points")
    ax.set_xlim(0.0, r_max)
    ax.set_ylim(0.0, 1.15 * max(float(index(rs, ch)) for ch, rs in zip(chans, stars, strict=True)))
    ax.set_xlabel("distance r (m)")
    ax.set_ylabel("performance index J(r)")
    ch0 = chans[0]
    ax.set_title(f"Fig. 2: index J, r_x={ch0.r_x:g} m, ν_s={ch0.nu_s:g}")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig
