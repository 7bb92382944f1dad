"""Issue 29: what a link's packets allow under Clarke fading, whatever the seeker (a computed bound).

    python experiments/measured_esc/fade_bound.py

Successive samples of the fading power |h|^2 of a Clarke channel at Doppler f_D are correlated as
``rho(tau) = J0(2 pi f_D tau)^2``, so T seconds of packets at any rate carry fewer independent
samples than packets. Two counts of them (at 1 kHz of beacons, many packets per coherence time):

* **the level** (any outage or mean-SNR estimate from T s): ``N_eff(T) = T / (2 int_0^T (1 - tau/T)
  rho(tau) dtau)``. The integral of J0^2 diverges (as ln T / (2 pi^2 f_D)), so N_eff grows a little
  slower than T;
* **at the dither's frequency** omega0 (what a dithered seeker demodulates): the packets' noise
  there is ``2 int_0^inf rho cos(omega0 tau) dtau = K(m) / (pi^2 f_D)`` per second (Gradshteyn
  6.672.3; K the complete elliptic integral, ``m = 1 - (omega0 / (4 pi f_D))^2``), i.e.
  ``pi^2 f_D / K(m)`` independent samples a second; zero noise above ``omega0 = 4 pi f_D`` (the
  band of |h|^2 ends at 2 f_D), where only what this linear count leaves out remains (the
  estimator's nonlinearity, its Jensen bias, the losses' censoring).

Either count goes into :func:`dense.time_needed` (the Cramér-Rao bound of the slope of ln J from
packets that carry their SNR, through J's curvature at r*: the TDMA bound of ``dense.py``) for the
seconds a link must spend at r* for the median <= 3 % and the worst of the layout's links <= 10 %
(18 directed links for the chain, 30 for Gabriel); and, at 60 s less the time a link takes to reach
r* (``ARRIVE``), the median error that bound allows, against the rows measured (``out/targets/``).
"""

from __future__ import annotations

import csv
import math
import sys
from pathlib import Path

import numpy as np
from scipy import optimize, special

sys.path.insert(0, str(Path(__file__).resolve().parent))
import dense  # the TDMA bound's function, next to this file
import targets as T

LINKS = {"chain": 18, "gabriel": 30}  #: directed links (one estimate each): chain 9 x 2, Gabriel about 15 x 2
ARRIVE = 15.0  #: s: when the links are at r* in the 1 to 20 Hz rows (the median first falls to 2 to 3 %)
#: Doppler (Hz) -> the rows measured of it (targets/<name>_<layout>.toml)
ROWS = {1.0: "doppler1", 3.0: "doppler3", 8.0: "correlated", 20.0: "doppler20"}


def level_samples(f_d: float, t: float, step: float = 1e-3) -> float:
    """N_eff: the independent samples of the fading power in ``t`` s of packets at Doppler ``f_d`` Hz."""
    tau = np.arange(0.0, t, step)
    w = (1.0 - tau / t) * special.j0(2.0 * math.pi * f_d * tau) ** 2
    return t / (2.0 * float(np.sum(w) * step - 0.5 * step))  # the trapezoid's end at tau = 0


def dither_rate(f_d: float, omega0: float) -> float:
    """Independent samples a second of the fading power at the dither's frequency ``omega0`` (rad/s)
    at Doppler ``f_d`` Hz: ``pi^2 f_D / K(m)``; inf above the band of |h|^2 (4 pi f_D rad/s)."""
    b = omega0 / (4.0 * math.pi * f_d)
    if b >= 1.0:
        return math.inf
    return math.pi**2 * f_d / float(special.ellipk(1.0 - b * b))


def level_time(f_d: float, links: int, a: float = 3.0) -> float:
    """Seconds at r* a link needs for the targets if its estimate had the level's N_eff."""
    need = dense.time_needed(1.0, a, links)  # independent samples needed
    return float(optimize.brentq(lambda t: level_samples(f_d, t) - need, 1e-2, 1e5))


def auto_dither(f_d: float) -> tuple[float, float]:
    """``(a, omega0)`` that ``esc.tuning = "auto"`` sets for J from packets at Doppler ``f_d``."""
    from cosim import config

    cfg = config.resolve({}, ['radio.outage="correlated"', f"radio.doppler_hz={f_d}", 'esc.j_source="packets"'])
    return float(cfg["esc"]["a"]), float(cfg["esc"]["omega0"])


def measured(name: str) -> str:
    """The measured median / worst link of sweep ``name`` (mean over its seeds), or a dash."""
    path = T.OUT / name / "results.csv"
    if not path.exists():
        return "–"
    with path.open() as f:
        rs = [r for r in csv.DictReader(f) if r["status"] == "ok"]
    med = np.mean([float(r["estimate_error_median"]) for r in rs])
    mx = np.mean([float(r["estimate_error_max"]) for r in rs])
    return f"{100 * med:.2f} / {100 * mx:.1f} % ({len(rs)})"


def row(f_d: float, lay: str) -> str:
    a, w = auto_dither(f_d)
    links = LINKS[lay]
    need = dense.time_needed(1.0, a, links)
    rate = dither_rate(f_d, w)
    t_dither = need / rate
    sigma = dense.seeker_bound(a, links).sigma
    # the median |error| the dither's count allows after 60 s less the arrival: 0.674 sigma_e, sigma_e ~ 1/sqrt(T)
    med = 0.674 * sigma * math.sqrt(t_dither / (60.0 - ARRIVE))
    return (f"| {f_d:g} | {lay} | {0.423 / f_d:.3f} | {level_samples(f_d, 60.0) / 60.0:.2f} | {level_time(f_d, links, a):.0f} "
            f"| {w:.2f} | {rate:.2f} | {t_dither:.1f} | {100 * med:.2f} % | {measured(f'{ROWS[f_d]}_{lay}')} |")


def main() -> None:
    n = dense.seeker_bound(3.0, LINKS["chain"])
    print(f"r* = {n.r_star:.2f} m, P_out(r*) = {n.p:.3f}, kappa = {n.kappa:.2f}, CRB of ln J per packet "
          f"{n.crlb_ln_j:.2e}; independent samples needed at r* (a = 3 m): chain "
          f"{dense.time_needed(1.0, 3.0, LINKS['chain']):.0f}, Gabriel {dense.time_needed(1.0, 3.0, LINKS['gabriel']):.0f}\n")
    print("| f_D (Hz) | layout | coherence (s) | level: N_eff / s over 60 s | level: T needed (s) "
          "| auto's omega0 (rad/s) | at omega0: samples / s | at omega0: T needed (s) "
          f"| median the bound allows at 60 s ({60 - ARRIVE:g} s at r*) | measured median / worst (seeds) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for f_d in ROWS:
        for lay in LINKS:
            if (T.HERE / "targets" / f"{ROWS[f_d]}_{lay}.toml").exists():
                print(row(f_d, lay))


if __name__ == "__main__":
    main()
