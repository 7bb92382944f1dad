"""Benchmark of the link observer's cost per packet, by estimator kind (not a test).

One link's beacons at 1 kHz from the radio's i.i.d. Rayleigh draws at the distance of
outage ``--p_out``; the received ones (seq, send time, 1 dB SNR report) are fed to
the compiled observer in one compiled loop (``observe_packet_snr``, or
``observe_packet`` for the existing interface), as the agents' tick does; the missed
ones are accounted for from the sequence gaps. Reported: nanoseconds per received
packet and per beacon sent (gaps included), best and median of ``--repeat`` runs,
the cases interleaved, with the load average before and after (on a shared machine
compare kinds within one run, not across runs).

    python experiments/bench/bench_estimators.py [--packets 2000000] [--repeat 7] [--p_out 0.1] [--cpu 0]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from radios import Radio, RadioParams, SnrReport
from radios import kernels as E
from radios.channel import r_x_from_zeta
from radios.estimators import EstimatorParams
from radios.kernels import jit


@jit
def feed(row: np.ndarray, win: np.ndarray, ep: np.ndarray, seqs: np.ndarray, ts: np.ndarray,
         snrs: np.ndarray, with_snr: bool) -> float:
    """Every received packet of the link through the observer; the final estimate."""
    for i in range(seqs.shape[0]):
        if with_snr:
            E.observe_packet_snr(row, win, ep, i == 0, seqs[i], ts[i], snrs[i])
        else:
            E.observe_packet(row, win, ep, i == 0, seqs[i], ts[i])
    return E.est_value(row, ep)


def stream(p_out: float, n: int, seed: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(seq, t_send, 1 dB report) of the received beacons among ``n`` sent at 1 kHz."""
    radio = Radio(RadioParams(), seed, 2)
    seq = np.arange(n, dtype=np.int64)
    rx = np.ones(n, dtype=np.int64)
    d = np.full(n, r_x_from_zeta(p_out, radio.params.channel))
    ok = radio.decide_pairs(np.zeros(n, dtype=np.int64), seq, seq * 1e-3, rx, d).delivered
    snr = SnrReport().quantise(radio.received_snr_db(np.zeros(n, dtype=np.int64), seq, rx, d))
    ok[0] = True
    return seq[ok].astype(np.float64), seq[ok] * 1e-3, snr[ok]


CASES = {
    "ewma, observe_packet": (EstimatorParams("ewma"), False),
    "ewma, observe_packet_snr": (EstimatorParams("ewma"), True),
    "window, observe_packet_snr": (EstimatorParams("window"), True),
    "ewma_time": (EstimatorParams("ewma_time", tau=1.0), True),
    "snr, no reports": (EstimatorParams("snr", tau=1.0), False),
    "snr, 1 dB reports": (EstimatorParams("snr", tau=1.0), True),
    "snr, exact reports": (EstimatorParams("snr", tau=1.0, report=None), True),
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--packets", type=int, default=2_000_000, help="beacons sent per run")
    ap.add_argument("--repeat", type=int, default=7, help="timed runs per case")
    ap.add_argument("--p_out", type=float, default=0.1, help="outage of the link")
    ap.add_argument("--cpu", type=int, default=None, help="pin the process to this CPU")
    args = ap.parse_args(argv)
    if args.cpu is not None:
        os.sched_setaffinity(0, {args.cpu})
    seqs, ts, snrs = stream(args.p_out, args.packets)
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{args.packets:,} beacons at 1 kHz, P_out {args.p_out:g}: {seqs.size:,} received; "
          f"best and median of {args.repeat} runs")
    print(f"{'case':28s} {'ns/received (best)':>19s} {'median':>8s} {'ns/beacon (best)':>17s} "
          f"{'vs ewma':>8s}")
    setup = {}
    for name, (params, with_snr) in CASES.items():
        ep = params.array()
        row, win = np.zeros(E.ROW), np.zeros(params.window)
        feed(row, win, ep, seqs[:10], ts[:10], snrs[:10], with_snr)  # compile / load the cache
        setup[name] = (ep, row, win, with_snr)
    times: dict[str, list[float]] = {name: [] for name in CASES}
    values = {}
    for _ in range(args.repeat):  # cases interleaved: a change of load hits them all
        for name, (ep, row, win, with_snr) in setup.items():
            row[:] = 0.0
            t0 = time.perf_counter()
            values[name] = feed(row, win, ep, seqs, ts, snrs, with_snr)
            times[name].append(time.perf_counter() - t0)
    base = min(times["ewma, observe_packet"])
    for name, ts_ in times.items():
        best, med = min(ts_), statistics.median(ts_)
        print(f"{name:28s} {1e9 * best / seqs.size:19.1f} {1e9 * med / seqs.size:8.1f} "
              f"{1e9 * best / args.packets:17.1f} {best / base:8.2f}   (estimate {values[name]:.4f})")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
