"""The MACs wired into the co-simulation: where each saturates, and what that does to
the extremum seeker with J measured from the packets.

1. **Load** (the paper's ten agents, J from the model, 2 s, one seed): beacons offered
   at 10 Hz to 1 kHz per agent over ``radio.mac.preset = "wifi-adhoc"`` (csma, 802.11g
   at 6 Mbit/s; beacons in phase, every agent at the same ticks, and ``csma-random``:
   ``radio.beacon_phase = "random"``) and ``"wirelesshart"`` (tdma, 802.15.4, 10 ms
   slots): the frames each agent gets on the air, those alone on it, what becomes of
   the (beacon, receiver) pairs, the channel's busy fraction and the MAC delay.
2. **Seeker** (the 6-agent chain of experiments/beacon_rate, J from packets, 30 s,
   ``--seeds`` seeds, random beacon phases): no MAC and csma at 1 kHz (saturated) and
   at 250 Hz (within what csma carries), tdma at its slot share (one beacon per 60 ms
   superframe, 16.7 Hz: every beacon carried) and no MAC at that same rate. Mean and
   95 % Student-t interval over the seeds.

    python experiments/mac/wired.py [--jobs 2] [--seeds 5] [--out experiments/mac]

writes ``wired.json`` (every run's summary figures used), ``wired.md`` (the tables) and
``figures/load.png``, ``figures/seeker.png``; ``--report-only`` remakes the last three
from ``wired.json``.
"""

from __future__ import annotations

import argparse
import json
import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from cosim import config
from cosim.sim.kernel import Simulation

PRESET = {"csma": "wifi-adhoc", "csma-random": "wifi-adhoc", "tdma": "wirelesshart"}
LOAD_HZ = (10, 20, 50, 100, 200, 500, 1000)
LOAD_S = 2.0
SLOT_SHARE_HZ = 1000.0 / 60.0  #: six agents, one 10 ms slot each
SEEKER: tuple[tuple[str, float], ...] = (("none", 1000.0), ("csma", 1000.0), ("none", 250.0), ("csma", 250.0),
                                         ("none", SLOT_SHARE_HZ), ("tdma", SLOT_SHARE_HZ))
SEEKER_S = 30.0


def load_sets(kind: str, hz: float) -> list[str]:
    phase = "random" if kind.endswith("random") else "aligned"
    return [f"sim.duration={LOAD_S}", f'radio.mac.preset="{PRESET[kind]}"', f"radio.beacon_hz={hz}",
            f'radio.beacon_phase="{phase}"']


def seeker_sets(kind: str, hz: float, seed: int) -> list[str]:
    mac = [f'radio.mac.preset="{PRESET[kind]}"'] if kind != "none" else []
    return [f"sim.duration={SEEKER_S}", 'scenario.name="chain"', "scenario.n=6", 'esc.j_source="packets"',
            f"radio.beacon_hz={hz!r}", 'radio.beacon_phase="random"', f"run.seed={seed}", *mac]


def run(sets: list[str]) -> dict[str, Any]:
    """The summary of one run (in a worker process)."""
    cfg = config.resolve({}, sets)
    return Simulation(cfg).run().summary


def load_row(kind: str, hz: float, s: dict[str, Any]) -> dict[str, Any]:
    m, pk = s["medium"], s["packets"]
    per = s["n_agents"] * LOAD_S
    ov = sum(m["frames_overlapped"].values())
    lost = pk["lost_by_cause"]
    return {"mac": kind, "offered_hz": hz, "sent_hz": m["frames_sent"] / per,
            "alone_hz": (m["frames_sent"] - ov) / per,
            "delivered": pk["delivered"] / pk["sent"], "collided": (lost["collided"] + lost["half_duplex"]) / pk["sent"],
            "queue_dropped": lost["queue_dropped"] / pk["sent"], "outage": lost["outage"] / pk["sent"],
            "busy": m["busy_fraction"], "delay_ms": m["mac_delay_mean_ms"]}


def mean_ci(values: list[float]) -> tuple[float, float]:
    """Mean and the half-width of its 95 % Student-t interval."""
    from scipy.stats import t as student_t

    n = len(values)
    mean = sum(values) / n
    if n < 2:
        return mean, math.nan
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    return mean, float(student_t.ppf(0.975, n - 1)) * sd / math.sqrt(n)


def seeker_row(kind: str, hz: float, runs: list[dict[str, Any]]) -> dict[str, Any]:
    conv = [s["convergence_time_s"] for s in runs if s["convergence_time_s"] is not None]
    row: dict[str, Any] = {"mac": kind, "hz": hz, "n": len(runs), "converged": len(conv),
                           "t_conv": mean_ci(conv) if conv else None}
    for key in ("estimate_error_median", "spacing_median", "outage_estimate_error"):
        row[key] = mean_ci([float(s[key]) for s in runs])
    row["delivered"] = mean_ci([s["packets"]["delivered"] / s["packets"]["sent"] for s in runs])
    lost = [s["packets"]["lost_by_cause"] for s in runs]
    row["mac_lost"] = mean_ci([(x.get("collided", 0) + x.get("half_duplex", 0) + x.get("queue_dropped", 0))
                               / s["packets"]["sent"] for x, s in zip(lost, runs, strict=True)])
    if kind != "none":
        row["delay_ms"] = mean_ci([s["medium"]["mac_delay_mean_ms"] for s in runs])
    return row


def _pm(v: tuple[float, float], scale: float = 1.0, digits: int = 3) -> str:
    return f"{v[0] * scale:.{digits}g} ± {v[1] * scale:.2g}"


