"""An output folder claimed for one command: checked before anything runs, locked
for the whole run, and a fallback folder when the outputs cannot be written at the end.

:func:`claim` makes the folder (and its missing parents), takes an exclusive
``fcntl.flock`` on its lock file :data:`LOCK_NAME` (which holds the holder's
pid and also proves that files can be created and written there), and refuses a
folder that holds something else unless told to overwrite it. A refusal raises
:class:`OutDirRefused` (one line) and leaves nothing behind: what the claim made is
removed again.

:func:`write_with_fallback` writes the outputs into the claimed folder or, when
that fails (disk full, the folder replaced by a file), into a fresh folder under
the system temp dir, and says which.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

LOCK_NAME = ".cosim.lock"  #: the lock file in a claimed folder (kept after the run; holds the last pid)

#: ``check(folder) -> None`` when a non-empty folder may be written over, else why not
Check = Callable[[Path], str | None]


class OutDirRefused(Exception):
    """The output folder cannot be used; the message is one line naming it."""


def contents(d: Path) -> list[str]:
    """The entries of folder ``d`` other than its lock file (none when ``d`` is not a folder)."""
    try:
        return sorted(e for e in os.listdir(d) if e != LOCK_NAME)
    except (FileNotFoundError, NotADirectoryError):
        return []


def lock_holder(d: Path) -> str:
    """The pid written in ``d``'s lock file (``unknown`` when unreadable)."""
    try:
        return (d / LOCK_NAME).read_text().strip() or "unknown"
    except OSError:
        return "unknown"


@dataclass
class Claim:
    """A claimed output folder: locked until :meth:`release`."""

    path: Path
    fd: int
    made: list[Path] = field(default_factory=list)  #: folders this claim created, parents first
    made_lock: bool = False

    def release(self, undo: bool = False) -> None:
        """Drop the lock; with ``undo``, remove what the claim made (lock file and
        folders, when still empty)."""
        if self.fd >= 0:
            if undo and self.made_lock:
                (self.path / LOCK_NAME).unlink(missing_ok=True)
            os.close(self.fd)
            self.fd = -1
        if undo:
            _remove_empty(self.made)

    def __enter__(self) -> Claim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _remove_empty(made: list[Path]) -> None:
    for p in reversed(made):
        try:
            p.rmdir()
        except OSError:
            pass


def _make(d: Path) -> list[Path]:
    """Create ``d`` and its missing parents; return those made (parents first)."""
    missing: list[Path] = []
    p = d
    while not p.exists():
        missing.append(p)
        if p.parent == p:
            break
        p = p.parent
    if p.exists() and not p.is_dir():
        raise OutDirRefused(f"cannot create output folder {d}: {p} is not a folder")
    made: list[Path] = []
    try:
        for q in reversed(missing):
            q.mkdir()
            made.append(q)
    except OSError as e:
        _remove_empty(made)
        raise OutDirRefused(f"cannot create output folder {d}: {e.strerror or e}") from None
    return made


def claim(out: str | os.PathLike[str], check: Check | None = None, force: bool = False,
          new: bool = False) -> Claim:
    """Make, lock and check the output folder ``out`` before a run.

    Raises :class:`OutDirRefused` when ``out`` is not a folder or cannot be created
    or written, when another process holds its lock (the message names its pid),
    or when it is not empty (apart from the lock file) and neither ``force`` is
    given nor ``check(out)`` returns None. ``new``: ``out`` was just made for this
    run, so a refusal removes it too.
    """
    d = Path(out)
    try:
        d.lstat()
    except (FileNotFoundError, NotADirectoryError):
        pass  # made below (or refused there: a parent that is a file)
    except OSError as e:  # a name too long, a loop of links, no permission to look
        raise OutDirRefused(f"cannot use output folder {d}: {e.strerror or e}") from None
    if d.exists() and not d.is_dir():
        raise OutDirRefused(f"output folder {d} exists and is not a folder")
    made = ([d] if new else []) + _make(d)
    lock = d / LOCK_NAME
    made_lock = not lock.exists()
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as e:
        _remove_empty(made)
        raise OutDirRefused(f"cannot write in output folder {d}: {e.strerror or e}") from None
    c = Claim(d, fd, made, made_lock)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        c.made_lock = False  # the holder's file: leave it
        c.release(undo=True)
        raise OutDirRefused(f"output folder {d} is in use by another cosim process (pid "
                            f"{lock_holder(d)}): wait for it to end, or choose another --out") from None
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        os.fsync(fd)
    except OSError as e:
        c.release(undo=True)
        raise OutDirRefused(f"cannot write in output folder {d}: {e.strerror or e}") from None
    if not force and contents(d):
        why = check(d) if check is not None else f"output folder {d} is not empty"
        if why is not None:
            c.release(undo=True)
            raise OutDirRefused(why)
    return c


@dataclass
class Written:
    """Where :func:`write_with_fallback` put the outputs."""

    path: Path | None  #: the folder holding them (None: nowhere, both writes failed)
    error: OSError | None = None  #: why not in the folder asked for
    fallback_error: OSError | None = None  #: why not in the fallback folder either

    def message(self, asked: Path, what: str = "the outputs", lost: str = "the results are lost") -> str:
        """One line saying where ``what`` is (when it is not where asked), or ``lost``
        when it is nowhere."""
        if self.error is None:
            return f"{what} written to {asked}"
        why = f"could not write {what} to {asked} ({self.error.strerror or self.error})"
        if self.path is not None:
            return f"{why}; they are in {self.path} instead"
        return f"{why}, nor to a fallback folder ({self.fallback_error}): {lost}"


def write_with_fallback(out: Path, write: Callable[[Path], object], prefix: str = "cosim-") -> Written:
    """``write(out)``; when that raises OSError, ``write`` into a fresh folder under
    the system temp dir (:func:`tempfile.mkdtemp`, named ``prefix...``) instead."""
    try:
        write(out)
        return Written(out)
    except OSError as e:
        first = e
    try:
        fallback = Path(tempfile.mkdtemp(prefix=prefix))
        write(fallback)
    except OSError as e:
        return Written(None, first, e)
    return Written(fallback, first)
