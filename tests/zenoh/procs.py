"""A ``cosim deploy`` or ``cosim coordinator`` subprocess and its process tree, for the
liveness tests (Linux: the tree is read from ``/proc``)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

COSIM = [sys.executable, "-m", "cosim"]


def summary(path: Path) -> dict[str, Any] | None:
    """``summary.json`` (written atomically: whole or absent)."""
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        return None


def start(args: Sequence[str], log: Path) -> subprocess.Popen[bytes]:
    """``python -m cosim ARGS`` in a process group of its own (as a shell job), output to ``log``."""
    with log.open("wb") as f:
        return subprocess.Popen([*COSIM, *args], stdout=f, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, process_group=0)


def wait_partial(out: Path, proc: subprocess.Popen[bytes], ok: Callable[[dict[str, Any]], bool],
                 timeout: float = 240.0) -> dict[str, Any]:
    """The partial ``summary.json`` once ``ok`` holds for it (the coordinator writes it about
    every second while the run goes on; it signals nothing else)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        s = summary(out / "summary.json")
        if s is not None and s.get("partial") and ok(s):
            return s
        assert proc.poll() is None, f"cosim ended by itself with {proc.returncode}"
        time.sleep(0.05)  # polling a file with a deadline
    raise AssertionError(f"no partial summary as expected within {timeout:g} s: {s}")


def words(text: str) -> str:
    """``text`` with its line breaks and runs of spaces as single spaces (rich wraps stderr)."""
    return " ".join(text.split())


def children(pid: int) -> list[int]:
    """The processes whose parent is ``pid``."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
            out.append(int(d.name))
    return sorted(out)


def cmdline(pid: int) -> list[str]:
    try:
        return (Path("/proc") / str(pid) / "cmdline").read_bytes().decode().split("\0")
    except OSError:
        return []


def alive(pid: int) -> bool:
    """Whether ``pid`` exists and is not a zombie."""
    try:
        stat = (Path("/proc") / str(pid) / "stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def agents_of(pid: int) -> dict[str, int]:
    """The agent processes among the children of ``pid``: their ``--agents`` -> pid."""
    out = {}
    for c in children(pid):
        argv = cmdline(c)
        if "agent" in argv and "--agents" in argv:
            out[argv[argv.index("--agents") + 1]] = c
    return out


def kill_all(pids: Sequence[int]) -> None:
    """SIGKILL whichever of ``pids`` is still there (a failed test's clean-up)."""
    for pid in pids:
        if alive(pid):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def wait_line(log: Path, text: str, proc: subprocess.Popen[bytes], timeout: float = 240.0) -> str:
    """The first line of ``log`` (a process's output) holding ``text``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for line in log.read_text(errors="replace").splitlines():
            if text in line:
                return line
        assert proc.poll() is None, f"ended with {proc.returncode} before saying {text!r}"
        time.sleep(0.05)  # polling a file with a deadline
    raise AssertionError(f"no {text!r} in {log} within {timeout:g} s")
