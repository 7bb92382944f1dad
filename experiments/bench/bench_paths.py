"""``cosim`` with one of the medium's one-call paths switched off, to time what each saves
(issue 27): ``FORCE=two-stage`` delivers without a MAC as the route of faults on the medium
does (``MK.fates``, then the rows and the receivers' checks from Python), ``FORCE=mac-staged``
a csma MAC through the MAC's step in Python (``Medium._mac_fates``) instead of
``csma_deliver``. The results are the same (``tests/cosim/test_medium.py``,
``tests/cosim/test_mac_one_pass.py``). Time the whole process, for example
``FORCE=two-stage python experiments/bench/bench_paths.py run --set sim.duration=10 --no-figures``
against the same without ``FORCE``."""

from __future__ import annotations

import os
import sys
from typing import Any

import numpy as np

from cosim.cli import main
from cosim.model.beacon import SNR, rx_width
from cosim.net.medium import Medium


def two_stage(self: Medium, rows: Any, candidates: Any, positions: Any, at: Any) -> Any:
    """:meth:`Medium.deliver` without a MAC, as with faults on the medium (none applied)."""
    rec, ticks, b, snr = self._fates(rows, candidates, positions, at)
    prow = np.empty((b.size, rx_width(rows.shape[1])))
    prow[:, :rows.shape[1]] = rows[b]
    prow[:, SNR] = np.nan if snr is None else snr
    if rec.size:
        ok = self._check(rec, ticks, prow)
        if ok is not None:
            rec, ticks, prow = rec[ok], ticks[ok], prow[ok]
    return rec, ticks, prow


if __name__ == "__main__":
    force = os.environ.get("FORCE", "")
    if force == "two-stage":
        Medium._deliver_one_pass = two_stage  # type: ignore[method-assign]
    elif force == "mac-staged":
        Medium._mac_one_pass = lambda self: False  # type: ignore[method-assign]
    elif force:
        sys.exit(f"FORCE = {force!r}: use two-stage or mac-staged")
    sys.exit(main())
