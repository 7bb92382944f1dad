"""The run's configuration reaches the layers below it as one typed spec
(:mod:`cosim.config.runspec`), and time has one seconds-to-ticks rule
(:mod:`radios.ticks`): neither a second rule (a ``1e-9`` beside a ``ceil`` or a
``floor``) nor a lookup in the nested table (``cfg[...]``) may come back into the
layers that take the spec."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: the one module that may write the rule
RULE = ROOT / "radios" / "ticks.py"
#: the layers that take the spec, never the table
MIGRATED: tuple[str, ...] = ("cosim/sim", "cosim/net", "cosim/deploy", "cosim/sweep", "cosim/env", "cosim/cli")

_SECOND_RULE = re.compile(r"\b(ceil|floor)\(.*1e-9|1e-9.*\b(ceil|floor)\(")
#: ``cfg[...]``, ``cfg.get(...)``, or a section's key by whatever name (``c["sim"]["dt"]``; a
#: summary's sections, ``summary["deploy"][...]``, are results, not the configuration)
_TABLE_LOOKUP = re.compile(r"""\bcfg\s*\[|\bcfg\.get\(|(?<!summary)\[\s*["'](run|scenario|sim|deploy|radio|esc|channel|"""
                           r"""estimator|neighbours|control|agent|defence)["']\s*\]\s*\[""")


def _sources(*dirs: str) -> list[Path]:
    return sorted(p for d in dirs for p in (ROOT / d).rglob("*.py"))


def hits(pattern: re.Pattern[str], files: list[Path]) -> list[str]:
    return [f"{p.relative_to(ROOT)}:{k}: {line.strip()}" for p in files
            for k, line in enumerate(p.read_text().splitlines(), 1) if pattern.search(line)]


def test_one_seconds_to_ticks_rule() -> None:
    """No ``ceil``/``floor`` with the ``1e-9`` tolerance outside :mod:`radios.ticks`."""
    found = hits(_SECOND_RULE, [p for p in _sources("cosim", "radios") if p != RULE])
    assert not found, "a second seconds-to-ticks rule; use radios.ticks:\n" + "\n".join(found)


def test_the_guards_see_what_they_forbid() -> None:
    for line in ("t = math.ceil(arrival / dt - 1e-9)", "return max(1, math.floor(s / dt + 1e-9))"):
        assert _SECOND_RULE.search(line), line
    assert not _SECOND_RULE.search("floor = 1e-9  # J's floor, m")
    for line in ('n = len(cfg["scenario"]["positions"])', 'self.cfg["sim"]["dt"]', "cfg.get('faults', [])",
                 'c["sim"]["duration"] = 1.0'):
        assert _TABLE_LOOKUP.search(line), line
    assert not _TABLE_LOOKUP.search("dt = spec.time.dt")
    assert not _TABLE_LOOKUP.search('rec["run"] = run  # a field of a record')
    assert not _TABLE_LOOKUP.search('res.summary["deploy"]["logs"] = logs')


def test_migrated_layers_read_the_spec_not_the_table() -> None:
    """No ``cfg[...]`` (nor ``[...]["sim"]`` and the like) in the layers that take the spec."""
    found = hits(_TABLE_LOOKUP, _sources(*MIGRATED))
    assert not found, "a lookup in the nested table; read the RunSpec (cosim.config.runspec):\n" + "\n".join(found)


#: the modules that may derive the time grid's periods from the table: their definitions and checks
#: (:mod:`cosim.config.checks`) and :meth:`cosim.config.runspec.TimeGrid.of`, which every builder reads
GRID = (ROOT / "cosim" / "config" / "checks.py", ROOT / "cosim" / "config" / "runspec.py")
#: a call of ``checks.beacon_ticks`` / ``checks.sample_ticks`` (not the grid's fields ``.beacon_ticks``)
_SECOND_DERIVATION = re.compile(r"(?<![.\w])(?<!def )(beacon_ticks|sample_ticks)\(")


def test_the_time_grid_is_derived_once() -> None:
    """The beacon and sample periods in ticks are derived in :class:`cosim.config.runspec.TimeGrid`
    only; the builders (:mod:`cosim.config.build`) and every layer read the grid."""
    assert _SECOND_DERIVATION.search("fading = CorrelatedFading(hz, beacon_ticks(cfg) * dt)")
    assert not _SECOND_DERIVATION.search("period = TimeGrid.of(cfg).beacon_ticks")
    assert not _SECOND_DERIVATION.search("def beacon_ticks(self) -> int:")
    found = hits(_SECOND_DERIVATION, [p for p in _sources("cosim", "radios") if p not in GRID])
    assert not found, "a second derivation of the time grid; read TimeGrid (cosim.config.runspec):\n" + "\n".join(found)
