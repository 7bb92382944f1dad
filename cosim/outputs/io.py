"""Atomic writes: a file appears whole or not at all (write to a temp file, fsync, rename).

Files are created like a plain ``open(path, "w")``: mode 0666 less the umask.
:func:`atomic_write` hands the writer an open file, :func:`atomic_path` a path (for
writers that open the file themselves, such as matplotlib's animation writers).
A folder's ``digest.json`` records the SHA-256 of its files (:func:`write_digest`,
:func:`check_digest`).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import secrets
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import IO, Any

DIGEST = "digest.json"  #: a folder's digests of its files


def _create_temp(folder: Path, name: str, suffix: str = "") -> tuple[int, Path]:
    """A new file ``.name.XXXX.tmp`` (then ``suffix``) in ``folder``, opened for writing,
    mode 0666 & ~umask (:func:`tempfile.mkstemp` would make it 0600 whatever the umask)."""
    for _ in range(100):
        tmp = folder / f".{name}.{secrets.token_hex(6)}.tmp{suffix}"
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name for {name} in {folder}")


def atomic_write(path: str | os.PathLike[str], write: Callable[[IO[bytes]], object]) -> Path:
    """Call ``write(f)`` on a temporary file beside ``path``, then rename it into place."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _create_temp(target.parent, target.name)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return target


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``path``, with the same suffix (writers that pick the format
    from the extension see the right one), renamed onto ``path`` once the block has
    written it and it is fsynced; removed if the block raises. Its mode is that of
    :func:`atomic_write`'s files."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _create_temp(target.parent, target.name, target.suffix)
    os.close(fd)
    try:
        yield tmp
        with tmp.open("rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    return atomic_write(path, lambda f: f.write(text.encode()))


def write_json(path: str | os.PathLike[str], obj: Any) -> Path:
    return write_text(path, json.dumps(obj, indent=2, sort_keys=True, allow_nan=False) + "\n")


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 110) -> Path:
    """Save a matplotlib figure atomically as PNG."""
    return atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=dpi))


def _sha256(path: Path) -> str:
    with path.open("rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def write_digest(d: Path, files: Sequence[Path]) -> Path:
    """``d/digest.json``: ``{"sha256": {path relative to d: hex digest}}`` of ``files``
    as they are on disk now."""
    digests = {p.relative_to(d).as_posix(): _sha256(p) for p in files}
    return write_json(d / DIGEST, {"sha256": digests})


def check_digest(d: str | os.PathLike[str], required: Sequence[str] = ()) -> str | None:
    """None when every file listed in ``d/digest.json`` (which must list
    ``required``) has its recorded SHA-256; else what is wrong, in a few words."""
    folder = Path(d)
    try:
        rec = json.loads((folder / DIGEST).read_text())
    except FileNotFoundError:
        return f"no {DIGEST}"
    except (OSError, ValueError):
        return f"unreadable {DIGEST}"
    digests = rec.get("sha256") if isinstance(rec, dict) else None
    if not isinstance(digests, dict) or not all(isinstance(v, str) for v in digests.values()):
        return f"unreadable {DIGEST}"
    missing = [f for f in required if f not in digests]
    if missing:
        return f"{DIGEST} does not cover {', '.join(missing)}"
    for name, want in sorted(digests.items()):
        p = folder / name
        if ".." in Path(name).parts or not p.is_file():
            return f"{name} is missing"
        if _sha256(p) != want:
            return f"{name} does not match {DIGEST}"
    return None
