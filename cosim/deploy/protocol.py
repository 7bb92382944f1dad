"""Control-plane messages of a deployment and the envelope of an agent process's results.

Control messages are small JSON objects with a ``type`` (see the README's deployment section).
A result is ``b"CZR1"``, a little-endian u32 length, that many bytes of JSON
(counters, timings) and then an ``.npz`` archive of the process's recordings.
"""

from __future__ import annotations

import io
import json
import struct
from typing import Any

import numpy as np
import numpy.typing as npt

PROTOCOL = 1
RESULT_MAGIC = b"CZR1"


class DeployError(RuntimeError):
    """A deployment cannot go on; the message says which wait or check failed."""


class StopRun(Exception):
    """Raised inside the simulation to end it at a window boundary (``tick``).

    SimPy re-raises a process's exception as ``type(e)(*e.args)``: the arguments
    are the constructor's."""

    def __init__(self, tick: int, reason: str) -> None:
        super().__init__(tick, reason)
        self.tick = tick
        self.reason = reason

    def __str__(self) -> str:
        return f"stopped at tick {self.tick}: {self.reason}"


def dumps(msg: dict[str, Any]) -> bytes:
    """A control message as bytes."""
    return json.dumps(msg, separators=(",", ":"), allow_nan=False).encode()


def loads(payload: bytes) -> dict[str, Any] | None:
    """A control message, or None if ``payload`` is not a JSON object with a type."""
    try:
        msg = json.loads(payload.decode())
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        return None
    if not isinstance(msg, dict) or not isinstance(msg.get("type"), str):
        return None
    return msg


def pack_result(meta: dict[str, Any], arrays: dict[str, npt.NDArray[Any]]) -> bytes:
    """The result envelope: JSON ``meta`` and the recordings ``arrays``."""
    head = json.dumps(meta, separators=(",", ":"), allow_nan=False).encode()
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    return RESULT_MAGIC + struct.pack("<I", len(head)) + head + buf.getvalue()


def unpack_result(payload: bytes) -> tuple[dict[str, Any], dict[str, npt.NDArray[Any]]] | None:
    """(meta, arrays) of a result envelope, or None if it is malformed."""
    if len(payload) < 8 or payload[:4] != RESULT_MAGIC:
        return None
    (n,) = struct.unpack_from("<I", payload, 4)
    if 8 + n > len(payload):
        return None
    meta = _json(payload[8:8 + n])
    if meta is None:
        return None
    try:
        with np.load(io.BytesIO(payload[8 + n:]), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (ValueError, OSError, EOFError, KeyError):
        return None
    return meta, arrays


def _json(b: bytes) -> dict[str, Any] | None:
    try:
        v = json.loads(b.decode())
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        return None
    return v if isinstance(v, dict) else None


def windows(total_ticks: int, window_ticks: int) -> int:
    """How many windows cover ``[0, total_ticks)``."""
    return -(-total_ticks // window_ticks)


def window_span(w: int, total_ticks: int, window_ticks: int) -> tuple[int, int]:
    """Ticks ``[start, end)`` of window ``w`` (the last one may be short)."""
    start = w * window_ticks
    return start, min(start + window_ticks, total_ticks)
