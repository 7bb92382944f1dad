"""The libraries whose versions the results contract names, and the BLAS kernel in use."""

from __future__ import annotations

import platform
from importlib import metadata

#: the distributions whose numerics or scheduling a run's results pass through
LIBRARIES = ("numpy", "scipy", "numba", "llvmlite", "simpy", "eclipse-zenoh")


def blas() -> str:
    """numpy's BLAS as ``"<library> <version> <kernel>"``: OpenBLAS picks its kernel
    for the CPU at run time (``OPENBLAS_CORETYPE`` overrides it), and LAPACK's last bits
    follow the kernel."""
    import numpy  # noqa: F401  (loads the BLAS that threadpoolctl then finds)
    from threadpoolctl import threadpool_info

    libs = [i for i in threadpool_info() if i.get("user_api") == "blas" and "numpy" in i.get("filepath", "")]
    if not libs:
        return "unknown"
    i = libs[0]
    return f"{i.get('internal_api')} {i.get('version')} {i.get('architecture')}"


def library_versions() -> dict[str, str]:
    """Python, :data:`LIBRARIES` and the BLAS kernel, as installed here."""
    out = {"python": platform.python_version(), "machine": platform.machine()}
    out.update({name: metadata.version(name) for name in LIBRARIES})
    out["blas"] = blas()
    return out


def differing(made_with: dict[str, str]) -> list[str]:
    """``"numpy 2.5.0 (fingerprints made with 2.4.6)"`` for each entry that differs here."""
    here = library_versions()
    return [f"{k} {here.get(k, '<absent>')} (fingerprints made with {v})"
            for k, v in sorted(made_with.items()) if here.get(k) != v]