def tables(load: list[dict[str, Any]], seeker: list[dict[str, Any]]) -> str:
    out = ["## Load (paper's ten agents, 2 s)", "",
           "| MAC | offered (Hz/agent) | on the air (Hz/agent) | alone on it | pairs delivered | collided | "
           "queue-dropped | outage | busy | MAC delay (ms) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in load:
        out.append(f"| {r['mac']} | {r['offered_hz']:g} | {r['sent_hz']:.4g} | {r['alone_hz']:.4g} | "
                   f"{r['delivered']:.3f} | {r['collided']:.3f} | {r['queue_dropped']:.3f} | {r['outage']:.3f} | "
                   f"{r['busy']:.3f} | {r['delay_ms']:.3g} |")
    out += ["", f"## Seeker (6-agent chain, J from packets, {SEEKER_S:g} s; mean ± 95 % CI over seeds)", "",
            "| MAC | beacons (Hz) | median estimate error (%) | converged | at (s) | median spacing (m) | "
            "pairs delivered | lost to the MAC | outage estimate error | MAC delay (ms) |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for r in seeker:
        t = _pm(r["t_conv"], digits=3) if r["t_conv"] else "-"
        d = _pm(r["delay_ms"]) if "delay_ms" in r else "-"
        out.append(f"| {r['mac']} | {r['hz']:.4g} | {_pm(r['estimate_error_median'], 100)} | "
                   f"{r['converged']}/{r['n']} | {t} | {_pm(r['spacing_median'])} | {_pm(r['delivered'])} | "
                   f"{_pm(r['mac_lost'])} | {_pm(r['outage_estimate_error'])} | {d} |")
    return "\n".join(out) + "\n"


def figures(load: list[dict[str, Any]], seeker: list[dict[str, Any]], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    hz = list(LOAD_HZ)
    a.plot(hz, hz, "k:", label="offered (no MAC)")
    for kind, c in (("csma", "C0"), ("csma-random", "C2"), ("tdma", "C1")):
        rows = [r for r in load if r["mac"] == kind]
        a.plot(hz, [r["sent_hz"] for r in rows], "-o", color=c, label=f"{kind}: on the air")
        a.plot(hz, [r["alone_hz"] for r in rows], "--", color=c, label=f"{kind}: alone on the air")
        b.plot(hz, [r["delivered"] for r in rows], "-o", color=c, label=f"{kind}: delivered")
        b.plot(hz, [r["collided"] for r in rows], "--", color=c, label=f"{kind}: collided")
        b.plot(hz, [r["queue_dropped"] for r in rows], ":", color=c, label=f"{kind}: queue-dropped")
    for ax in (a, b):
        ax.set_xscale("log")
        ax.set_xlabel("beacons offered per agent (Hz)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    a.set_yscale("log")
    a.set_ylabel("frames per agent per second")
    b.set_ylabel("share of (beacon, receiver) pairs")
    a.set_title("ten agents: what each MAC carries")
    b.set_title("what becomes of the pairs")
    fig.tight_layout()
    fig.savefig(out / "load.png", dpi=90)
    fig2, ax2 = plt.subplots(figsize=(6, 3.5))
    labels = [f"{r['mac']}\n{r['hz']:.4g} Hz" for r in seeker]
    ax2.errorbar(range(len(seeker)), [100 * r["estimate_error_median"][0] for r in seeker],
                 yerr=[100 * r["estimate_error_median"][1] for r in seeker], fmt="o", capsize=4)
    ax2.axhline(2.0, color="k", ls=":", lw=1, label="converged: within 2 %")
    ax2.set_xticks(range(len(seeker)), labels)
    ax2.set_ylabel(f"median estimate error at {SEEKER_S:g} s (%)")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    fig2.tight_layout()
    fig2.savefig(out / "seeker.png", dpi=90)


def _keep(s: dict[str, Any]) -> dict[str, Any]:
    """What the tables use of a run's summary."""
    keys = ("n_agents", "convergence_time_s", "estimate_error_median", "spacing_median", "outage_estimate_error")
    return {**{k: s[k] for k in keys}, "packets": s["packets"], **({"medium": s["medium"]} if "medium" in s else {})}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent)
    ap.add_argument("--report-only", action="store_true", help="tables and figures from wired.json")
    args = ap.parse_args(argv)
    load_specs = [(k, hz) for k in ("csma", "csma-random", "tdma") for hz in LOAD_HZ]
    seek_specs = [(k, hz, seed) for k, hz in SEEKER for seed in range(1, args.seeds + 1)]
    raw = args.out / "wired.json"
    if args.report_only:
        saved = json.loads(raw.read_text())
        load_sums, seek_sums = saved["load"], saved["seeker"]
        seek_specs = [(str(k), float(hz), int(s)) for k, hz, s in saved["seeker_specs"]]
    else:
        with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as ex:
            load_sums = [_keep(s) for s in ex.map(run, [load_sets(k, hz) for k, hz in load_specs])]
            seek_sums = [_keep(s) for s in ex.map(run, [seeker_sets(k, hz, s) for k, hz, s in seek_specs])]
        raw.write_text(json.dumps({"load": load_sums, "seeker": seek_sums, "seeker_specs": seek_specs}) + "\n")
    load = [load_row(k, hz, s) for (k, hz), s in zip(load_specs, load_sums, strict=True)]
    seeker = [seeker_row(k, hz, [s for (k2, hz2, _), s in zip(seek_specs, seek_sums, strict=True)
                                 if (k2, hz2) == (k, hz)]) for k, hz in SEEKER]
    text = tables(load, seeker)
    (args.out / "wired.md").write_text(text)
    (args.out / "figures").mkdir(parents=True, exist_ok=True)
    figures(load, seeker, args.out / "figures")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
