"""radios' cache stamp covers the packages that ask for it (:func:`radios.kernels.share_cache`)
and no other: radios names no path of the packages built on it."""

from __future__ import annotations

from pathlib import Path

import pytest

from radios import _jit
from radios.kernels import share_cache


def test_a_shared_package_joins_the_stamp_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(_jit, "PACKAGES", [_jit.PACKAGES[0]])  # radios alone, as without a caller
    _jit.stamp.cache_clear()
    try:
        alone = _jit.stamp()
        pkg = tmp_path / "user_pkg"
        pkg.mkdir()
        (pkg / "kern.py").write_text("from radios.kernels import jit\n\n\n@jit\ndef f(x):\n    return x\n")
        (pkg / "plain.py").write_text("X = 1\n")  # read by no compiled code: not hashed
        share_cache(pkg)
        shared = _jit.stamp()
        assert shared != alone
        assert pkg / "kern.py" in _jit.kernel_sources() and pkg / "plain.py" not in _jit.kernel_sources()
        share_cache(str(pkg))  # again: nothing changes
        assert _jit.PACKAGES == [Path(_jit.__file__).resolve().parent, pkg.resolve()]
        assert _jit.stamp() == shared
        (pkg / "kern.py").write_text("from radios.kernels import jit\n\n\n@jit\ndef f(x):\n    return x + 1\n")
        _jit.stamp.cache_clear()
        assert _jit.stamp() != shared  # an edit of the shared package's kernel changes the stamp
    finally:
        _jit.stamp.cache_clear()



def test_a_kernel_decorated_through_a_module_is_in_the_stamp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``@K.jit`` (radios' MAC kernels: radios/_mac_kernel.py, radios/_csma_store.py) is a
    compiled function as much as ``@jit``: an edit of such a module must change the stamp,
    else numba loads the old compiled code for an unchanged signature."""
    for name in ("_mac_kernel.py", "_csma_store.py", "shadowing.py"):
        assert Path(_jit.__file__).resolve().parent / name in _jit.kernel_sources(), name
    pkg = tmp_path / "user_pkg"
    pkg.mkdir()
    (pkg / "kern.py").write_text("from radios import kernels as K\n\n\n@K.jit\ndef f(x):\n    return x\n")
    monkeypatch.setattr(_jit, "PACKAGES", [_jit.PACKAGES[0], pkg.resolve()])
    _jit.stamp.cache_clear()
    try:
        before = _jit.stamp()
        (pkg / "kern.py").write_text("from radios import kernels as K\n\n\n@K.jit\ndef f(x):\n    return x + 1\n")
        _jit.stamp.cache_clear()
        assert _jit.stamp() != before
    finally:
        _jit.stamp.cache_clear()
