"""Packet-level co-simulation of distributed extremum seeking and cooperative control.

The kernel (SimPy), agents, control law and extremum seeker, transports
(in-process and eclipse-zenoh), deployment, experiment runner and CLI. The
radio it talks through lives in the separate package :mod:`radios`.

The public API, in one import (each name is loaded on first use, so ``import
cosim`` stays cheap)::

    import cosim

    cfg = cosim.load("my.toml", ["sim.duration=5"], seed=3)  # or cosim.resolve({...})
    result = cosim.Simulation(cfg).run()                     # a cosim.Result
    result.summary["rtf"], result.timeseries["positions"]

A bad key or value raises :class:`cosim.ConfigError` naming it.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: public name -> the module that defines it
_API = {
    "Simulation": "cosim.sim.kernel",
    "Result": "cosim.sim.kernel",
    "load": "cosim.config.resolve",
    "resolve": "cosim.config.resolve",
    "ConfigError": "cosim.errors",
}
__all__ = ["ConfigError", "Result", "Simulation", "__version__", "load", "resolve"]

if TYPE_CHECKING:
    from cosim.config.resolve import load, resolve
    from cosim.errors import ConfigError
    from cosim.sim.kernel import Result, Simulation


def __getattr__(name: str) -> Any:
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'cosim' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))
