"""A ``cosim deploy`` or ``cosim coordinator`` subprocess and its process tree, for the
liveness tests (Linux: the tree is read from ``/proc``)."""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

COSIM = [sys.executable, "-m", "cosim"]


def slack(seconds: float) -> float:
    """``seconds`` of slack in a wall-clock bound (the time the code needs beyond a timeout it
    waits: gathering, writing, an interpreter's exit), as on a machine with a core free,
    stretched by the contention measured now: the 1-minute load average per core, at least
    1. The timeouts themselves are never stretched: what a bound checks is the code's
    waiting, not how busy the machine was."""
    return seconds * max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))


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


def descendants(pid: int) -> list[int]:
    """The processes below ``pid``: its children, theirs, ..."""
    out, todo = [], [pid]
    while todo:
        kids = children(todo.pop())
        out += kids
        todo += kids
    return sorted(out)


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


def alive(pid: int) -> bool:
    """Whether ``pid`` exists and is not a zombie."""
    try:
        stat = (Path("/proc") / str(pid) / "stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def agents_of(snapshot: dict[str, Any]) -> dict[str, int]:
    """The agent processes of a run, from its partial summary: their agents (``"4,5,6"``) -> pid."""
    d = snapshot["deploy"]
    return {",".join(map(str, agents)): int(d["pids"][p]) for p, agents in d["assignment"].items()}


def kill_started(started: Sequence[subprocess.Popen[Any]]) -> None:
    """SIGKILL (and reap) whichever of the processes this test started is still running."""
    for p in started:
        if p.poll() is None:
            p.kill()
            p.wait(timeout=10)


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


class Lines:
    """The lines of a child's pipe as they come (a thread reads them): readiness signals
    to wait on instead of a sleep."""

    def __init__(self, pipe: IO[str] | None) -> None:
        assert pipe is not None, "the child's pipe (stdout=subprocess.PIPE, text=True)"
        self.seen: list[str] = []  #: every line taken so far
        self._q: queue.SimpleQueue[str | None] = queue.SimpleQueue()
        threading.Thread(target=self._read, args=(pipe,), daemon=True).start()

    def _read(self, pipe: IO[str]) -> None:
        for line in pipe:
            self._q.put(line.rstrip("\n"))
        self._q.put(None)

    def until(self, ok: Callable[[str], bool], timeout: float | None = None) -> str:
        """The next line for which ``ok`` holds; AssertionError if the pipe ends first, or
        if none comes within ``timeout`` s (None: the child's own bounds end it)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            try:
                line = self._q.get(timeout=None if deadline is None else max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                raise AssertionError(f"no such line within {timeout:g} s; the last ones: {self.seen[-8:]}") from None
            if line is None:
                self._q.put(None)
                raise AssertionError(f"the pipe ended first; the last lines: {self.seen[-8:]}")
            self.seen.append(line)
            if ok(line):
                return line

    def rest(self) -> list[str]:
        """Every line to the end of the pipe (once the child has exited)."""
        while (line := self._q.get()) is not None:
            self.seen.append(line)
        self._q.put(None)
        return self.seen


@dataclass
class Ended:
    """How a ``cosim`` process ended after :func:`act_on` acted on it."""

    code: int  #: its exit code
    snapshot: dict[str, Any]  #: the partial summary that said it was running
    acted: float  #: ``time.time()`` right after the act
    ended: float  #: ``time.time()`` once it had exited
    log: str  #: its output
    left: list[int]  #: its children still there after it exited

    def written(self, out: Path) -> float:
        """Seconds from the act to the last write of ``out/summary.json``."""
        return (out / "summary.json").stat().st_mtime - self.acted


def act_on(args: Sequence[str], out: Path, log: Path, act: Callable[[subprocess.Popen[bytes], dict[str, int]], None],
           *, ready_s: float = 0.3) -> Ended:
    """Start ``cosim ARGS`` (whose outputs go to ``out``), wait until its run has reached
    ``ready_s`` of simulated time, ``act`` on it (given its agent processes by
    ``--agents``), wait for it to exit; whatever of its tree is left is killed."""
    proc = start(args, log)
    kids: list[int] = []
    try:
        snapshot = wait_partial(out, proc, lambda s: s["sim_time_s"] >= ready_s)
        kids = descendants(proc.pid)
        act(proc, agents_of(snapshot))
        acted = time.time()
        code = proc.wait(timeout=120)
        ended = time.time()
        left = [k for k in kids if alive(k)]
    finally:
        kill_all([proc.pid, *kids])
    return Ended(code, snapshot, acted, ended, log.read_text(errors="replace"), left)
