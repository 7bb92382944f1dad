"""radios' compiled-code decorators for cosim: :func:`radios.kernels.jit` and
:func:`radios.kernels.jit_inline`, with cosim's sources in their cache stamp
(:func:`radios.kernels.share_cache`, called here, before any of cosim's kernels is
decorated): editing a cosim module that compiled code reads recompiles it. Every compiled
function of cosim takes its decorator from here (``tests/test_imports.py``)."""

from __future__ import annotations

from pathlib import Path

from radios.kernels import jit, jit_inline, share_cache

share_cache(Path(__file__).resolve().parent)

__all__ = ["jit", "jit_inline"]
