"""The import graph of the two packages: no cycles, ``radios`` stands alone, and nothing
outside ``radios`` reaches into its private modules.

Every ``import`` and ``from ... import`` in the source, at any depth (also inside
functions: a deferred import still ties two modules together), is an edge from the
importing module to the imported one (``from pkg import name`` to ``pkg.name`` when
that is a module).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("cosim", "radios")


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for p in sorted((ROOT / pkg).rglob("*.py")):
            out[_module_name(p)] = p
    return out


def imports_of(path: Path, name: str, known: set[str]) -> set[str]:
    """Modules of the two packages that the module ``name`` at ``path`` imports."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_pkg = path.name == "__init__.py"
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = name.split(".") if is_pkg else name.split(".")[:-1]
                pkg = pkg[:len(pkg) - (node.level - 1)]
                base = ".".join([*pkg, base] if base else pkg)
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in known:  # ``import a.b.c`` of a package module: its longest known prefix
                t = t.rpartition(".")[0]
            if t and t != name:
                out.add(t)
    return out


def graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods)
    return {m: imports_of(p, m, known) for m, p in mods.items()}


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """The import cycles: strongly connected components of more than one module
    (Tarjan), each as a sorted list."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(g.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def _package_init_edges(g: dict[str, set[str]]) -> dict[str, set[str]]:
    """The graph without the edges from a package's ``__init__`` to its own submodules
    and back: a package that re-exports its parts is not a cycle of design."""
    out: dict[str, set[str]] = {}
    for m, deps in g.items():
        keep = set()
        for d in deps:
            if d.startswith(m + ".") or m.startswith(d + "."):
                continue
            keep.add(d)
        out[m] = keep
    return out


def test_no_import_cycles() -> None:
    found = cycles(_package_init_edges(graph()))
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


def test_radios_imports_nothing_of_cosim_or_zenoh() -> None:
    mods = modules()
    bad = []
    for m, p in mods.items():
        if not m.startswith("radios"):
            continue
        for node in ast.walk(ast.parse(p.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else [])
            bad += [f"{m} imports {n}" for n in names if n.split(".")[0] in ("cosim", "zenoh")]
    assert not bad, bad


def _private_radios(name: str) -> bool:
    parts = name.split(".")
    return len(parts) > 1 and parts[0] == "radios" and parts[1].startswith("_")


def test_nothing_outside_radios_imports_its_private_modules() -> None:
    """``radios._*`` is private: other code uses :mod:`radios.kernels` and the public modules.
    (tests/radios, the package's own tests, may look inside it.)"""
    g = graph()
    bad = [f"{m} imports {d}" for m, deps in g.items() if not m.startswith("radios")
           for d in deps if _private_radios(d)]
    for folder in ("experiments", "tests"):
        for p in sorted((ROOT / folder).rglob("*.py")):
            if p.is_relative_to(ROOT / "tests" / "radios"):
                continue
            for node in ast.walk(ast.parse(p.read_text())):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                         else [f"{node.module}.{a.name}" for a in node.names]
                         if isinstance(node, ast.ImportFrom) and node.module else [])
                bad += [f"{p.relative_to(ROOT)} imports {n}" for n in names if _private_radios(n)]
    assert not bad, bad


def test_the_walk_finds_cycles() -> None:
    """The cycle finder itself: a -> b -> c -> a and a lone d -> a."""
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []
