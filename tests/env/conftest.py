"""The environment's tests need the ``env`` extra; without it they are skipped, saying so."""

from __future__ import annotations

import importlib.util

import pytest

MISSING = [m for m in ("pettingzoo", "gymnasium") if importlib.util.find_spec(m) is None]
SKIP = pytest.mark.skipif(bool(MISSING), reason=f"cosim.env needs the env extra (pip install -e \".[env]\"): "
                                                f"{', '.join(MISSING)} not installed")

#: the paper's ten agents over 50 ms (links form within the first ticks)
SHORT = ["sim.duration=0.05"]
#: J from the packets with extra loss: a run whose outcome depends on its seed
RANDOM = ["sim.duration=0.05", "esc.j_source=packets", "radio.extra_loss=0.2"]
