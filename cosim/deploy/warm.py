"""Loading every compiled kernel a deployed run uses before its clock starts (the
zygote does it once for all its agent processes; a ``cosim agent`` of its own, itself).

A compiled kernel is loaded from numba's cache (or compiled) at its first call with
each signature, which takes tens of milliseconds, and much more on a loaded machine: in
a paced run, a process that does it in its first windows starts behind the wall clock.
So the warm-up runs what an agent process will run:

* the whole team in process (:func:`cosim.sim.kernel.warm_up`, what ``cosim run`` loads);
* one window of two ticks through the medium the way a process decides one (its own
  beacons and the others' put in order, the true positions of every send tick of the
  window, a C-contiguous block), filed by send tick into a ring and opened;
* the wire's decoders.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from cosim.config.runspec import RunSpec
from radios import kernels as E

Cfg = dict[str, dict[str, Any]]


def warm_up(run: RunSpec | Cfg, progress: E.CompileProgress | None = None) -> float:
    """Load (or compile) the kernels a process of a deployed run of ``run`` calls;
    ``progress``: see :func:`radios.kernels.compiling`. Returns the seconds it took."""
    from cosim import config
    from cosim.net import wire_check
    from cosim.sim import kernel

    t0 = time.perf_counter()
    s = config.spec(run)
    with E.compiling(progress):
        kernel.warm_up(s)
        _window(s)
        wire_check.warm_up()
    return time.perf_counter() - t0


def _window(run: RunSpec) -> None:
    """A window of two ticks of every agent's beacons, decided as a process decides it (in
    space, rows with the altitude and positions of three coordinates)."""
    from cosim.config import build
    from cosim.model.beacon import SNR, WIDTH, WIDTH_3D, Col
    from cosim.net import _medium_kernel as MK
    from cosim.net.transport import DeliveryRing

    medium = build.medium(run.table)
    pos = np.array(run.team.positions, dtype=np.float64)
    n, dt, span = pos.shape[0], run.time.dt, 2
    space = pos.shape[1] == 3
    rows = np.zeros((n * span, WIDTH_3D if space else WIDTH))
    for t in range(span):
        r = rows[t * n:(t + 1) * n]
        r[:, Col.SENDER] = r[:, Col.ORIGIN] = np.arange(n)
        r[:, Col.SEQ], r[:, Col.TICK], r[:, Col.T_SEND] = t, t, t * dt
        r[:, Col.X:Col.Y + 1] = r[:, Col.TX:Col.TY + 1] = pos[:, :2]
        if space:
            r[:, SNR] = np.nan
            r[:, Col.Z] = r[:, Col.TZ] = pos[:, 2]
    hist = np.ascontiguousarray(np.repeat(pos[None], span, axis=0))
    at = np.empty(rows.shape[0], dtype=np.int64)
    MK.window_rows(rows[:n], rows[n:], int(Col.ORIGIN), 0, np.empty_like(rows), at)  # this process's and the others'
    at = rows[:, Col.TICK].astype(np.int64)
    rec, vis, prow = medium.deliver(rows, np.arange(n, dtype=np.int64), hist, at, span=(0, span))
    ring = DeliveryRing()
    st = prow[:, Col.TICK]
    for t in range(span):
        m = st == t
        ring.add(rec[m], vis[m], prow[m])
    for t in np.unique(vis).tolist():
        ring.open(int(t))
