"""The wire format of the zenoh transports (version 1), and its validating decoder.

Every data-plane message is little-endian with fixed offsets, so that any zenoh
client in any language can decode it with the layout alone (``docs/deploy.md``
has the same tables). Three kinds share a 4-byte preamble (magic ``"CZ"``, i.e.
``0x5A43`` as a little-endian u16, then the version and the kind):

* :data:`BEACON` (kind 1, 88 bytes): one agent's beacon, the payload of every put
  on ``cosim/<run_id>/agents/<id>/state``;
* :data:`BATCH` (kind 2, a 48-byte header and ``count`` beacon records): every
  beacon one process sent during one synchronization window, the payload of
  ``cosim/<run_id>/win/<proc>``;
* aggregate (kind 3, a 48-byte header and ``parts`` whole batches): the batches
  of one window gathered by the coordinator, the payload of ``cosim/<run_id>/sync``.

Decoding never raises: a payload that fails a check is dropped and counted by
reason (:data:`REASONS`) into a ``dict[str, int]``, the transports' ``medium.counters.rejected``.
"""

from __future__ import annotations

import hashlib
import math
import struct
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from cosim.messages import NF

MAGIC = 0x5A43  #: the bytes "CZ"
VERSION = 1
KIND_BEACON = 1
KIND_BATCH = 2
KIND_AGGREGATE = 3

#: beacon record: magic, version, kind, run hash, sender, epoch, seq, tick,
#: t_send (s), x, y (m), vx, vy (m/s), tx, ty (m, true position: emulation header)
BEACON = struct.Struct("<HBBQIIIQ7d")
#: batch header: magic, version, kind, run hash, proc, epoch, window, start tick,
#: end tick (exclusive), count of beacon records that follow
BATCH = struct.Struct("<HBBQIIQQQI")
#: aggregate header: magic, version, kind, run hash, parts, flags, window, start
#: tick, end tick, byte length of the parts that follow
AGGREGATE = BATCH
HEADER_SIZE = BATCH.size

FLAG_LAST = 1  #: aggregate flag: the run's last window

BEACON_DTYPE = np.dtype([
    ("magic", "<u2"), ("version", "u1"), ("kind", "u1"), ("run", "<u8"),
    ("sender", "<u4"), ("epoch", "<u4"), ("seq", "<u4"), ("tick", "<u8"),
    ("t_send", "<f8"), ("x", "<f8"), ("y", "<f8"), ("vx", "<f8"), ("vy", "<f8"),
    ("tx", "<f8"), ("ty", "<f8"),
])
_FLOATS = ("t_send", "x", "y", "vx", "vy", "tx", "ty")

#: every reason a payload or a record can be rejected for
REASONS = (
    "length",     # payload too short, too long, or not a whole number of records
    "magic",      # not "CZ"
    "version",    # a version this decoder does not speak
    "kind",       # a message kind not expected on this key
    "run",        # another run's hash
    "proc",       # batch from a process that is not part of the run, or not matching its key
    "window",     # batch or aggregate for a window that is not the expected one
    "sender",     # sender id out of range or not matching the key expression / process
    "epoch",      # sender's life number is not the current one
    "nonfinite",  # NaN or infinite time, position or velocity
    "range",      # |position| or |velocity| beyond MAX_ABS
    "tick",       # send tick outside the window or not yet reached
    "time",       # t_send differs from tick * dt
    "seq",        # sequence number replayed, going backwards, or beyond the send tick
)

MAX_ABS = 1e9  #: largest plausible |coordinate| (m) or |velocity| (m/s)
_MAX_U32 = 2**32 - 1


def run_hash(run_id: str) -> int:
    """64-bit id of a run: the first 8 bytes of BLAKE2b(run_id), as a little-endian u64."""
    return int.from_bytes(hashlib.blake2b(run_id.encode(), digest_size=8).digest(), "little")


def count(rejected: dict[str, int], reason: str, k: int = 1) -> None:
    """Add ``k`` rejections for ``reason``."""
    rejected[reason] = rejected.get(reason, 0) + k


