"""The yardstick of issue 26: a plain vectorised numpy integration of the paper's model,
``cosim.sim.direct`` and the kernel, timed side by side. Prints figures; not a test.

    python experiments/bench/bench_numpy.py [--horizon 30] [--rounds 5] [--scale] [--cpu N]

:func:`plain_numpy` is written apart from cosim's code and shares only its parameters
(``cosim.config.resolve`` and ``cosim.config.build.agent``): true positions, every agent
sees every other (no packets), eq. (10) and eq. (11) by forward Euler with r_hat kept in
its bounds, a link to every agent within the neighbour range, born with r_hat = its
spacing, xi = 0 and eta = its first J, and J of eq. (8) from the model in numpy's own
vectorised exp and power. Positions are complex numbers, spacings their ``abs``, the
links an edge list of pairs i < j (all of them up to 32 agents, a Verlet list beyond).

Measured in this process, pinned to one core (``--cpu``, else the idlest at the start),
after a warm-up of each: the numpy
integration, ``cosim.sim.direct.integrate`` (J from the model) and the kernel
(``Simulation(...).run(metrics=False)``, J from the model and from packets) on the
paper scenario (dt = 1 ms, 1 kHz beacons), in turn, ``--rounds`` times; each figure the
minimum over the rounds, with the one-minute load average at the start and end of that
run, and the minimum of this process's CPU time beside it (on a shared machine the wall
time of a run includes what others took of its core). ``--scale`` adds the jittered grid of 100 and 1,000 agents (numpy and direct).
Before timing, the numpy integration is checked against ``cosim.sim.direct`` on
:data:`CHECKS`: the same positions, estimates and links at every sample within
:data:`TOLERANCE_M` (exit 1 if not), the same model. Not over the whole paper run: that
scenario amplifies any difference of rounding (the two use different exp and power),
and the script prints how far apart they end and how far direct ends from itself with
1e-12 m added to one initial coordinate.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np
from rich.console import Console
from rich.table import Table
from scipy.spatial import cKDTree

from cosim import config
from cosim.config import build
from cosim.sim import direct
from cosim.sim.kernel import Simulation

TOLERANCE_M = 1e-9  #: numpy and direct: positions and estimates within this at every sample, m
CHECKS = {  #: the runs on which numpy and direct are compared
    "paper, 5 s": ["sim.dt=0.001", "sim.duration=5"],
    "grid of 100, 2 s": ['scenario.name="grid"', "scenario.n=100", "sim.duration=2"],
}
PAPER = ["sim.dt=0.001", "radio.beacon_hz=1000"]
SCALE = {100: 1.0, 1000: 0.1}  #: --scale: agents of the jittered grid and simulated seconds


def plain_numpy(cfg: dict, sample_every: int = 10) -> dict[str, Any]:
    """The paper's model on the configuration's scenario (J from the model, rule
    ``range``); returns ``t`` (s), ``positions`` (S, n, 2, m), ``r_hat`` (S, n, n, m, NaN
    where no link), ``wall_s`` and ``cpu_s`` (the loop alone: wall and this process's CPU, s)."""
    ap = build.agent(cfg)
    if ap.j_source != "model" or ap.nbr.rule != "range":
        raise SystemExit("plain_numpy: J from the model and neighbours.rule = 'range' only")
    e, ch, mu, R, dt = ap.esc, ap.channel, ap.control.mu, ap.nbr.range, ap.dt
    steps = max(1, math.floor(cfg["sim"]["duration"] / dt + 1e-9))
    z = np.array([complex(a, b) for a, b in cfg["scenario"]["positions"]])
    n = z.size
    zf = z.view(np.float64)  # x0, y0, x1, y1, ...
    # J = j_scale (1 - exp(-(r/r_min)^s)) exp(-(r/r_x)^s) exp(-c r^p), constants folded
    ka, kb, kc, js = (np.array(v) for v in (-(ch.r_min**-ch.nu_s), -(ch.r_x**-ch.nu_s),
                                             -(2.0**ch.delta - 1.0) / ch.snr0 / ch.r0**ch.nu_p, -ch.j_scale))
    one, tiny, cx, ns, npw = (np.array(v) for v in (1.0, 1e-9, dt * e.omega_l, ch.nu_s, ch.nu_p))
    lo_b, hi_b = e.rhat_min, e.rhat_max
    verlet, skin = n > 32, 0.1 * R  # beyond 32 agents the candidate pairs are a Verlet list
    z_ref = z.copy()

    def candidates() -> tuple[np.ndarray, np.ndarray]:
        """Every pair i < j, or those within R + skin now."""
        if not verlet:
            return np.triu_indices(n, 1)
        z_ref[:] = z
        p = cKDTree(np.column_stack([z.real, z.imag])).query_pairs(R + skin, output_type="ndarray")
        return p[:, 0], p[:, 1]

    # a link is kept once (i < j): both ends see the same spacing and take the same steps
    ci, cj = candidates()
    keys, rh, xi, eta = np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0), np.zeros(0)
    m, rl, rn = 0, np.zeros(0), np.zeros(0)
    ts, ps, rs = [], [], []
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(steps + 1):
        t = k * dt
        regather = verlet and np.abs(z - z_ref).max() > 0.49 * skin
        if regather:
            ci, cj = candidates()
        if k == 0 or regather:
            c = ci.size
            ij, zz, dz, r = np.concatenate([ci, cj]), np.empty(2 * c, complex), np.empty(c, complex), np.empty(c)
        z.take(ij, None, zz, "clip")
        np.subtract(zz[c:], zz[:c], dz)
        np.abs(dz, r)
        born = None
        # a link dies beyond the range, a pair within it is born: the longest and the shortest
        if k == 0 or regather or (m and rl.item(rl.argmax()) > R) or (m < c and rn.item(rn.argmin()) <= R):
            # links born and died: the live ones first, the survivors' states kept
            live = r <= R
            order = np.concatenate([np.flatnonzero(live), np.flatnonzero(~live)])
            ci, cj, dz[:], r[:] = ci[order], cj[order], dz[order], r[order]
            ij = np.concatenate([ci, cj])
            m = int(live.sum())
            li, lj, rl, rn, dzl = ci[:m], cj[:m], r[:m], r[m:], dz[:m]
            new_keys = li.astype(np.int64) * n + lj
            _, was, now = np.intersect1d(keys, new_keys, assume_unique=True, return_indices=True)
            old = np.zeros(m, dtype=bool)
            old[now] = True
            # [r_hat | eta] and [xi | j - eta] side by side: their increments in one call each
            S, B = np.concatenate([rl, np.zeros(m)]), np.zeros(2 * m)  # a new link: r_hat = r, xi = 0
            S[:m][now], S[m:][now], B[:m][now] = rh[was], eta[was], xi[was]
            rh, eta, xi, q, keys, born = S[:m], S[m:], B[:m], B[m:], new_keys, ~old
            kB, P = np.repeat([dt * e.k, dt * e.omega_h], m), np.empty(2 * m)
            gdt = np.repeat(mu / (1.0 + np.bincount(np.concatenate([li, lj]), minlength=n)) * dt, 2)
            to = np.concatenate([np.column_stack([2 * lj, 2 * lj + 1]).reshape(-1),
                                 np.column_stack([2 * li, 2 * li + 1]).reshape(-1)])  # x and y in zf
            rc, s, jv, w, a1 = (np.empty(m) for _ in range(5))
            f = np.empty(2 * m, complex)  # j's pulls towards i, then i's towards j
            fj, fi, ff = f[:m], f[m:], f.view(np.float64)
        d = e.a * math.sin(e.omega0 * t)
        np.add(rh, d, rc)  # the commanded spacings
        # J(rc) of eq. (8)
        np.maximum(rc, tiny, out=a1)
        np.power(a1, ns, q)
        np.multiply(q, ka, s)
        np.expm1(s, s)
        np.multiply(q, kb, q)
        np.power(a1, npw, jv)
        np.multiply(jv, kc, jv)
        np.add(q, jv, q)
        np.exp(q, q)
        np.multiply(s, q, jv)
        np.multiply(jv, js, jv)
        if born is not None:
            eta[born] = jv[born]
        if k % sample_every == 0 or k == steps:
            ts.append(t)
            ps.append(np.column_stack([z.real, z.imag]))
            sq = np.full((n, n), np.nan)
            sq[li, lj] = sq[lj, li] = rh
            rs.append(sq)
        if k == steps:
            break
        # eq. (10), times dt
        np.maximum(rl, tiny, out=a1)
        np.divide(rc, a1, w)
        np.subtract(one, w, w)
        np.multiply(dzl, w, fi)
        np.negative(fi, fj)
        np.add(zf, gdt * np.bincount(to, ff, 2 * n), zf)
        # eq. (11): r_hat with the old xi, then xi and eta, r_hat within its bounds
        np.subtract(jv, eta, q)  # j - eta, beside xi
        np.multiply(B, kB, P)
        np.add(S, P, S)  # r_hat with the old xi, and eta
        np.multiply(q, d, s)
        np.subtract(s, xi, s)
        np.multiply(s, cx, s)
        np.add(xi, s, xi)
        if m and (rh.item(rh.argmin()) < lo_b or rh.item(rh.argmax()) > hi_b):
            xi[((rh < lo_b) & (xi < 0)) | ((rh > hi_b) & (xi > 0))] = 0.0
            np.clip(rh, lo_b, hi_b, out=rh)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"t": np.array(ts), "positions": np.array(ps), "r_hat": np.array(rs), "wall_s": wall, "cpu_s": cpu}


