"""The import graph of the two packages: no cycles, ``radios`` stands alone, nothing
outside ``radios`` reaches into its private modules, and every import goes down the
layers of :data:`LAYERS` (none reaches up, none sideways into a sibling).

Every ``import`` and ``from ... import`` in the source, at any depth (also inside
functions: a deferred import still ties two modules together), is an edge from the
importing module to the imported one (``from pkg import name`` to ``pkg.name`` when
that is a module).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("cosim", "radios")

#: The layers, lowest first: a module may import its own part (the longest name of the
#: table that prefixes its own) and the parts of lower layers, never a higher layer nor
#: another part of its own layer. Derived from the code (the imports below each part):
#:
#: * ``radios``: the emulated radio, knows nothing of cosim;
#: * ``cosim.errors`` (the bad-input error, exit codes, one-line messages) and
#:   ``cosim.jit`` (radios' compiled-code decorators with cosim's sources in their cache);
#: * ``cosim.model``: the agent's model and the compiled tick, beacon layouts;
#: * ``cosim.net``: the medium, the wire, transports, zenoh sessions;
#: * ``cosim.faults``: the faults, their declaration and their effect (on the medium's pairs);
#: * ``cosim.config``: the configuration, and building the parts from it;
#: * ``cosim.sim``: the simulation kernel, its recorder and summary (metrics);
#: * ``cosim.outputs``: run folders, figures, reports, live views (read results);
#: * ``cosim.deploy``, ``cosim.sweep``, ``cosim.env``: what runs simulations (processes,
#:   grids, RL environments), siblings that do not import each other;
#: * ``cosim.cli``: the commands;
#: * ``cosim`` (the public API), ``cosim.testing``, ``cosim.__main__``: on top.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("radios",),
    ("cosim.errors", "cosim.jit"),
    ("cosim.model",),
    ("cosim.net",),
    ("cosim.faults",),
    ("cosim.config",),
    ("cosim.sim",),
    ("cosim.outputs",),
    ("cosim.deploy", "cosim.sweep", "cosim.env"),
    ("cosim.cli",),
    ("cosim", "cosim.testing", "cosim.__main__"),
)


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


def part(module: str) -> str:
    """The part of :data:`LAYERS` a module belongs to: the longest name that prefixes it."""
    names = [n for layer in LAYERS for n in layer if module == n or module.startswith(n + ".")]
    assert names, f"{module} is in no layer of LAYERS: add it"
    return max(names, key=len)


def rank(name: str) -> int:
    return next(i for i, layer in enumerate(LAYERS) if name in layer)


def wrong_way(g: dict[str, set[str]]) -> list[str]:
    """Every import that reaches up a layer or sideways into another part of its layer."""
    out = []
    for m, deps in sorted(g.items()):
        a = part(m)
        for d in sorted(deps):
            b = part(d)
            if a != b and rank(b) >= rank(a):
                out.append(f"{m} ({a}) imports {d} ({b})")
    return out


def test_every_module_has_a_layer() -> None:
    """A new package or top-level module is placed in :data:`LAYERS` (else it would fall
    into the package's top layer, which nothing may import)."""
    top = set(LAYERS[-1])
    lost = sorted(m for m in modules() if part(m) == "cosim" and m not in top)
    assert not lost, f"place these in LAYERS: {lost}"


def test_every_import_goes_down_the_layers() -> None:
    bad = wrong_way(graph())
    assert not bad, "imports against the layers:\n" + "\n".join(bad)


def test_the_layer_check_finds_an_upward_and_a_sideways_import() -> None:
    assert wrong_way({"cosim.net.medium": {"cosim.model.beacon", "radios.kernels"}}) == []
    assert wrong_way({"cosim.net.zsession": {"cosim.config.errors"}}) == [
        "cosim.net.zsession (cosim.net) imports cosim.config.errors (cosim.config)"]
    assert wrong_way({"cosim.sweep.plan": {"cosim.env.vector"}}) == [
        "cosim.sweep.plan (cosim.sweep) imports cosim.env.vector (cosim.env)"]


#: The leaks issue 27 found, each closed and named: (importer, imported), both parts.
LEAKS = {
    "config builds the medium's faults from cosim.sim (faults are one package, cosim.faults)":
        ("cosim.config", "cosim.sim"),
    "the summary computes its figures in cosim.outputs (they are cosim.sim.metrics)": ("cosim.sim", "cosim.outputs"),
    "the zygote forks into the CLI's agent (both call cosim.deploy.serve)": ("cosim.deploy", "cosim.cli"),
    "report.html reads a sweep through cosim.sweep (the sweep renders its page, cosim.sweep.page)":
        ("cosim.outputs", "cosim.sweep"),
    "the zenoh session raises config's error (it is cosim.errors')": ("cosim.net", "cosim.config"),
}


@pytest.mark.parametrize("leak", list(LEAKS))
def test_a_leak_of_issue_27_stays_closed(leak: str) -> None:
    src, dst = LEAKS[leak]
    edges = [f"{m} imports {d}" for m, deps in sorted(graph().items()) if part(m) == src
             for d in sorted(deps) if part(d) == dst]
    assert not edges, f"{leak}: " + "; ".join(edges)


def test_faults_are_one_package() -> None:
    """Declaration, effect and log of the faults in :mod:`cosim.faults`: no other ``faults`` module."""
    others = sorted(m for m in modules() if m.rsplit(".", 1)[-1] == "faults" and not m.startswith("cosim.faults"))
    assert not others, others


def test_no_module_of_radios_names_cosim() -> None:
    """``radios`` knows nothing of the package built on it: not in an import (above), nor
    in a string, a path or a comment (its cache takes cosim's sources by
    :func:`radios.kernels.share_cache`, called by :mod:`cosim.jit`)."""
    bad = [f"{p.relative_to(ROOT)}:{i}: {line.strip()}" for p in sorted((ROOT / "radios").rglob("*.py"))
           for i, line in enumerate(p.read_text().splitlines(), 1) if re.search(r"cosim", line, re.I)]
    assert not bad, "\n".join(bad)


def test_cosim_kernels_take_jit_from_cosim_jit() -> None:
    """A compiled function of cosim is decorated by :mod:`cosim.jit`, which puts cosim's
    sources in the cache stamp; ``radios.kernels.jit`` directly would leave them out."""
    bad = []
    for m, p in modules().items():
        if not m.startswith("cosim") or m == "cosim.jit":
            continue
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module == "radios.kernels":
                bad += [f"{m} imports radios.kernels.{a.name}" for a in node.names if a.name in ("jit", "jit_inline")]
    assert not bad, bad


#: references that only tests use, kept with the tests: (module, a name it must not define)
TEST_ONLY = [("cosim.net.wire_reference", None), ("cosim.net.medium", "_check_numpy")]


@pytest.mark.parametrize(("module", "name"), TEST_ONLY)
def test_test_only_references_live_in_tests(module: str, name: str | None) -> None:
    path = modules().get(module)
    if name is None:
        assert path is None, f"{module} is a reference only tests use: it belongs under tests/"
    else:
        assert path is not None and not re.search(rf"\bdef {name}\b", path.read_text()), \
            f"{module}.{name} is a reference only tests use: it belongs under tests/"
