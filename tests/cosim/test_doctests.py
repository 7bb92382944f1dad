"""The examples in docstrings run, and say what they print."""

from __future__ import annotations

import doctest

import pytest

from cosim import testing


@pytest.mark.parametrize("module", [testing])
def test_docstring_examples(module: object) -> None:
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)  # type: ignore[arg-type]
    assert result.attempted > 0, "no example found"
    assert result.failed == 0