def difference(a: dict[str, Any], b: dict[str, Any]) -> tuple[float, float, bool]:
    """Largest difference of positions and of estimates over every sample (m), and whether
    the links were the same at every sample."""
    same = bool(np.array_equal(np.isnan(a["r_hat"]), np.isnan(b["r_hat"])))
    dr = float(np.nanmax(np.abs(a["r_hat"] - b["r_hat"]), initial=0.0)) if same else math.inf
    return float(np.abs(a["positions"] - b["positions"]).max()), dr, same


def agreement(con: Console) -> bool:
    """numpy and direct on :data:`CHECKS`: the same model if within :data:`TOLERANCE_M`."""
    ok = True
    for name, sets in CHECKS.items():
        cfg = config.resolve({}, [*sets, 'esc.j_source="model"'])
        dp, dr, same = difference(plain_numpy(cfg), direct.integrate(cfg))
        good = same and dp <= TOLERANCE_M and dr <= TOLERANCE_M
        ok &= good
        con.print(f"numpy vs direct, {name}: positions within {dp:.2g} m, estimates within {dr:.2g} m, "
                  f"links {'the same' if same else 'NOT the same'} at every sample: "
                  f"{'agree' if good else 'DISAGREE'} (tolerance {TOLERANCE_M:g} m)")
    return ok


