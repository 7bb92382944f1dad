"""The viz flags without the viz extra: ``cosim run`` still works (and ``--animate``, which
needs only matplotlib), and ``--mcap`` or ``--live`` stop before running, naming the extra."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from cosim.cli import main, viz


def test_a_run_without_viz_flags_imports_none_of_the_extra(tmp_path: Path) -> None:
    """``cosim run`` (and ``--animate``) works without the viz extra: none of its modules is imported."""
    code = ("import sys; from cosim.cli import main; "
            f"rc = main(['run', '--set', 'sim.duration=0.05', '--quiet', '--animate', '--out', {str(tmp_path / 'r')!r}]); "
            "print(rc, sorted(m for m in ('foxglove', 'mcap', 'jinja2', 'websockets') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, check=True)
    assert out.stdout.split("\n")[-2] == "0 []", out.stdout + out.stderr
    assert (tmp_path / "r" / "figures" / "formation.gif").is_file()


def test_viz_flags_without_the_extra_fail_clearly(viz_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """Without foxglove-sdk, ``--mcap`` stops before running, naming the extra (exit 2)."""
    real = viz.importlib.util.find_spec
    monkeypatch.setattr(viz.importlib.util, "find_spec", lambda name, *a: None if name == "foxglove" else real(name, *a))
    out = tmp_path / "run"
    before = sorted(p.name for p in viz_run.iterdir())
    for argv in (["run", "--mcap", "--out", str(out)], ["run", "--live", "--out", str(out)],
                 ["deploy", "--live", "--out", str(out)], ["export", str(viz_run), "--mcap"]):
        assert main([*argv, "--quiet"]) == 2
        err = " ".join(capsys.readouterr().err.split())
        assert f"needs the viz extra (foxglove is not installed): {viz.EXTRA_HINT}" in err, err
    assert not out.exists()
    assert sorted(p.name for p in viz_run.iterdir()) == before
