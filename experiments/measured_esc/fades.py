"""Issue 29: what an agent's own packets tell of Clarke fading (radios.fading), at 1 kHz.

    python experiments/measured_esc/fades.py

For 1, 3 and 8 Hz Doppler, four links, 600 s each, a packet lost while |h|^2 is below the
level of outage P (the link at spacing r with P_out(r) = P):

1. the lengths of the loss runs (fades as the packets show them): their mean against Rice's
   average fade duration ``(e^{rho^2} - 1) / (sqrt(2 pi) f_D rho)``, ``rho^2 = -ln(1 - P)``,
   and their 99th, 99.9th percentile and largest over the mean (what ``neighbours.fade_hold``
   must cover);
2. the Doppler an agent could infer on line from its packets alone, inverting Rice's formula
   with the loss fraction and the mean loss run of each 10 s window: mean and spread over the
   windows (the coherence time is then 0.423 / f_D).
"""

from __future__ import annotations

import numpy as np

from radios.fading import FadingField

F_B = 1000.0  #: beacons per second
LINKS = ((0, 1), (2, 3), (4, 5), (6, 7))


def runs(lost: np.ndarray) -> np.ndarray:
    """Lengths (samples) of the runs of True in ``lost``."""
    d = np.diff(np.r_[0, lost.astype(np.int8), 0])
    return np.flatnonzero(d == -1) - np.flatnonzero(d == 1)


def rice_afd(p: float, f_d: float) -> float:
    """Rice's average fade duration (s) below the level of outage ``p`` at Doppler ``f_d`` (Hz)."""
    rho = np.sqrt(-np.log(1.0 - p))
    return float((np.exp(rho**2) - 1.0) / (np.sqrt(2.0 * np.pi) * f_d * rho))


def doppler_from_packets(lost: np.ndarray) -> float:
    """f_D (Hz) from a loss sequence at F_B: Rice's formula inverted with its loss fraction and mean run."""
    r = runs(lost)
    if r.size == 0:
        return float("nan")
    p = float(lost.mean())
    rho = np.sqrt(-np.log(1.0 - p))
    return float((np.exp(rho**2) - 1.0) / (np.sqrt(2.0 * np.pi) * rho * r.mean() / F_B))


def main() -> None:
    t = np.arange(0.0, 600.0, 1.0 / F_B)
    print("| f_D (Hz) | P | loss runs | mean run (s) | Rice AFD (s) | p99 / mean | p99.9 / mean | max / mean "
          "| f_D from 10 s of packets (Hz) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for f_d in (1.0, 3.0, 8.0):
        field = FadingField(f_d, 16, 1, 8)
        h2 = [np.abs(field.gain(a, b, t)) ** 2 for a, b in LINKS]
        for p in (0.05, 0.09, 0.2, 0.35):
            level = -np.log(1.0 - p)
            lost = [x < level for x in h2]
            r = np.concatenate([runs(x) for x in lost]) / F_B
            win = int(10 * F_B)
            est = np.array([doppler_from_packets(x[k:k + win]) for x in lost for k in range(0, x.size, win)])
            print(f"| {f_d:g} | {p:.2f} | {r.size} | {r.mean():.4f} | {rice_afd(p, f_d):.4f} "
                  f"| {np.quantile(r, 0.99) / r.mean():.2f} | {np.quantile(r, 0.999) / r.mean():.2f} "
                  f"| {r.max() / r.mean():.2f} | {np.nanmean(est):.2f} ± {np.nanstd(est):.2f} |")


if __name__ == "__main__":
    main()
