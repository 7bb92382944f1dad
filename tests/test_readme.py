"""README.md is true to the commands: its table writes each command's positionals as the
command's parser takes them (an optional one in brackets), and its quick start names
every file and folder ``cosim run`` writes."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from cosim.cli import build_parser, main

README = (Path(__file__).resolve().parent.parent / "README.md").read_text(encoding="utf-8")


def _section(title: str) -> str:
    start = README.index(f"## {title}\n")
    end = README.find("\n## ", start + 1)
    return README[start:end if end >= 0 else None]


def _usages() -> list[tuple[str, str]]:
    """(command, usage as written) of every ``cosim X ...`` in the table of commands."""
    rows = [line.split("|")[1] for line in _section("Commands").splitlines() if line.startswith("| `cosim ")]
    return [(u.split()[1], u) for row in rows for u in re.findall(r"`(cosim [^`]*)`", row)]


def _parsers() -> dict[str, argparse.ArgumentParser]:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


@pytest.mark.parametrize(("command", "usage"), _usages())
def test_the_table_writes_positionals_as_the_parser_takes_them(command: str, usage: str) -> None:
    for a in _parsers()[command]._actions:
        if a.option_strings or isinstance(a, argparse._SubParsersAction):
            continue
        name = (a.metavar if isinstance(a.metavar, str) else a.dest).upper()
        if usage.endswith("...") and name not in usage:
            continue  # "cosim coordinator ...": the flags left to its help
        words = usage.split()
        if a.nargs == "?":
            assert f"[{name}]" in words, f"{usage!r}: {name} is optional, write [{name}]"
        else:
            assert name in words, f"{usage!r}: {name} is required, write {name}"


def test_the_quick_start_names_every_file_a_run_writes(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert main(["run", "--set", "sim.duration=0.05", "--out", str(out), "--quiet"]) == 0
    quick = _section("Quick start")
    written = sorted(p.name + ("/" if p.is_dir() else "") for p in out.iterdir())
    assert {"config.toml", "summary.json", "timeseries.npz", "figures/", "digest.json", ".cosim.lock"} <= set(written)
    missing = [w for w in written if f"`{w}`" not in quick]
    assert not missing, f"the quick start does not name {missing}"
