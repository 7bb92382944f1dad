"""The project's numba decorator, with an on-disk cache that cannot go stale.

numba checks a cached function against its own source file only, so a compiled
function that inlines another one from a different file would keep the old code
after that file is edited. :func:`jit` caches every function of ``radios``, and of
the packages that call :func:`share_cache` (a package whose compiled code inlines
radios' own, before its first :func:`jit`), under one stamp: a hash of the source of
every module that compiled code reads (any module of these packages that holds a
compiled function or an ``IntEnum`` layout, see :func:`kernel_sources`). Editing any
of them recompiles everything once. The stamp is computed the first time a cache is
looked at. It is applied through numba's cache-locator hook
(``CacheImpl._locator_classes``), and only to files of these packages; other code's
caching is untouched.

A kernel is compiled (or loaded from the cache) at its first call with each signature.
:func:`compile_seconds` is how long this process has spent compiling, and
:func:`compiling` reports each kernel as it compiles, with how many a first call will
compile in all (:func:`pending`: a static call graph, less what is compiled or cached).

Without numba the functions run unchanged as (slow) Python.
"""

from __future__ import annotations

import hashlib
import pickle
import re
import time
import types
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import cache
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])
#: called as kernels compile: (compiled so far, to compile in all, the kernel's name)
CompileProgress = Callable[[int, int, str], None]

#: the packages (their folders) whose compiled code shares one cache stamp: radios, then
#: those of :func:`share_cache` in the order they came
PACKAGES: list[Path] = [Path(__file__).resolve().parent]
_READ_BY_KERNELS = re.compile(rb"@(\w+\.)*jit(_inline)?\b|\bIntEnum\b")  # @jit, @K.jit, ...: compiled


def share_cache(package: str | Path) -> None:
    """Put the compiled code of the package in folder ``package`` under radios' cache
    stamp, its kernel sources hashed with radios' own (:func:`stamp`). Called by a
    package whose compiled functions call radios' (numba inlines them) before its first
    :func:`jit`; calling it again changes nothing."""
    p = Path(package).resolve()
    if p not in PACKAGES:
        PACKAGES.append(p)
        stamp.cache_clear()


def kernel_sources() -> list[Path]:
    """Every module whose names compiled code may read: those with a compiled function
    (``@jit``) or an ``IntEnum`` layout, in every package of :data:`PACKAGES`, sorted."""
    out = []
    for pkg in PACKAGES:
        if pkg.is_dir():
            out += [p for p in sorted(pkg.rglob("*.py")) if _READ_BY_KERNELS.search(p.read_bytes())]
    return out


@cache
def stamp() -> str:
    """SHA-256 over the path (relative to its package) and bytes of every kernel source."""
    h = hashlib.sha256()
    for p in kernel_sources():
        pkg = next(k for k in PACKAGES if p.is_relative_to(k))
        h.update(f"{pkg.name}/{p.relative_to(pkg).as_posix()}\0".encode())
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def _ours(py_file: str) -> bool:
    p = Path(py_file).resolve()
    return any(p.is_relative_to(k) for k in PACKAGES)