Run = Callable[[], tuple[float, float, Any]]  # a measured run: (wall s, CPU s, its result)
Times = dict[str, list[tuple[float, float, float, float]]]  # per run: (wall, CPU, load before, after)


def timed(runs: dict[str, Run], rounds: int) -> tuple[Times, dict[str, Any]]:
    """Each run ``rounds`` times, in turn (the order rotated each round): per run a list of
    (wall s, CPU s, one-minute load average before, after), and its last result."""
    out: Times = {k: [] for k in runs}
    last: dict[str, Any] = {}
    names = list(runs)
    for r in range(rounds):
        for name in names[r % len(names):] + names[:r % len(names)]:
            before = os.getloadavg()[0]
            wall, cpu, last[name] = runs[name]()
            out[name].append((wall, cpu, before, os.getloadavg()[0]))
    return out, last


def table(con: Console, title: str, horizon: float, res: Times, base: str) -> dict[str, tuple[float, float]]:
    """Print each run's minimum wall time, its RTF and ratio to ``base``'s, with the
    one-minute load average at the start and end of that run, and its minimum CPU time
    (less disturbed by other work on the machine) and ratio. Returns the minima."""
    best = {k: (min(x[0] for x in v), min(x[1] for x in v)) for k, v in res.items()}
    t = Table(title=title)
    for c in ("run", "wall (s), min", "RTF", f"/ {base}", "load then", "CPU (s), min", f"/ {base}",
              "every run: wall (s)"):
        t.add_column(c)
    for k, v in res.items():
        w, _, l0, l1 = min(v)
        t.add_row(k, f"{w:.3f}", f"{horizon / w:.1f}", f"{w / best[base][0]:.2f}x", f"{l0:.2f} -> {l1:.2f}",
                  f"{best[k][1]:.3f}", f"{best[k][1] / best[base][1]:.2f}x", " ".join(f"{x[0]:.3f}" for x in v))
    con.print(t)
    return best


def kernel(cfg: dict) -> tuple[float, float, Any]:
    """``Simulation(cfg).run(metrics=False)``: its wall and CPU time (s, the run alone) and result."""
    sim = Simulation(config.resolve(cfg, []))
    t0, c0 = time.perf_counter(), time.process_time()
    r = sim.run(metrics=False)
    return time.perf_counter() - t0, time.process_time() - c0, r


def numpy_run(cfg: dict, every: int = 10) -> tuple[float, float, Any]:
    """:func:`plain_numpy`: the wall and CPU time of its loop (s) and its result."""
    r = plain_numpy(cfg, every)
    return r["wall_s"], r["cpu_s"], r


def direct_run(cfg: dict, every: int = 10) -> tuple[float, float, Any]:
    """``cosim.sim.direct.integrate``: the wall time of its loop, the CPU time of the
    call (its set-up too, a few ms) and its result."""
    c0 = time.process_time()
    r = direct.integrate(cfg, every)
    return float(r["wall_s"]), time.process_time() - c0, r


