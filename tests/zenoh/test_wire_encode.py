"""The compiled batch encoder gives the bytes of the one-record encoder, record by record."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.net import wire


@pytest.mark.parametrize("width", [11, 15])
@pytest.mark.parametrize("seed", [10, 11])
def test_encode_entries_equals_encode_entry(seed: int, width: int) -> None:
    """Beacon rows as sent: 11 columns (the origin too), 15 in space (the SNR's and the
    altitude's: 120-byte entries)."""
    rng = np.random.default_rng(seed)
    run = wire.run_hash("encode")
    for _ in range(100):
        k = int(rng.integers(0, 30))
        rows = rng.normal(size=(k, width)) * 100
        rows[rng.random((k, width)) < 0.05] = np.nan
        rows[:, 0] = rng.integers(0, 2**32 - 1, size=k)
        rows[:, 1] = rng.integers(0, 2**20, size=k) * 2.0**32 + rng.integers(0, 2**32, size=k)
        rows[:, 2] = rng.integers(0, 2**40, size=k)
        rows[:, 10] = rng.integers(0, 2**32 - 1, size=k)
        want = b"".join(wire.encode_entry(tuple(r), run, int(r[10])) for r in rows)
        assert wire.encode_entries(rows, run) == want
        assert len(want) == k * wire.layout(2 if width == 11 else 3).entry_size
