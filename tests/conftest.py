"""Fixtures and options shared by every test folder."""

from __future__ import annotations

import json
import shutil
import subprocess
import textwrap
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from cosim import config
from tests.versions import differing


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--update-fingerprints", action="store_true", default=False,
                     help="rewrite tests/fingerprints.json from this run (a change meant to alter results)")


def pytest_report_header(config: pytest.Config) -> str:
    """Whether the installed libraries are those the results contract was made with."""
    store = Path(__file__).with_name("fingerprints.json")
    made_with = json.loads(store.read_text()).get("made_with", {}) if store.exists() else {}
    diff = differing(made_with)
    if not diff:
        return "results contract: the libraries tests/fingerprints.json was made with"
    return "results contract: installed libraries differ from tests/fingerprints.json's: " + "; ".join(diff)


@pytest.fixture
def short_paper() -> dict[str, Any]:
    """The paper's ten agents over 0.4 s (links form, packets are lost and delivered)."""
    return config.resolve({}, ["sim.duration=0.4"])


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Callable[[int], Path]]:
    """``small_disk(kib)``: a new folder that is a tmpfs of ``kib`` KiB (a disk that fills
    up), unmounted at the end of the test; the test is skipped where mounting is not
    permitted (not root, no CAP_SYS_ADMIN)."""
    mounted: list[Path] = []

    def make(kib: int) -> Path:
        if shutil.which("mount") is None:
            pytest.skip("cannot mount a tmpfs here: no mount command")
        d = tmp_path / f"disk{len(mounted)}"
        d.mkdir()
        p = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={kib}k", "tmpfs", str(d)],
                           capture_output=True, text=True)
        if p.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here (mount -t tmpfs: {p.stderr.strip() or p.returncode})")
        mounted.append(d)
        return d

    try:
        yield make
    finally:
        for d in reversed(mounted):
            subprocess.run(["umount", "-l", str(d)], check=False)


@pytest.fixture
def user_module(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Callable[[str], str]:
    """``user_module(source)``: the name of a fresh module holding ``source`` (dedented),
    importable from ``tmp_path`` for the test (user components named ``"module:attr"``)."""

    def make(source: str) -> str:
        name = f"user_{uuid.uuid4().hex[:8]}"
        (tmp_path / f"{name}.py").write_text(textwrap.dedent(source))
        monkeypatch.syspath_prepend(str(tmp_path))
        return name

    return make
