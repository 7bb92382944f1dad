"""Issue 29: how far a shadowed link's optimum moves, and the shadows a fixed chain cannot survive.

    python experiments/measured_esc/shadow_bound.py [SWEEP ...]

From the field's statistics (``radio.shadowing``: sigma dB, d_corr = 20 m, Gudmundson's
exponential correlation, :mod:`radios.shadowing`), the default channel and the default
seeker (a = 3 m dither, ``neighbours.timeout`` = 0.1 s at 1 kHz of beacons):

1. the link's own optimum r*_own(S) (r* of the channel with snr0 10^(S/10)) and its outage;
2. how far the target moves when the link's ends travel delta m in all (the two ends'
   distances added): linearised, ``|dr*/dS| sigma sqrt(2 (1 - exp(-delta / d_corr)))``, and
   by Monte Carlo on :class:`radios.ShadowField` (1000 links, r*_seen of
   :mod:`cosim.sim.shadow_target` held still, the link translated along its line);
3. the shadow that kills a link: a link dies after ``timeout`` s of lost beacons, so with
   independent fading at outage P it dies about once in 1 s at P where
   ``(1 - P) P^(f_b timeout) f_b = 1/s``; the shadow S_dead at which that happens at r*, at the
   chain's start (40 m) and at r_min = 50 m (none at the link's own optimum), and its chance ``Phi(S_dead / sigma)`` per place;
4. for each SWEEP given (run folders with ``timeseries.npz``): the ends' travel (the 2 s
   means), each chain link's lowest shadow over the run in its own field and how often a
   fresh field (200 other seeds, the same trajectory) puts some link below S_dead(r_min), with
   the run's connectivity and link deaths; and the target's own motion, r*_seen over the
   last third, against the estimate errors.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import tomllib
from pathlib import Path

import numpy as np
from scipy.optimize import brentq
from scipy.stats import norm

from cosim import config
from cosim.config import build
from cosim.sim import shadow_target as st
from cosim.sim.metrics import links_sought
from radios import ShadowField, Shadowing
from radios.channel import ChannelParams, outage

CH = ChannelParams()
A_M = 3.0  #: the dither amplitude of J from packets, m
F_B, TIMEOUT_S, EXPOSURE_S = 1000.0, 0.1, 1.0
D_CORR = 20.0
SIGMAS = (4.0, 8.0)
X = np.arange(st.GRID_M[0], st.GRID_M[1] + st.STEP_M / 2, st.STEP_M)


def own(s_db: float) -> float:
    """r*_own (m) of a link with constant shadowing ``s_db``."""
    return dataclasses.replace(CH, snr0=CH.snr0 * 10.0 ** (s_db / 10.0)).r_star


def p_out(r: float, s_db: float) -> float:
    return float(outage(r * 10.0 ** (-s_db / (10.0 * CH.nu_p)), CH))


def p_dead() -> float:
    """The outage at which a link dies about once in EXPOSURE_S s: (1 - P) P^N f_b EXPOSURE_S = 1,
    N = f_b timeout (a run of N lost beacons starts at a beacon heard, then N lost)."""
    n = F_B * TIMEOUT_S
    return float(brentq(lambda p: math.log((1.0 - p) * F_B * EXPOSURE_S) + n * math.log(p), 0.5, n / (n + 1.0)))  # the rate peaks at n / (n + 1)


def s_dead(r: float, pd: float) -> float:
    """The shadow (dB) whose outage at spacing ``r`` is ``pd``."""
    return float(10.0 * math.log10(CH.outage_coeff * r ** CH.nu_p / -math.log(1.0 - pd)))


def part1() -> float:
    print(f"1. the link's own optimum r*_own(S), r* = {CH.r_star:.2f} m")
    print("| S (dB) | r*_own (m) | vs r* | P_out at r*_own | P_out at r* |")
    print("|---|---|---|---|---|")
    for s in (-16.0, -8.0, -4.0, 0.0, 4.0, 8.0):
        r = own(s)
        print(f"| {s:+.0f} | {r:.2f} | {100 * (r / CH.r_star - 1):+.1f} % | {p_out(r, s):.3f} | {p_out(CH.r_star, s):.3f} |")
    slope = (own(0.5) - own(-0.5)) / CH.r_star
    print(f"|dr*/dS| at S = 0: {100 * slope:.2f} % of r* per dB\n")
    return slope


def moved_targets(sigma: float, deltas: tuple[float, ...], links: int = 1000) -> dict[float, float]:
    """Median |r*_seen(moved) - r*_seen| / r* over ``links`` links whose ends both move
    delta / 2 along their line (a drift of the chain)."""
    n = math.ceil((1 + math.sqrt(1 + 8 * links)) / 2)
    f = ShadowField(Shadowing(sigma_db=sigma, d_corr=D_CORR), 7, n)
    i, j = np.triu_indices(n, 1)
    i, j = i[:links].astype(np.int64), j[:links].astype(np.int64)
    pi = np.tile([[0.0, 0.0]], (i.size, 1))
    pj = np.tile([[CH.r_star, 0.0]], (i.size, 1))
    base = st.seen_optima(CH, st.line_shadow(f.db, i, j, pi, pj, X), X, A_M)
    out = {}
    for d in deltas:
        sh = np.array([[d / 2.0, 0.0]])
        moved = st.seen_optima(CH, st.line_shadow(f.db, i, j, pi + sh, pj + sh, X), X, A_M)
        out[d] = float(np.median(np.abs(moved - base)) / CH.r_star)
    return out


def part2(slope: float) -> None:
    deltas = (1.0, 2.0, 6.0, 10.0, 28.0)
    print("2. how far the target moves when the ends travel delta m in all (median |change| / r*)")
    print("| sigma | " + " | ".join(f"delta = {d:g} m: linear / seen (MC)" for d in deltas) + " |")
    print("|---|" + "---|" * len(deltas))
    for sg in SIGMAS:
        mc = moved_targets(sg, deltas)
        # median |N(0, s)| = 0.674 s
        lin = [0.674 * slope * sg * math.sqrt(2 * (1 - math.exp(-d / D_CORR))) for d in deltas]
        print(f"| {sg:g} dB | " + " | ".join(f"{100 * x:.2f} / {100 * mc[d]:.2f} %" for x, d in zip(lin, deltas, strict=True))
              + " |")
    print()


def part3() -> float:
    pd = p_dead()
    print(f"3. a link dies about once in {EXPOSURE_S:g} s at outage P = {pd:.3f} (timeout {TIMEOUT_S} s at {F_B:g} Hz)")
    deep = max(p_out(own(x), x) for x in np.linspace(-40.0, 0.0, 81))
    print(f"at its own optimum r*_own(S) a link never reaches it: the largest P_out there, S from -40 to 0 dB, is {deep:.3f}")
    rows = ((f"r* = {CH.r_star:.1f} m", s_dead(CH.r_star, pd)), ("r_min = 50 m", s_dead(CH.r_min, pd)),
            ("40 m (the chain's start)", s_dead(40.0, pd)))
    print("| at | S_dead (dB) | " + " | ".join(f"Phi(S_dead / {sg:g} dB)" for sg in SIGMAS) + " |")
    print("|---|---|" + "---|" * len(SIGMAS))
    for name, s in rows:
        print(f"| {name} | {s:.1f} | " + " | ".join(f"{norm.cdf(s / sg):.2g}" for sg in SIGMAS) + " |")
    print()
    return s_dead(CH.r_min, pd)


def _run(d: Path) -> tuple[dict, dict, object, object]:  # type: ignore[type-arg]
    ts = dict(np.load(d / "timeseries.npz"))
    cfg = config.resolve(tomllib.loads((d / "config.toml").read_text()), [])
    return ts, json.loads((d / "summary.json").read_text()), build.shadowing(cfg), build.agent(cfg)


def means_2s(ts: dict) -> np.ndarray:  # type: ignore[type-arg]
    """The agents' positions averaged over consecutive 2 s (m): (windows, agents, 2)."""
    k = round(2.0 / float(ts["t"][1] - ts["t"][0]))
    pos = ts["positions"][: (len(ts["t"]) // k) * k]
    return np.asarray(pos.reshape(-1, k, *pos.shape[1:]).mean(axis=1))


def part4(sweep: Path, s_kill: float) -> None:
    print(f"4. {sweep}")
    print("| seed | ends' travel per link (2 s means, m) | lowest S of a link (dB) | fresh fields with a link below "
          f"{s_kill:.1f} dB | connected | deaths | r*_seen: tail std; change in 1 / 2 / 5 s (% of r*) | "
          "error against r*_seen: median / worst link |")
    print("|---|---|---|---|---|---|---|---|")
    for d in sorted((sweep / "runs").iterdir()):
        ts, s, sh, p = _run(d)
        n = ts["positions"].shape[1]
        m = means_2s(ts)
        i = np.arange(n - 1, dtype=np.int64)
        j = i + 1  # the chain's fixed links
        travel = np.abs(np.diff(m, axis=0)).sum(axis=(0, 2))
        per_link = travel[i] + travel[j]
        pos = ts["positions"][::10]
        ii, jj = np.repeat(i[None], len(pos), 0).ravel(), np.repeat(j[None], len(pos), 0).ravel()
        pa, pb = pos[:, i].reshape(-1, 2), pos[:, j].reshape(-1, 2)
        lowest = ShadowField(sh, int(ts["seed"]), n).db(ii, jj, pa, pb).reshape(len(pos), -1).min(axis=0)
        fresh = [ShadowField(sh, 1000 + q, n).db(ii, jj, pa, pb).min() < s_kill for q in range(200)]
        ts["r_star_seen"] = st.series(ShadowField(sh, int(ts["seed"]), n).db, p.channel, p.esc.a, ts)
        f = st.figures(ts, links_sought(ts))
        std, chg = _target_motion(ts, n)
        moves = " / ".join(f"{100 * c:.1f}" for c in chg)
        print(f"| {int(ts['seed'])} | {np.median(per_link):.0f} (max {per_link.max():.0f}) | {lowest.min():.1f} | "
              f"{np.mean(fresh):.2f} | {s['connected_throughout']} | {s['links_died']} | {100 * std:.1f}; {moves} | "
              f"{100 * f['estimate_error_seen_median']:.2f} / {100 * f['estimate_error_seen_max']:.1f} % |")
    print()


def _target_motion(ts: dict, n: int) -> tuple[float, list[float]]:  # type: ignore[type-arg]
    """Median over links of r*_seen's std over the last third, and of |r*_seen(t) - r*_seen(t - lag)|
    for lags of 1, 2 and 5 s, / r*."""
    ok = np.isfinite(ts["r_star_seen"])
    key = (ts["link_i"] * n + ts["link_j"])[ok]
    t = ts["t"][ts["link_sample"][ok]]
    v = ts["r_star_seen"][ok]
    stds: list[float] = []
    chg: dict[float, list[float]] = {1.0: [], 2.0: [], 5.0: []}
    for q in np.unique(key):
        tq, vq = t[key == q], v[key == q]
        stds.append(float(np.std(vq)))
        for lag, out in chg.items():
            back = np.searchsorted(tq, tq - lag - 1e-9)
            sel = tq - lag >= tq[0] - 1e-9
            out.extend(np.abs(vq[sel] - vq[back[sel]]).tolist())
    return (float(np.median(stds) / CH.r_star),
            [float(np.median(c) / CH.r_star) if c else math.nan for c in chg.values()])


def main(argv: list[str]) -> int:
    slope = part1()
    part2(slope)
    s_kill = part3()
    for a in argv:
        part4(Path(a), s_kill)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
