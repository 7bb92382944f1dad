"""``crash`` faults in a deployment: the real agent process dies, a new one takes over.

A crashing agent runs alone in its process (the launcher gives it one; the
coordinator refuses a run where it shares one). Its first life runs the kernel as
usual, so the agent crashes at its tick inside the process exactly as in process;
at the end of the window holding the crash tick (the *die window*) the process
publishes its batch, waits for that window's aggregate (the proof that its batch
is in) and kills itself with SIGKILL: a real, abrupt death, nothing flushed.

The coordinator logs every aggregate it publishes. When the run reaches the
window holding the restart tick (the *back window*; with no restart, the end of
the run) it has a new process started for the agent (``cosim agent --life L``);
that process receives the log of the windows before the back window, replays
them through the same kernel (for its one agent: the crash at its tick, the
medium's bookkeeping while it is down, the restart at its tick as a new life with
a new life in its sequence numbers, tables lost, from where it stood) and then joins the
windows live. So its recordings and counters are those of the in-process run,
the killed life's included.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

from cosim import faults as F
from cosim.config import ConfigError
from cosim.config.runspec import RunSpec
from cosim.deploy.schedule import WindowSchedule

REPLAY_MAGIC = b"CZP1"
_HEAD = struct.Struct("<4sII")  # magic, chunk index, chunk count
_LEN = struct.Struct("<I")
CHUNK_BYTES = 1 << 20  #: aggregates per replay put, at most about this many bytes


@dataclass(frozen=True)
class ProcessCrash:
    """One crash fault of a deployment, in ticks and windows."""

    fault: int  #: its index in ``[[faults]]``
    agent: int
    crash_tick: int
    restart_tick: int | None
    die_window: int  #: the first life dies once it holds this window's aggregate
    back_window: int  #: the new life runs live from this window (the window count: it only reports)


def restart_ticks(run: RunSpec, total_ticks: int) -> list[int]:
    """The ticks before the horizon at which crashed agents restart (their beacons' new phases)."""
    g = run.time
    return sorted({g.ticks(f.restart) for f in run.faults if isinstance(f, F.Crash)
                   and f.restart is not None and g.ticks(f.start) < total_ticks} - {0})


def schedule(run: RunSpec, total_ticks: int, windows: int | WindowSchedule) -> list[ProcessCrash]:
    """The crash faults of ``run`` that happen before the horizon, on the windows
    (a :class:`~cosim.deploy.schedule.WindowSchedule`, or windows of that many ticks)."""
    if isinstance(windows, int):
        windows = WindowSchedule.uniform(total_ticks, windows)
    n_windows = len(windows)
    out: list[ProcessCrash] = []
    g = run.time
    for f in run.faults:
        if not isinstance(f, F.Crash):
            continue
        k = f.index
        s = g.ticks(f.start)
        if s >= total_ticks:
            continue
        r = g.ticks(f.restart) if f.restart is not None else None
        dw = windows.index(s)
        bw = windows.index(r) if r is not None and r < total_ticks else n_windows
        if bw <= dw:
            a, b = windows.span(dw)
            raise ConfigError(
                f"faults[{k}]: in a deployment the restart ({f.restart:g} s) must come at least one "
                f"synchronization window after the window of the crash ({f.start:g} s, in window "
                f"[{a}, {b}) of {b - a} tick(s))")
        if any(c.agent == f.agent for c in out):
            raise ConfigError(f"faults[{k}]: agent {f.agent} crashes twice; a deployment takes one "
                              f"crash per agent")
        out.append(ProcessCrash(k, f.agent, s, r, dw, bw))
    return out


def replay_groups(lengths: Sequence[int], chunk_bytes: int = CHUNK_BYTES) -> list[range]:
    """The windows of each replay chunk (at least one chunk), from the aggregates'
    lengths alone, so that a log can be sent chunk by chunk from disk."""
    bounds = [0]
    size = 0
    for k, n in enumerate(lengths):
        if size and size + n > chunk_bytes:
            bounds.append(k)
            size = 0
        size += n + _LEN.size
    bounds.append(len(lengths))
    return [range(bounds[i], bounds[i + 1]) for i in range(len(bounds) - 1)]


def pack_chunk(index: int, total: int, aggregates: Sequence[bytes]) -> bytes:
    """One replay chunk: ``b"CZP1"``, u32 index, u32 count, then length-prefixed aggregates."""
    return _HEAD.pack(REPLAY_MAGIC, index, total) + b"".join(_LEN.pack(len(a)) + a for a in aggregates)


def pack_replay(aggregates: list[bytes], chunk_bytes: int = CHUNK_BYTES) -> list[bytes]:
    """The aggregates of windows ``0, 1, ...`` as replay chunks (:func:`pack_chunk`)."""
    groups = replay_groups([len(a) for a in aggregates], chunk_bytes)
    return [pack_chunk(i, len(groups), [aggregates[k] for k in g]) for i, g in enumerate(groups)]


def unpack_replay(chunk: bytes) -> tuple[int, int, list[bytes]] | None:
    """(index, count, aggregates) of a replay chunk, or None if it is not one."""
    if len(chunk) < _HEAD.size:
        return None
    magic, index, total = _HEAD.unpack_from(chunk)
    if magic != REPLAY_MAGIC or index >= total:
        return None
    out, at = [], _HEAD.size
    while at < len(chunk):
        if at + _LEN.size > len(chunk):
            return None
        (n,) = _LEN.unpack_from(chunk, at)
        at += _LEN.size
        if at + n > len(chunk):
            return None
        out.append(chunk[at:at + n])
        at += n
    return index, total, out
