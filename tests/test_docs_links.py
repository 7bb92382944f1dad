"""Every relative link and every anchor of the project's Markdown resolves: in README.md,
``cosim/docs/*.md`` and every other tracked ``*.md`` file, each link or image to a file
or folder of the repository names one that is there (relative to the file that links
it, or to the repository's root when it starts with ``/``), and each ``#fragment`` names
a heading of the file it points to, as GitHub makes anchors of headings (or an
``id``/``name`` of its HTML; ``#L10`` or ``#L10-L20`` in a file that is not Markdown).
Links with a scheme (``https:``, ``mailto:``) are not fetched.

Markdown is parsed with markdown-it-py (CommonMark, installed with rich), so that a
link in a code span or block is no link, and reference links count."""

from __future__ import annotations

import re
import subprocess
import unicodedata
from collections.abc import Iterator
from functools import cache
from pathlib import Path
from urllib.parse import unquote

import pytest
from markdown_it import MarkdownIt
from markdown_it.token import Token

ROOT = Path(__file__).resolve().parent.parent
_SCHEME = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*:")
_HTML_REF = re.compile(r"""\b(?:href|src)\s*=\s*["']([^"']*)["']""")
_HTML_ID = re.compile(r"""\b(?:id|name)\s*=\s*["']([^"']*)["']""")
_LINE = re.compile(r"^L\d+(-L\d+)?$")
_MD = MarkdownIt("commonmark").enable("table")


@cache
def tracked() -> frozenset[str]:
    """The repository's files (``git ls-files``; every file under the root without git)."""
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
        files = {f for f in out.decode().split("\0") if f}
    except (OSError, subprocess.CalledProcessError):
        files = {p.relative_to(ROOT).as_posix() for p in ROOT.rglob("*") if p.is_file()}
    return frozenset(files)


def _folders() -> set[str]:
    return {"/".join(f.split("/")[:k]) for f in tracked() for k in range(1, f.count("/") + 1)}


def markdown_files() -> list[str]:
    return sorted(f for f in tracked() if f.endswith(".md"))


def slug(text: str) -> str:
    """GitHub's anchor of a heading's text: lower case, every character but letters, marks,
    digits, ``_``, ``-`` and spaces dropped, each space a hyphen."""
    kept = (c for c in text.strip().lower()
            if c in " -" or unicodedata.category(c)[0] in "LMN" or unicodedata.category(c) == "Pc")
    return "".join(kept).replace(" ", "-")


def _inline_text(tok: Token) -> str:
    """A heading's text as rendered: the markup stripped, code and link texts kept."""
    return "".join(c.content for c in tok.children or () if c.type in ("text", "code_inline"))


def _tokens(path: str) -> list[Token]:
    return _MD.parse((ROOT / path).read_text(encoding="utf-8"))


@cache
def anchors(path: str) -> frozenset[str]:
    """The fragments that land somewhere in the Markdown file ``path``."""
    out: set[str] = set()
    seen: dict[str, int] = {}
    toks = _tokens(path)
    for i, tok in enumerate(toks):
        if tok.type == "heading_open":
            base = slug(_inline_text(toks[i + 1]))
            n = seen.get(base, 0)
            seen[base] = n + 1
            out.add(base if n == 0 else f"{base}-{n}")
        for t in [tok, *(tok.children or ())]:
            if t.type in ("html_block", "html_inline"):
                out.update(_HTML_ID.findall(t.content))
    return frozenset(out)


def links(path: str) -> Iterator[str]:
    """Every link and image target of the Markdown file ``path``, as written."""
    for tok in _tokens(path):
        for t in [tok, *(tok.children or ())]:
            if t.type == "link_open":
                yield str(t.attrs["href"])
            elif t.type == "image":
                yield str(t.attrs["src"])
            elif t.type in ("html_block", "html_inline"):
                yield from _HTML_REF.findall(t.content)


def broken(path: str) -> list[str]:
    """The links of ``path`` that do not resolve, each with why."""
    bad = []
    here = Path(path).parent
    folders = _folders()
    for href in links(path):
        if _SCHEME.match(href):
            continue
        target, _, fragment = unquote(href).partition("#")
        if target:
            rel = Path(target[1:]) if target.startswith("/") else here / target
            parts: list[str] = []
            for p in rel.parts:
                if p == "..":
                    if not parts:
                        parts = ["<outside the repository>"]
                        break
                    parts.pop()
                elif p != ".":
                    parts.append(p)
            name = "/".join(parts)
            if name not in tracked() and name not in folders:
                bad.append(f"{href}: no file or folder {name}")
                continue
        else:
            name = path
        if not fragment:
            continue
        if name.endswith(".md"):
            if fragment not in anchors(name):
                bad.append(f"{href}: no heading #{fragment} in {name}")
        elif not _LINE.match(fragment):
            bad.append(f"{href}: #{fragment} in {name}, which is not Markdown")
    return bad


@pytest.mark.parametrize("path", markdown_files())
def test_every_relative_link_and_anchor_resolves(path: str) -> None:
    bad = broken(path)
    assert not bad, f"{path}:\n  " + "\n  ".join(bad)


def test_the_checker_sees_what_github_renders(tmp_path: Path) -> None:
    assert slug("Agents: bodies, controllers and your own code") == "agents-bodies-controllers-and-your-own-code"
    assert slug("Looking at a run: Foxglove, a movie, one page") == "looking-at-a-run-foxglove-a-movie-one-page"
    assert slug("`cosim run` — flags & 2 exits") == "cosim-run--flags--2-exits"
    assert slug("Über r̂_ij") == "über-r̂_ij"
    assert {"README.md", "cosim/docs/outputs.md", "radios/MAC.md", "experiments/paper/README.md"} <= set(
        markdown_files())
    assert "looking-at-a-run-foxglove-a-movie-one-page" in anchors("cosim/docs/outputs.md")
    links_in = list(links("README.md"))
    assert "cosim/docs/outputs.md#looking-at-a-run-foxglove-a-movie-one-page" in links_in
    assert not any("`" in h for h in links_in)  # a code span is no link
