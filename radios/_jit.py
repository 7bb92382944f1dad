"""The project's numba decorator, with an on-disk cache that cannot go stale.

numba checks a cached function against its own source file only, so a compiled
function that inlines another one from a different file would keep the old code
after that file is edited. :func:`jit` caches every function of this project under
one stamp: a hash of the source of every module that compiled code reads (any
module of ``radios`` or ``cosim`` that holds a compiled function or an ``IntEnum``
layout, see :func:`kernel_sources`). Editing any of them recompiles everything once.
The stamp is computed the first time :func:`jit` is used. It is applied through
numba's cache-locator hook (``CacheImpl._locator_classes``), and only to files of
these two packages; other code's caching is untouched.

Without numba the functions run unchanged as (slow) Python.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

#: the packages whose compiled code shares one cache stamp
PACKAGES = (Path(__file__).resolve().parent, Path(__file__).resolve().parent.parent / "cosim")
_READ_BY_KERNELS = re.compile(rb"@jit(_inline)?\b|\bIntEnum\b")


def kernel_sources() -> list[Path]:
    """Every module whose names compiled code may read: those with a compiled function
    (``@jit``) or an ``IntEnum`` layout, in both packages, sorted."""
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

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only where numba is missing
    HAVE_NUMBA = False

    def jit(fn: F) -> F:
        return fn

    def jit_inline(fn: F) -> F:
        return fn
