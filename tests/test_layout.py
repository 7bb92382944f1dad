"""Modules a reader can hold in their head: none over 500 lines, no function over 60
lines outside the compiled kernels, unless the file says why in one line at its top
(a comment ``# long: <reason>`` among its first lines)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MAX_MODULE = 500
MAX_FUNCTION = 60


def sources() -> list[Path]:
    return sorted(p for pkg in ("cosim", "radios") for p in (ROOT / pkg).rglob("*.py"))


def excused(text: str) -> bool:
    return any(line.startswith("# long: ") and len(line) > 12 for line in text.splitlines()[:5])


def _compiled(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    names = ("jit", "jit_inline")
    return any((isinstance(d, ast.Name) and d.id in names) or (isinstance(d, ast.Attribute) and d.attr in names)
               for d in fn.decorator_list)


def long_functions(text: str) -> list[tuple[str, int]]:
    out = []
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and not _compiled(node):
            n = (node.end_lineno or node.lineno) - node.lineno + 1
            if n > MAX_FUNCTION:
                out.append((node.name, n))
    return out


def test_modules_and_functions_are_short() -> None:
    bad = []
    for p in sources():
        text = p.read_text()
        if excused(text):
            continue
        rel = p.relative_to(ROOT)
        lines = text.count("\n")
        if lines > MAX_MODULE:
            bad.append(f"{rel}: {lines} lines")
        bad += [f"{rel}: {name}() has {n} lines" for name, n in long_functions(text)]
    assert not bad, "\n".join(bad)


def test_the_checks_see_a_long_function() -> None:
    body = "\n".join(f"    x{k} = {k}" for k in range(MAX_FUNCTION))
    assert long_functions(f"def f():\n{body}\n") == [("f", MAX_FUNCTION + 1)]
    assert long_functions(f"@jit\ndef f():\n{body}\n") == []
    assert excused("# long: one reason\n") and not excused("# long: \n")