# -- encoding ------------------------------------------------------------------------

def encode_beacon(row: tuple[float, ...] | npt.NDArray[np.float64], run: int, epoch: int = 0) -> bytes:
    """One beacon (a row of :data:`cosim.messages.FIELDS`) as an 88-byte record."""
    return BEACON.pack(MAGIC, VERSION, KIND_BEACON, run, int(row[0]), epoch, int(row[1]), int(row[2]),
                       float(row[3]), float(row[4]), float(row[5]), float(row[6]), float(row[7]),
                       float(row[8]), float(row[9]))


def encode_records(rows: npt.NDArray[np.float64], run: int, epoch: int = 0) -> bytes:
    """Beacons ``rows`` (m, NF) as m consecutive 88-byte records."""
    rec = np.zeros(rows.shape[0], dtype=BEACON_DTYPE)
    rec["magic"], rec["version"], rec["kind"], rec["run"], rec["epoch"] = MAGIC, VERSION, KIND_BEACON, run, epoch
    rec["sender"] = rows[:, 0].astype(np.uint32)
    rec["seq"] = rows[:, 1].astype(np.uint32)
    rec["tick"] = rows[:, 2].astype(np.uint64)
    for k, name in enumerate(_FLOATS):
        rec[name] = rows[:, 3 + k]
    return rec.tobytes()


def encode_batch(rows: npt.NDArray[np.float64], run: int, proc: int, window: int,
                 start_tick: int, end_tick: int, epoch: int = 0) -> bytes:
    """The beacons a process sent in window ``[start_tick, end_tick)``."""
    head = BATCH.pack(MAGIC, VERSION, KIND_BATCH, run, proc, epoch, window, start_tick, end_tick,
                      rows.shape[0])
    return head + encode_records(rows, run) if rows.shape[0] else head


def encode_aggregate(parts: Iterable[bytes], run: int, window: int, start_tick: int,
                     end_tick: int, flags: int = 0) -> bytes:
    """Whole batches of one window, concatenated behind one header."""
    parts = list(parts)
    body = b"".join(parts)
    return AGGREGATE.pack(MAGIC, VERSION, KIND_AGGREGATE, run, len(parts), flags, window,
                          start_tick, end_tick, len(body)) + body


# -- decoding ------------------------------------------------------------------------

@dataclass(frozen=True)
class BatchHeader:
    proc: int
    epoch: int
    window: int
    start_tick: int
    end_tick: int
    count: int


@dataclass(frozen=True)
class AggregateHeader:
    parts: int
    flags: int
    window: int
    start_tick: int
    end_tick: int
    length: int


def preamble(buf: bytes, kind: int, rejected: dict[str, int], run: int) -> bool:
    """Check magic, version, kind and run hash of a message (counting a failure)."""
    if len(buf) < 12:
        count(rejected, "length")
        return False
    magic, version, k, r = struct.unpack_from("<HBBQ", buf, 0)
    for ok, reason in ((magic == MAGIC, "magic"), (version == VERSION, "version"),
                       (k == kind, "kind"), (r == run, "run")):
        if not ok:
            count(rejected, reason)
            return False
    return True


def batch_header(buf: bytes, rejected: dict[str, int], run: int, offset: int = 0) -> BatchHeader | None:
    """The header of the batch at ``buf[offset:]``, or None (counted) if it is not one."""
    if len(buf) - offset < HEADER_SIZE:
        count(rejected, "length")
        return None
    if not preamble(buf[offset:offset + 12], KIND_BATCH, rejected, run):
        return None
    _, _, _, _, proc, epoch, window, start, end, n = BATCH.unpack_from(buf, offset)
    if start > end:
        count(rejected, "window")
        return None
    if len(buf) - offset - HEADER_SIZE < n * BEACON.size:
        count(rejected, "length")
        return None
    return BatchHeader(proc, epoch, window, start, end, n)