def idlest_cpu(allowed: set[int], span_s: float = 0.5) -> int:
    """The allowed CPU with the most idle time over the next ``span_s`` s (``/proc/stat``),
    or the first allowed one where that cannot be read: other benchmarks on a shared
    machine pin themselves to the first."""
    def idle() -> dict[int, int]:
        out = {}
        with open("/proc/stat") as f:
            for line in f:
                name, *v = line.split()
                if name.startswith("cpu") and name[3:].isdigit():
                    out[int(name[3:])] = int(v[3]) + int(v[4])  # idle + iowait
        return out
    try:
        a = idle()
        time.sleep(span_s)
        b = idle()
        return max(sorted(allowed), key=lambda c: b.get(c, 0) - a.get(c, 0))
    except (OSError, ValueError, IndexError):
        return min(allowed)


def bad(flag: str, why: str) -> None:
    print(f"bench_numpy: {flag} {why}", file=sys.stderr)
    sys.exit(2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--horizon", type=float, default=30.0, help="simulated seconds of the paper run")
    ap.add_argument("--rounds", type=int, default=5, help="runs of each, in turn (the minimum is given)")
    ap.add_argument("--scale", action="store_true", help="also numpy and direct on grids of 100 and 1,000 agents")
    ap.add_argument("--cpu", type=int, default=None, help="the core to pin to (default: the idlest now)")
    args = ap.parse_args()
    if not 0 < args.horizon < math.inf:
        bad("--horizon", "must be a number of seconds > 0")
    if args.rounds < 1:
        bad("--rounds", "must be >= 1")
    cpu = None
    if hasattr(os, "sched_setaffinity"):
        allowed = os.sched_getaffinity(0)
        if args.cpu is not None and args.cpu not in allowed:
            bad("--cpu", f"must be one of the cores this process may use: {sorted(allowed)}")
        cpu = args.cpu if args.cpu is not None else idlest_cpu(allowed)
        os.sched_setaffinity(0, {cpu})
    con = Console(width=110)
    cm, cp = (config.resolve({}, [*PAPER, f"sim.duration={args.horizon}", f'esc.j_source="{s}"'])
              for s in ("model", "packets"))
    for c in (cm, cp):  # warm-up: compiled kernels loaded, caches filled
        kernel(config.resolve(c, ["sim.duration=0.05"]))
    numpy_run(config.resolve(cm, ["sim.duration=0.05"]))
    direct_run(config.resolve(cm, ["sim.duration=0.05"]))
    ok = agreement(con)

    base = "numpy"
    runs: dict[str, Run] = {base: lambda: numpy_run(cm), "direct": lambda: direct_run(cm),
                            "kernel, J model": lambda: kernel(cm), "kernel, J packets": lambda: kernel(cp)}
    con.print(f"one core (cpu {cpu}), {args.rounds} rounds, load average now "
              f"{os.getloadavg()[0]:.2f}")
    res, last = timed(runs, args.rounds)
    best = table(con, f"paper scenario, dt = 1 ms, 1 kHz beacons, {args.horizon:g} s simulated, one core, "
                 "J from the model unless said",
                 args.horizon, res, base)
    for i, what in ((0, "wall"), (1, "CPU")):
        nw = best[base][i]
        con.print(f"kernel {what} / numpy {what}: J from packets {best['kernel, J packets'][i] / nw:.2f}, J from the "
                  f"model {best['kernel, J model'][i] / nw:.2f}; direct / numpy {best['direct'][i] / nw:.2f}"
                  + (" (issue 26's target for the kernel, J from packets: <= 1.2)" if i == 0 else ""))
    a, b = last[base], last["direct"]
    apart = np.abs(a["positions"] - b["positions"]).max(axis=(1, 2))
    far = apart > TOLERANCE_M
    when = f"more than {TOLERANCE_M:g} m apart from {a['t'][np.argmax(far)]:.2f} s" if far.any() else \
        f"never more than {TOLERANCE_M:g} m apart"
    nudged = config.resolve(cm, [])
    nudged["scenario"]["positions"][0][0] += 1e-12
    self_apart = np.abs(direct.integrate(nudged)["positions"][-1] - b["positions"][-1]).max()
    con.print(f"numpy vs direct over the {args.horizon:g} s run: {when}, "
              f"{apart[-1]:.2g} m at the end; direct against itself with 1e-12 m added to one initial "
              f"coordinate: {self_apart:.2g} m at the end (the scenario amplifies any rounding difference)")

    if args.scale:
        for n, h in SCALE.items():
            cfg = config.resolve({}, ['scenario.name="grid"', f"scenario.n={n}", f"sim.duration={h}",
                                      'esc.j_source="model"'])
            grid: dict[str, Run] = {base: lambda c=cfg: numpy_run(c, 50), "direct": lambda c=cfg: direct_run(c, 50)}
            table(con, f"jittered grid of {n} agents, {h:g} s simulated, one core, J from the model", h,
                  timed(grid, args.rounds)[0],
                  base)
    if not ok:
        sys.exit(1)


if __name__ == "__main__":
    main()
