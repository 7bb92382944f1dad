"""What a compiled call costs for each way of passing a kernel's parameters (issue 27): the
36 positional arguments ``MK.deliver`` took, namedtuples, plain tuples, and a float64
parameter vector indexed by an ``IntEnum`` beside a tuple of arrays (the style chosen,
``cosim.net._medium_kernel.Par``). Each kernel reads one field and returns, so the figure
is numba's dispatch (typing and unboxing of the arguments), in us per call, the best of 5
rounds. ``python experiments/bench/bench_kernel_args.py``"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from numba import njit


class Link(NamedTuple):
    prefix: np.ndarray
    outage_c: float
    nu_p: float
    use_outage: bool
    p_extra: float
    delay_code: int
    dp: np.ndarray
    fifo: bool
    last_arrival: np.ndarray
    mem: Any


class Snr(NamedTuple):
    on: bool
    fd: Any
    faded: bool
    snr0_db: float
    r0: float
    report: np.ndarray


class Checks(NamedTuple):
    n_agents: int
    origin_col: int
    arena: float
    max_delay: float
    tolerance: float
    beacon_ticks: int
    dt: float


@njit
def positional(rows, cand, pos, at, cutoff, prefix, outage_c, nu_p, use_outage, p_extra, delay_code, dp,  # type: ignore[no-untyped-def]
               fifo, last_arrival, mem, dt, counts, snr_on, fd, faded, snr0_db, r0, report, n_agents, origin_col,
               arena, max_delay, tolerance, beacon_ticks, rejected, out_r, out_t, out_rows, pb, pr, pd):
    return rows[0] + outage_c + beacon_ticks + counts[0]


@njit
def named(rows, cand, pos, at, link, snr, chk, counts, rejected, out_r, out_t, out_rows, pb, pr, pd):  # type: ignore[no-untyped-def]
    return rows[0] + link.outage_c + chk.beacon_ticks + counts[0]


@njit
def tuples(rows, cand, pos, at, link, snr, chk, counts, rejected, out_r, out_t, out_rows, pb, pr, pd):  # type: ignore[no-untyped-def]
    return rows[0] + link[1] + chk[5] + counts[0]


@njit
def vector(rows, cand, pos, at, pairs, par, arrays, counts, out):  # type: ignore[no-untyped-def]
    return rows[0] + par[2] + par[20] + counts[0]


def per_call_us(f: Callable[..., Any], *args: Any, n: int = 20000) -> float:
    f(*args)
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n):
            f(*args)
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def main() -> None:
    a = np.zeros(10)
    i = np.zeros(10, dtype=np.int64)
    mem = (np.zeros(3), np.zeros(2, dtype=np.int64), None)
    fd = (a, a, np.zeros(2, dtype=np.uint8), a, a)
    link = Link(a, 1.0, 2.0, True, 0.0, 1, a, False, a, mem)
    snr = Snr(False, fd, False, 1.0, 2.0, a)
    chk = Checks(10, 5, 1e5, 0.1, 1e-3, 10, 0.01)
    par = np.zeros(24)
    arrays = (a, a, a, mem, fd, (0, a, np.zeros(1, dtype=np.bool_)))
    rows = {
        "36 positional arguments": per_call_us(positional, a, i, a, i, 1.0, *link, 0.01, i, *snr, 10, 5, 1e5, 0.1,
                                               1e-3, 10, i, i, i, a, i, i, a),
        "namedtuples (15 arguments)": per_call_us(named, a, i, a, i, link, snr, chk, i, i, i, i, a, i, i, a),
        "plain tuples (15 arguments)": per_call_us(tuples, a, i, a, i, tuple(link), tuple(snr), tuple(chk), i, i, i,
                                                   i, a, i, i, a),
        "parameter vector + arrays (9)": per_call_us(vector, a, i, a, i, (i, i, a), par, arrays, i, (i, i, a, i)),
    }
    for name, us in rows.items():
        print(f"{name:32s} {us:.2f} us")

if __name__ == "__main__":
    main()