def aggregate_header(buf: bytes, rejected: dict[str, int], run: int) -> AggregateHeader | None:
    """The header of an aggregate, or None (counted) if ``buf`` is not one."""
    if len(buf) < HEADER_SIZE:
        count(rejected, "length")
        return None
    if not preamble(buf, KIND_AGGREGATE, rejected, run):
        return None
    _, _, _, _, parts, flags, window, start, end, length = AGGREGATE.unpack_from(buf, 0)
    if len(buf) != HEADER_SIZE + length:
        count(rejected, "length")
        return None
    if start > end:
        count(rejected, "window")
        return None
    return AggregateHeader(parts, flags, window, start, end, length)


def split_aggregate(buf: bytes, head: AggregateHeader, rejected: dict[str, int], run: int
                    ) -> list[tuple[BatchHeader, int]]:
    """(header, offset of its records) of every batch in an aggregate; a malformed
    part ends the walk (the rest cannot be framed) and is counted."""
    out: list[tuple[BatchHeader, int]] = []
    off = HEADER_SIZE
    for _ in range(head.parts):
        bh = batch_header(buf, rejected, run, off)
        if bh is None:
            return out
        out.append((bh, off + HEADER_SIZE))
        off += HEADER_SIZE + bh.count * BEACON.size
    if off != len(buf):
        count(rejected, "length")
    return out


@dataclass
class Validator:
    """Checks beacon records against what the run allows.

    ``n_agents`` bounds the sender ids; ``dt`` (s) ties t_send to the tick;
    sequence numbers must grow per sender (a replay or a step back is rejected).
    """

    run: int
    n_agents: int
    dt: float
    epoch: int = 0
    last_seq: npt.NDArray[np.int64] = field(init=False)

    def __post_init__(self) -> None:
        self.last_seq = np.full(self.n_agents, -1, dtype=np.int64)

    def records(self, buf: bytes, offset: int, n: int, rejected: dict[str, int],
                allowed: npt.NDArray[np.bool_] | None, tick_lo: int, tick_hi: int, *,
                owner: npt.NDArray[np.int64] | None = None,
                proc_of: npt.NDArray[np.int64] | None = None) -> npt.NDArray[np.float64]:
        """Decode ``n`` records at ``buf[offset:]`` into rows (k, NF) of the valid ones,
        sorted by (tick, sender, seq). ``allowed``: which senders may appear (by id);
        ``owner`` (per record) and ``proc_of`` (per agent): the process each record
        came from and the one hosting each agent, which must agree; a valid
        record's tick lies in ``[tick_lo, tick_hi)``."""
        if n == 0:
            return np.empty((0, NF))
        if offset < 0 or n < 0 or len(buf) - offset < n * BEACON.size:
            count(rejected, "length", max(n, 1))
            return np.empty((0, NF))
        rec = np.frombuffer(buf, dtype=BEACON_DTYPE, count=n, offset=offset)
        bad = np.zeros(n, dtype=bool)

        def check(ok: npt.NDArray[np.bool_], reason: str) -> None:
            new = ~ok & ~bad
            k = int(new.sum())
            if k:
                count(rejected, reason, k)
                bad[new] = True

        check(rec["magic"] == MAGIC, "magic")
        check(rec["version"] == VERSION, "version")
        check(rec["kind"] == KIND_BEACON, "kind")
        check(rec["run"] == np.uint64(self.run), "run")
        sender = rec["sender"].astype(np.int64)
        in_range = sender < self.n_agents
        ok_sender = in_range.copy()
        if allowed is not None:
            ok_sender[in_range] = allowed[sender[in_range]]
        if owner is not None and proc_of is not None:
            ok_sender[in_range] &= proc_of[sender[in_range]] == owner[in_range]
        check(ok_sender, "sender")
        check(rec["epoch"] == self.epoch, "epoch")
        f = np.stack([rec[k] for k in _FLOATS], axis=1)
        check(np.isfinite(f).all(axis=1), "nonfinite")
        with np.errstate(invalid="ignore"):
            check((np.abs(f[:, 1:]) <= MAX_ABS).all(axis=1), "range")
        tick = rec["tick"]
        in_win = (tick >= np.uint64(max(tick_lo, 0))) & (tick < np.uint64(max(tick_hi, 0)))
        check(in_win, "tick")
        tk = tick.astype(np.float64)
        with np.errstate(invalid="ignore"):
            check(np.abs(f[:, 0] - tk * self.dt) <= 1e-9 * np.maximum(1.0, tk * self.dt), "time")
        seq = rec["seq"].astype(np.int64)
        check(seq <= tick.astype(np.int64), "seq")
        keep = np.flatnonzero(~bad)
        if keep.size == 0:
            return np.empty((0, NF))
        rows = np.empty((keep.size, NF))
        rows[:, 0] = sender[keep]
        rows[:, 1] = seq[keep]
        rows[:, 2] = tk[keep]
        rows[:, 3:] = f[keep]
        order = np.lexsort((rows[:, 1], rows[:, 0], rows[:, 2]))
        rows = rows[order]
        return self._monotone(rows, rejected)

    def _monotone(self, rows: npt.NDArray[np.float64], rejected: dict[str, int]) -> npt.NDArray[np.float64]:
        """Keep, per sender and in tick order, only sequence numbers above every one
        accepted before (a replay, a duplicate or a step back is rejected)."""
        s = rows[:, 0].astype(np.int64)
        q = rows[:, 1].astype(np.int64)
        order = np.lexsort((q, rows[:, 2], s))  # sender, tick, seq
        so, qo = s[order], q[order]
        key = so * (1 << 33) + qo  # seq < 2**32: groups never mix in the running max
        run_max = np.maximum.accumulate(key)
        prev = np.full(so.size, -1, dtype=np.int64)
        same = np.zeros(so.size, dtype=bool)
        same[1:] = so[1:] == so[:-1]
        prev[1:] = np.where(same[1:], run_max[:-1] - so[1:] * (1 << 33), -1)
        prev = np.maximum(prev, self.last_seq[so])
        ok = np.empty(so.size, dtype=bool)
        ok[order] = qo > prev
        k_bad = int((~ok).sum())
        if k_bad:
            count(rejected, "seq", k_bad)
            rows, s, q = rows[ok], s[ok], q[ok]
        if rows.shape[0]:
            np.maximum.at(self.last_seq, s, q)
        return rows


