"""The time spent inside compiled functions: every numba dispatcher of some modules
wrapped by a timer for the length of one call, the timer's own cost taken off (used by
``bench_floor.py`` and ``bench_env.py``; imports nothing of cosim, so that a benchmark
may import cosim from the tree it measures)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from types import ModuleType
from typing import Any, TypeVar

T = TypeVar("T")


def timed_compiled(modules: Iterable[ModuleType], run: Callable[[], T]) -> tuple[T, dict[str, tuple[int, float]]]:
    """``run()`` with every numba dispatcher of ``modules`` timed: its result, and per
    function (``module.name``) its calls and the time inside it (s), less the half of the
    timer's cost that falls inside (measured on a call that does nothing)."""
    inside: dict[str, list[float]] = {}
    clock = time.perf_counter

    def timed(name: str, f: Callable[..., Any]) -> Callable[..., Any]:
        acc = inside.setdefault(name, [0, 0.0])

        def g(*a: Any) -> Any:
            t0 = clock()
            r = f(*a)
            acc[1] += clock() - t0
            acc[0] += 1
            return r
        return g

    saved: list[tuple[ModuleType, str, Any]] = []
    for mod in modules:
        for name, f in vars(mod).items():
            if hasattr(f, "py_func"):  # a numba dispatcher
                saved.append((mod, name, f))
                setattr(mod, name, timed(f"{mod.__name__.rsplit('.', 1)[-1]}.{name}", f))
    try:
        out = run()
    finally:
        for mod, name, f in saved:
            setattr(mod, name, f)
    noop = timed("noop", lambda *a: None)
    t0 = clock()
    for _ in range(100_000):
        noop(1, 2, 3)
    half = (clock() - t0) / 100_000 / 2  # the clock is read at each end: about half falls inside
    inside.pop("noop")
    return out, {k: (int(n), t - n * half) for k, (n, t) in inside.items() if n}
