"""The paper's scenario and its seeker over the ns-3 backend, beside the emulated MAC.

The paper's ten agents (SPEC 1), J from packets, 100 Hz beacons from a random phase with
a send jitter of up to 999 us (beacons off the tick grid, as real stations send: in phase,
802.11's access at once on an idle medium makes every station send together), 30 s, the
802.11g ad hoc PHY/MAC, over

* ``ns3``: ``radio.backend = "ns3"`` (ns-3 3.44: its DCF, YANS PHY, log-distance loss);
* ``802.11g-adhoc``: the emulated csma with ns-3's profile, on the paper's outage model;
* ``bianchi``: the emulated csma of the ``wifi-adhoc`` preset (Bianchi's fixed window);
* with ``--ns3-tx-dbm``: ns-3 again at these transmit powers (ns-3's default, 16 dBm, hears
  nothing beyond ~51.5 m, short of the paper's r* = 68 m; 30 dBm hears to ~150 m).

Prints a Markdown table: the seeker's figures (median and worst link estimate error,
connectivity, links at the end, J), the packets delivered, and the wall time of each run
(the kernels loaded before the clock starts; the load average beside it).

    python experiments/mac/seeker_ns3.py [--seconds 30] [--seed 1] [--ns3-tx-dbm 30] [--out seeker_ns3.json]

Needs the ns3 extra (``pip install -e ".[ns3]"``). J is the paper's, g(r) (1 - P(r)) at
each final link's true spacing, averaged over the final links (the objective the seeker
climbs; its maximum, at r*, beside it).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

COMMON = ['esc.j_source="packets"', "radio.beacon_hz=100", 'radio.beacon_phase="random"',
          "radio.mac.send_jitter_us=999"]
RADIOS = {
    "ns3": ['radio.backend="ns3"'],
    "802.11g-adhoc": ['radio.mac.preset="wifi-adhoc"', 'radio.mac.profile="802.11g-adhoc"'],
    "bianchi": ['radio.mac.preset="wifi-adhoc"'],
}


def run(radio: str, seconds: float, seed: int, tx_dbm: float | None = None) -> dict[str, Any]:
    """One run over ``radio`` (a key of RADIOS): its figures; ``tx_dbm``: the transmit power
    (dBm, ``radio.propagation.tx_power_dbm``) instead of ns-3's default."""
    import dataclasses

    from cosim import config
    from cosim.sim.kernel import Simulation
    from radios import channel

    power = [] if tx_dbm is None else [f"radio.propagation.tx_power_dbm={tx_dbm}"]
    cfg = config.resolve({}, [*COMMON, *RADIOS[radio], *power, f"sim.duration={seconds}", f"run.seed={seed}"])
    sim = Simulation(cfg)
    p_ns3 = sim.medium.ns3 if radio == "ns3" else None  # type: ignore[attr-defined]
    try:
        sim.warm_up()
        res = sim.run()
    finally:
        sim.close()
    s, ts = res.summary, res.timeseries
    last = ts["link_sample"] == ts["t"].size - 1  # the links of the final sample
    p = sim.params.channel
    j = channel.index(ts["spacing"][last], p) if last.any() else np.zeros(0)
    pk = s["packets"]
    name = radio if p_ns3 is None or tx_dbm is None else f"{radio} at {tx_dbm:g} dBm"
    return {"radio": name, "seed": seed, "ns3": None if p_ns3 is None else dataclasses.asdict(p_ns3), "seconds": seconds, "sets": [*COMMON, *RADIOS[radio]],
            "estimate_error_median": s["estimate_error_median"], "estimate_error_max": s["estimate_error_max"],
            "connected_throughout": s["connected_throughout"], "lambda2_min": s["lambda2_min"],
            "links_final": s["links_final"], "spacing_median": s["spacing_median"],
            "j_mean": float(j.mean()) if j.size else None, "j_star": float(channel.index(p.r_star, p)),
            "delivered": pk["delivered"] / pk["sent"] if pk["sent"] else None,
            "wall_s": s["wall_time_s"], "load": os.getloadavg()}


def _f(x: float | None, fmt: str = ".3f") -> str:
    """``x`` as ``fmt``, or "-" (None: no link to measure it on)."""
    return "-" if x is None else format(x, fmt)


def table(rows: list[dict[str, Any]]) -> str:
    """The Markdown table of the runs."""
    out = ["| radio | estimate error median / worst | connected throughout | lambda2 min | links at end | "
           "median spacing (m) | J mean (J at r*) | pairs delivered | wall (s) | load average |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['radio']} | {_f(r['estimate_error_median'])} / {_f(r['estimate_error_max'])} | "
                   f"{r['connected_throughout']} | {_f(r['lambda2_min'], '.3g')} | {r['links_final']} | "
                   f"{_f(r['spacing_median'], '.1f')} | {_f(r['j_mean'], '.3g')} ({r['j_star']:.3g}) | "
                   f"{_f(r['delivered'])} | "
                   f"{r['wall_s']:.1f} | {' '.join(f'{x:.1f}' for x in r['load'])} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--radios", nargs="+", default=list(RADIOS), choices=list(RADIOS))
    ap.add_argument("--ns3-tx-dbm", type=float, nargs="*", default=[],
                    help="also ns-3 at these transmit powers, dBm (30: a 1 W station, heard to ~150 m)")
    ap.add_argument("--out", type=Path, default=None, help="also write the figures as JSON (atomically)")
    a = ap.parse_args(argv)
    if not a.seconds > 0:
        print(f"--seconds must be > 0, got {a.seconds}", file=sys.stderr)
        return 2
    from cosim.net import ns3

    if "ns3" in a.radios and not ns3.available():
        print(f"--radios ns3 needs the ns3 wheel: {ns3.EXTRA}", file=sys.stderr)
        return 2
    rows = [run(r, a.seconds, a.seed) for r in a.radios]
    rows += [run("ns3", a.seconds, a.seed, tx) for tx in a.ns3_tx_dbm]
    if a.out is not None:
        fd, tmp = tempfile.mkstemp(dir=a.out.resolve().parent, prefix=a.out.name, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            json.dump(rows, f, indent=1)
        os.replace(tmp, a.out)
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
