"""``report.html``: one self-contained page for a run folder or a sweep folder
(``cosim report DIR --html``), rendered from the Jinja2 templates in ``cosim/outputs/templates``
(autoescaped), with every figure embedded as a base64 PNG: nothing else is loaded. Only the
folder's own PNG files are embedded (:func:`figure_files`: no symbolic link is followed, and a
file must start with PNG's signature), so a link planted in a run folder cannot carry another
file (``/etc/passwd``) into the page.

A run: the summary table, the configuration, the figures, the packet accounting and the
fault events. A sweep: the aggregate table, the sweep's settings, its figures, each run's
status and packet counters, and the fault events of its runs (the sweep reads them and
renders its page with :func:`render`, :mod:`cosim.sweep.page`: this module knows nothing
of sweeps). Needs the ``viz`` extra (``jinja2``).
"""

from __future__ import annotations

import base64
import errno
import json
import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from cosim.outputs.io import write_text

NAME = "report.html"
#: figures shown first, in this order (then the others by name)
FIRST = ("formation", "estimates", "outage")
PACKET_KEYS = ("sent", "delivered", "lost", "rejected", "in_flight")


def is_run_folder(d: Path) -> bool:
    """A run's folder (``summary.json``, whatever it is: reading it checks it), not a sweep's
    (``results.csv``)."""
    return os.path.lexists(d / "summary.json") and not (d / "results.csv").exists()


def fmt(v: Any) -> str:
    """A value for a table cell: floats to 4 significant digits, None as a dash."""
    if v is None or v == "":
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else str(v)
    if isinstance(v, list | dict):
        return json.dumps(v)
    return str(v)


PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"  #: the first bytes of every PNG file

#: ``warn(message)``: told of each file of the figures folder that is not embedded (one line)
Warn = Callable[[str], None]


def figure_files(folder: Path, warn: Warn | None = None) -> dict[str, bytes]:
    """The ``*.png`` files of ``folder`` (name -> bytes) that are what their name says:
    regular files of the folder's own (a symbolic link, whether to a file in the run
    folder or to ``/etc/passwd``, is never followed; the folder itself must not be one)
    starting with PNG's signature. Each other ``*.png`` is left out, and ``warn`` told why."""
    from cosim.outputs.run_folder import LINK_REFUSED, open_own, why_not_read

    say = warn or (lambda m: None)
    try:
        dfd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except FileNotFoundError:
        return {}
    except OSError as e:  # a link to a folder fails as ENOTDIR, not ELOOP
        why = LINK_REFUSED if folder.is_symlink() else "is not a folder" if e.errno == errno.ENOTDIR else why_not_read(e)
        say(f"no figures embedded from {str(folder)!r}: it {why}")
        return {}
    found: dict[str, bytes] = {}
    try:
        for name in sorted(n for n in os.listdir(dfd) if n.endswith(".png")):
            try:
                with open_own(name, dir_fd=dfd) as f:
                    data = f.read()
            except OSError as e:
                say(f"{str(folder / name)!r} not embedded: it {why_not_read(e)}")
                continue
            if not data.startswith(PNG_SIGNATURE):
                say(f"{str(folder / name)!r} not embedded: it is not a PNG image (no PNG signature)")
                continue
            found[name] = data
    finally:
        os.close(dfd)
    return found


def figures(folder: Path, caption: Callable[[str], str | None], warn: Warn | None = None) -> list[dict[str, str]]:
    """Every PNG image of ``folder`` (:func:`figure_files`) as ``{name, caption, src}`` (``name``
    the file's, ``src`` a data URI), the run's main figures first; ``caption(stem)`` says what
    it shows (else the stem, its ``__`` read as ``·``)."""
    files = figure_files(folder, warn)
    order = sorted(files, key=lambda n: (FIRST.index(n[:-4]) if n[:-4] in FIRST else len(FIRST), n))
    return [{"name": n, "caption": caption(n[:-4]) or n[:-4].replace("__", " · "),
             "src": "data:image/png;base64," + base64.b64encode(files[n]).decode("ascii")} for n in order]


def _env() -> Any:
    import jinja2

    env = jinja2.Environment(loader=jinja2.PackageLoader("cosim.outputs", "templates"), autoescape=True,
                             undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    env.filters["fmt"] = fmt
    return env


def render(template: str, **context: Any) -> str:
    """The page of ``template`` (a file of ``cosim/outputs/templates``) with ``context``."""
    return str(_env().get_template(template).render(**context))


def packet_rows(p: Mapping[str, Any]) -> list[tuple[str, Any, int]]:
    """(label, count, depth) rows of a run's ``packets``: each total then its parts by cause or reason."""
    rows: list[tuple[str, Any, int]] = []
    for k in ("sent", "duplicated", "delivered", "lost", "rejected", "in_flight", "late", "foreign"):
        if k not in p:
            continue
        rows.append((k, p[k], 0))
        parts = p.get(f"{k}_by_cause" if k == "lost" else f"{k}_by_reason", {})
        rows += [(c, n, 1) for c, n in sorted(parts.items()) if n]
    return rows


def balance(p: Mapping[str, Any]) -> dict[str, Any] | None:
    """Both sides of ``sent + duplicated = delivered + lost + rejected + in_flight`` (None if a count is missing)."""
    try:
        left = int(p["sent"]) + int(p.get("duplicated", 0))
        right = int(p["delivered"]) + int(p["lost"]) + int(p["rejected"]) + int(p["in_flight"])
    except (KeyError, TypeError, ValueError):
        return None
    return {"left": left, "right": right, "holds": left == right}


def config_sections(cfg: Mapping[str, Any]) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The configuration (parsed ``config.toml``) as tables (section, rows of key and value)
    and its ``[[faults]]`` list (its tables only)."""
    sections = [{"name": k, "rows": [(kk, fmt(vv)) for kk, vv in v.items()]}
                for k, v in cfg.items() if isinstance(v, dict)]
    faults = cfg.get("faults", [])
    return sections, [f for f in faults if isinstance(f, dict)] if isinstance(faults, list) else []


def run_page(d: Path, warn: Warn | None = None) -> str:
    """The report page of run folder ``d`` (``warn``: told of each figure not embedded)."""
    from cosim.outputs.figures import CAPTIONS
    from cosim.outputs.run_folder import read_run

    run = read_run(d)  # checked: ConfigError naming a tampered file
    s = run.summary
    sections, faults_cfg = config_sections(run.config) if run.config is not None else ([], [])
    scalars = [(k, v) for k, v in sorted(s.items()) if not isinstance(v, dict | list)]
    p = s.get("packets", {})
    f = s.get("faults", {})
    return render("run.html.j2", title=f"cosim run {d.name}", s=s, scalars=scalars, sections=sections,
                  faults_cfg=faults_cfg, figures=figures(d / "figures", CAPTIONS.get, warn), packets=packet_rows(p),
                  balance=balance(p), injected=f.get("injected", []), events=f.get("events", []))


def write_run(d: str | Path, warn: Warn | None = None) -> Path:
    """``d/report.html`` for run folder ``d`` (see :func:`run_page`)."""
    d = Path(d)
    return write_text(d / NAME, run_page(d, warn))