def decode_beacon(buf: bytes, key_sender: int | None, v: Validator, rejected: dict[str, int],
                  tick_lo: int, tick_hi: int) -> npt.NDArray[np.float64]:
    """One beacon message (put on ``agents/<key_sender>/state``): rows (0 or 1, NF)."""
    if len(buf) != BEACON.size:
        count(rejected, "length")
        return np.empty((0, NF))
    if key_sender is None or not 0 <= key_sender < v.n_agents:
        count(rejected, "sender")
        return np.empty((0, NF))
    allowed = np.zeros(v.n_agents, dtype=bool)
    allowed[key_sender] = True
    return v.records(buf, 0, 1, rejected, allowed, tick_lo, tick_hi)


def key_sender(key: str) -> int | None:
    """The agent id in ``cosim/<run>/agents/<id>/state``, or None."""
    parts = key.rsplit("/", 3)
    if len(parts) != 4 or parts[1] != "agents" or parts[3] != "state":
        return None
    s = parts[2]
    if not s.isdigit() or len(s) > 9:
        return None
    return int(s)


def describe() -> list[tuple[int, int, str, str, str]]:
    """(offset, size, type, field, unit) of the beacon record, for the docs."""
    out = []
    off = 0
    units = {"t_send": "s", "x": "m", "y": "m", "vx": "m/s", "vy": "m/s", "tx": "m", "ty": "m"}
    for name in BEACON_DTYPE.names or ():
        dt = BEACON_DTYPE.fields[name][0]  # type: ignore[index]
        out.append((off, dt.itemsize, dt.str, name, units.get(name, "")))
        off += dt.itemsize
    return out


def finite_row(row: tuple[float, ...]) -> bool:
    """Whether a row to be sent is encodable (ids in u32, finite floats)."""
    return (0 <= row[0] <= _MAX_U32 and 0 <= row[1] <= _MAX_U32 and row[2] >= 0
            and all(math.isfinite(x) for x in row[3:]))
