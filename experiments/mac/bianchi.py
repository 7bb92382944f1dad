"""Bianchi's saturation model against the CSMA MAC: n saturated stations all in range.

Each station is offered a frame every 200 us, faster than the shortest service time
(airtime + DIFS = 226 us on 802.11g), so its queue never empties after the first
frames; the first ``warmup`` seconds are left out. Measured: the collision
probability (fraction of transmissions overlapping another) and the normalised
throughput (time of successful payload per second); their standard errors by batch
means over ``batches`` equal spans of time. The closed form is :func:`radios.mac.bianchi`.

    python experiments/mac/bianchi.py [--seconds 40] [--out experiments/mac/figures]
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from radios.mac import Csma, Transmissions, bianchi, make_mac

PERIOD = 200e-6  #: s between offers at one station (saturation)
PARAMS = Csma(sensing_range=math.inf, queue_len=4)


@dataclass(frozen=True)
class Measured:
    n: int
    p: float  #: collision probability
    p_se: float  #: its standard error (batch means)
    s: float  #: normalised throughput
    s_se: float
    transmissions: int


def saturate(n: int, seconds: float, seed: int = 1, chunk: float = 1.0,
             params: Csma = PARAMS) -> Transmissions:
    """Every frame of ``n`` saturated stations (at the origin) over ``seconds`` s,
    offered and advanced ``chunk`` s at a time."""
    mac = make_mac(params, seed, n)
    parts = []
    seq0 = 0
    t0 = 0.0
    while t0 < seconds - 1e-12:
        t1 = min(seconds, t0 + chunk)
        ticks = t0 + PERIOD * np.arange(math.ceil((t1 - t0) / PERIOD - 1e-9))
        k = ticks.size
        mac.offer(np.tile(np.arange(n), k), np.repeat(np.arange(seq0, seq0 + k), n),
                  np.repeat(ticks, n), np.zeros(n * k), np.zeros(n * k))
        seq0 += k
        parts.append(mac.advance(t1))
        t0 = t1
    return Transmissions.concat(parts)


def measure(n: int, seconds: float, seed: int = 1, warmup: float = 0.1, batches: int = 20,
            params: Csma = PARAMS) -> Measured:
    """Collision probability and normalised throughput of ``n`` saturated stations."""
    tx = saturate(n, seconds, seed, params=params)
    sent = ~tx.dropped & (tx.start >= warmup) & (tx.end <= seconds)
    ok = sent & ~tx.collided_anywhere
    payload_time = 8.0 * params.payload_bytes / params.phy.rate
    edges = np.linspace(warmup, seconds, batches + 1)
    b = np.clip(np.searchsorted(edges, tx.start, side="right") - 1, 0, batches - 1)
    n_sent = np.bincount(b[sent], minlength=batches)
    n_coll = np.bincount(b[sent & tx.collided_anywhere], minlength=batches)
    n_ok = np.bincount(b[ok], minlength=batches)
    p_b = n_coll / n_sent
    s_b = n_ok * payload_time / np.diff(edges)
    return Measured(n, float(n_coll.sum() / n_sent.sum()), float(p_b.std(ddof=1) / math.sqrt(batches)),
                    float(s_b.mean()), float(s_b.std(ddof=1) / math.sqrt(batches)), int(n_sent.sum()))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=40.0, help="simulated time per n, s")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "figures")
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ns = [2, 3, 5, 7, 10, 15, 20, 30]
    rows = [measure(n, args.seconds, args.seed) for n in ns]
    print(f"{'n':>3} {'p model':>8} {'p sim':>8} {'±se':>7} {'rel':>7}   {'S model':>8} {'S sim':>8} "
          f"{'±se':>7} {'rel':>7} {'tx':>8}")
    ok = True
    for m in rows:
        _, p, s = bianchi(PARAMS, m.n)
        rp, rs = m.p / p - 1.0, m.s / s - 1.0
        ok &= abs(rp) < 0.05 and abs(rs) < 0.05
        print(f"{m.n:3d} {p:8.4f} {m.p:8.4f} {m.p_se:7.4f} {rp:+7.2%}   {s:8.4f} {m.s:8.4f} "
              f"{m.s_se:7.4f} {rs:+7.2%} {m.transmissions:8d}")
    print(f"every n within 5 %: {'yes' if ok else 'NO'}")
    grid = np.arange(2, 31)
    model = np.array([bianchi(PARAMS, int(n))[1:] for n in grid])
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for j, (name, se) in enumerate((("p", "p_se"), ("s", "s_se"))):
        ax[j].plot(grid, model[:, j], "-", color="0.3", label="Bianchi (2000), W = 16")
        ax[j].errorbar(ns, [getattr(m, name) for m in rows], yerr=[2 * getattr(m, se) for m in rows],
                       fmt="o", color="C3", label=f"csma MAC, {args.seconds:g} s each (±2 se)")
        ax[j].set_xlabel("saturated stations n")
        ax[j].grid(alpha=0.3)
        ax[j].legend()
    ax[0].set_ylabel("collision probability p")
    ax[1].set_ylabel("normalised throughput S")
    fig.suptitle("802.11g broadcast at 6 Mbit/s, 88-byte beacons: airtime 192 us, DIFS 34 us, slot 9 us")
    fig.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "bianchi.png", dpi=120)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