try:  # numba is a dependency; the fallback keeps the package importable without it
    import numba
    from numba.core import caching as _caching

    _Impl: Any = getattr(_caching, "CacheImpl", None) or getattr(_caching, "_CacheImpl")  # noqa: B009 - numba < 0.62

    def _stamped(base: Any) -> Any:
        """numba's locator ``base`` for this project's files, stamped with :func:`stamp`
        instead of the defining file's own hash."""

        class Stamped(base):  # type: ignore[misc, valid-type]
            def get_source_stamp(self) -> str:
                return stamp()

            @classmethod
            def from_function(cls, py_func: Any, py_file: str) -> Any:
                if not _ours(py_file):
                    return None
                return super().from_function(py_func, py_file)

        Stamped.__name__ = Stamped.__qualname__ = f"Project{base.__name__.lstrip('_')}"
        return Stamped

    #: numba's file-backed locators in numba's order (NUMBA_CACHE_DIR, __pycache__, the user's cache)
    LOCATORS = tuple(_stamped(c) for c in _Impl._locator_classes
                     if c.__name__.lstrip("_") in ("UserProvidedCacheLocator", "InTreeCacheLocator",
                                                   "UserWideCacheLocator"))

    def _register() -> None:
        classes = _Impl._locator_classes
        if LOCATORS[0] not in classes:
            classes[0:0] = LOCATORS

    def jit(fn: F) -> F:
        """``numba.njit(cache=True, nogil=True)`` under the project's cache stamp."""
        _register()
        return numba.njit(cache=True, nogil=True)(fn)  # type: ignore[return-value,no-any-return]

    def jit_inline(fn: F) -> F:
        """:func:`jit`, and inlined into every compiled caller by numba itself (a small
        dispatcher on a hot path: a call between compiled functions costs tens of ns)."""
        _register()
        return numba.njit(cache=True, nogil=True, inline="always")(fn)  # type: ignore[return-value,no-any-return]

    from numba.core import event as _event
    from numba.core.dispatcher import Dispatcher as _Dispatcher

    def _callees(d: Any) -> set[Any]:
        """The compiled functions that ``d``'s source names: globals, and attributes of the
        modules it names (``E.est_value``), of its code and any code nested in it."""
        code = [d.py_func.__code__]
        names: set[str] = set()
        while code:
            c = code.pop()
            names.update(c.co_names)
            code += [k for k in c.co_consts if isinstance(k, types.CodeType)]
        g = d.py_func.__globals__
        found = [g.get(n) for n in names]
        found += [getattr(m, n, None) for m in list(found) if isinstance(m, types.ModuleType) for n in names]
        return {f for f in found if isinstance(f, _Dispatcher)}

    def _cached(d: Any) -> bool:
        """Whether numba's cache holds ``d`` compiled for this machine (a fresh stamp)."""
        try:
            index = d._cache._cache_file._load_index()
            magic = d.targetctx.codegen().magic_tuple()
        except (AttributeError, OSError, EOFError, ValueError, pickle.UnpicklingError):
            return False
        return any(key[1] == magic for key in index)

    def pending(fn: Any) -> set[Any]:
        """The compiled functions a first call of ``fn`` compiles: it and those its source
        names, at any depth (through the inlined ones, which numba does not compile apart),
        less those compiled in this process or held in numba's cache."""
        seen, todo, out = set(), [fn], set()
        while todo:
            d = todo.pop()
            if d in seen or not isinstance(d, _Dispatcher):
                continue
            seen.add(d)
            inlined = d.targetoptions.get("inline") == "always"
            if not inlined and (d.overloads or _cached(d)):
                continue  # what it calls is compiled into it
            if not inlined:
                out.add(d)
            todo += _callees(d)
        return out

    class _Meter(_event.Listener):  # type: ignore[misc]
        """numba's compiles in this process: the seconds of the outermost ones, and what
        :func:`compiling` shows."""

        def __init__(self) -> None:
            self.depth = 0
            self.t0 = 0.0
            self.seconds = 0.0
            self.show: CompileProgress | None = None
            self.todo: set[Any] = set()
            self.done = self.total = 0

        def on_start(self, event: Any) -> None:
            d = event.data["dispatcher"]
            if self.depth == 0:
                self.t0 = time.perf_counter()
                if self.show is not None:
                    new = (pending(d) | {d}) - self.todo
                    self.todo |= new
                    self.total += len(new)
                    self.show(self.done, self.total, d.py_func.__name__)
            self.depth += 1

        def on_end(self, event: Any) -> None:
            self.depth -= 1
            d = event.data["dispatcher"]
            if d in self.todo:
                self.todo.discard(d)
                self.done += 1
                if self.show is not None:
                    self.show(self.done, self.total, d.py_func.__name__)
            if self.depth == 0:
                self.seconds += time.perf_counter() - self.t0

    _METER = _Meter()
    _event.register("numba:compile", _METER)

    def compile_seconds() -> float:
        """Seconds this process has spent compiling (nested compiles counted once)."""
        return _METER.seconds

    @contextmanager
    def compiling(show: CompileProgress | None) -> Iterator[None]:
        """Within: ``show(done, total, name)`` as each kernel starts and ends compiling
        (never when everything loads from the cache); ``total`` grows as first calls come.
        ``show`` None: no change (an outer ``compiling`` keeps showing)."""
        if show is None:
            yield
            return
        before = _METER.show, _METER.todo, _METER.done, _METER.total
        _METER.show, _METER.todo, _METER.done, _METER.total = show, set(), 0, 0
        try:
            yield
        finally:
            _METER.show, _METER.todo, _METER.done, _METER.total = before

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only where numba is missing
    HAVE_NUMBA = False

    def jit(fn: F) -> F:
        return fn

    def jit_inline(fn: F) -> F:
        return fn

    def pending(fn: Any) -> set[Any]:
        return set()

    def compile_seconds() -> float:
        return 0.0

    @contextmanager
    def compiling(show: CompileProgress | None) -> Iterator[None]:
        yield
