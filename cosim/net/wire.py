"""The wire format of the zenoh transports (version 2): its layouts, encoders and headers
(the validating decoder of its records is :mod:`cosim.net.wire_check`).

Every data-plane message is little-endian with fixed offsets, so that any zenoh
client in any language can decode it with the layout alone (cosim/docs/wire.md
has the same tables). Three kinds share a 4-byte preamble (magic ``"CZ"``, i.e.
``0x5A43`` as a little-endian u16, then the version and the kind):

* :data:`BEACON` (kind 1, 88 bytes): one agent's beacon, the payload of every put
  on ``cosim/<run_id>/agents/<id>/state``; in a run in space (``scenario.dimensions = 3``)
  :data:`BEACON_3D` (kind 4, 112 bytes), the same record and the altitude after it
  (:data:`SPACE`; a planar run's bytes are :data:`PLANAR`'s, as they were);
* :data:`BATCH` (kind 2, a 48-byte header and ``count`` beacon records): every
  beacon one process sent during one synchronization window, the payload of
  ``cosim/<run_id>/win/<proc>``, read by every other process of the run;
* aggregate (kind 3, a 48-byte header and ``parts`` whole batches): the batches
  of one window put together (by a receiving process, to decode them in one pass;
  by the coordinator, for the log a new life replays after a crash).

On the wire each message is followed by its 16-byte tag (:mod:`cosim.net.auth`), which
the receiver checks before anything here reads the message: the decoders below
take the message without it.

Decoding never raises: a payload that fails a check is dropped and counted by
reason (:data:`REASONS`) into a ``dict[str, int]``, the transports' ``medium.counters.rejected``.
"""

from __future__ import annotations

import hashlib
import struct
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from cosim.model.beacon import ORIGIN, WIDTH, WIDTH_3D, Col
from cosim.net import _wire_kernel as WK
from cosim.net import zsession
from cosim.net.auth import TAG_SIZE

MAGIC = 0x5A43  #: the bytes "CZ"
VERSION = 2  #: 2: every message ends with a tag (cosim.net.auth)
KIND_BEACON = 1
KIND_BATCH = 2
KIND_AGGREGATE = 3
KIND_BEACON_3D = 4  #: a beacon of a run in space: the planar record, then z, vz, tz

#: beacon record: magic, version, kind, run hash, sender, life, seq, tick,
#: t_send (s), x, y (m), vx, vy (m/s), tx, ty (m, true position: emulation header)
BEACON = struct.Struct("<HBBQIIIQ7d")
#: beacon record in space: the planar record's fields, then z (m), vz (m/s), tz (m, true altitude)
BEACON_3D = struct.Struct("<HBBQIIIQ10d")
#: batch entry: a beacon record, then the id of the agent that really sent it and 4 spare bytes
ENTRY_TAIL = struct.Struct("<II")
ENTRY_SIZE = BEACON.size + ENTRY_TAIL.size
#: batch header: magic, version, kind, run hash, proc, flags, window, start tick,
#: end tick (exclusive), count of batch entries that follow
BATCH = struct.Struct("<HBBQIIQQQI")
#: aggregate header: magic, version, kind, run hash, parts, flags, window, start
#: tick, end tick, byte length of what follows (the parts table, then the entries)
AGGREGATE = BATCH
PART = struct.Struct("<II")  #: a row of an aggregate's parts table: proc, count of its entries
HEADER_SIZE = BATCH.size
BEACON_MESSAGE_SIZE = BEACON.size + TAG_SIZE  #: a beacon record and its tag, as put on ``agents/<id>/state``
_U32 = struct.Struct("<I")

FLAG_LAST = 1  #: aggregate flag: the run's last window
FLAG_STOP = 1  #: batch flag: its sender was asked to stop; every process stops at this window's boundary

_BEACON_FIELDS = [
    ("magic", "<u2"), ("version", "u1"), ("kind", "u1"), ("run", "<u8"),
    ("sender", "<u4"), ("life", "<u4"), ("seq", "<u4"), ("tick", "<u8"),
    ("t_send", "<f8"), ("x", "<f8"), ("y", "<f8"), ("vx", "<f8"), ("vy", "<f8"),
    ("tx", "<f8"), ("ty", "<f8"),
]
_SPACE_FIELDS = [*_BEACON_FIELDS, ("z", "<f8"), ("vz", "<f8"), ("tz", "<f8")]
BEACON_DTYPE = np.dtype(_BEACON_FIELDS)
ENTRY_DTYPE = np.dtype([*_BEACON_FIELDS, ("origin", "<u4"), ("spare", "<u4")])
BEACON_3D_DTYPE = np.dtype(_SPACE_FIELDS)
ENTRY_3D_DTYPE = np.dtype([*_SPACE_FIELDS, ("origin", "<u4"), ("spare", "<u4")])
_FLOATS = ("t_send", "x", "y", "vx", "vy", "tx", "ty")
_FLOATS_3D = ("z", "vz", "tz")  #: after ty in a record in space; columns Col.Z, VZ, TZ of its rows
#: decoded rows: the kernel's beacon fields, then (if the kernel has one) the origin column
ROW_WIDTH = WIDTH


@dataclass(frozen=True)
class Layout:
    """A run's beacon record on the wire: :data:`PLANAR` or, in space, :data:`SPACE`."""

    dims: int  #: 2 (a plane) or 3 (space)
    kind: int  #: the record's kind
    record: struct.Struct  #: the record (its tag or batch-entry tail follow)
    width: int  #: columns of its decoded rows (:mod:`cosim.model.beacon`)

    @property
    def record_size(self) -> int:
        """Bytes of a record."""
        return self.record.size

    @property
    def entry_size(self) -> int:
        """Bytes of a batch entry: the record, the origin (u32) and 4 spare bytes."""
        return self.record.size + ENTRY_TAIL.size

    def dtype(self, entries: bool) -> np.dtype:
        """The records (or batch entries) as a NumPy structured type."""
        if self.dims == 2:
            return ENTRY_DTYPE if entries else BEACON_DTYPE
        return ENTRY_3D_DTYPE if entries else BEACON_3D_DTYPE


PLANAR = Layout(2, KIND_BEACON, BEACON, WIDTH)  #: a planar run's: 88-byte records, 96-byte entries
SPACE = Layout(3, KIND_BEACON_3D, BEACON_3D, WIDTH_3D)  #: a run in space's: 112-byte records, 120-byte entries


def layout(dims: int) -> Layout:
    """The wire's layout of a run in ``dims`` dimensions (2 or 3)."""
    if dims not in (2, 3):
        raise ValueError(f"dimensions must be 2 or 3, got {dims!r}")
    return PLANAR if dims == 2 else SPACE


def _of_rows(width: int) -> Layout:
    """The layout of beacon rows ``width`` columns wide (rows of a run in space have the altitude)."""
    return SPACE if width > Col.Z else PLANAR

#: every reason a payload or a record can be rejected for
REASONS = (
    "length",     # payload too short, too long, or not a whole number of records
    "magic",      # not "CZ"
    "version",    # a version this decoder does not speak
    "kind",       # a message kind not expected on this key
    "run",        # another run's hash
    "proc",       # not a process of the run, or not its key (an id spelled otherwise than its keys spell it)
    "window",     # batch or aggregate for a window that is not the expected one
    "origin",     # the agent that sent it (key expression or batch entry) is not one it may be
    "sender",     # claimed sender out of range or not the one it came from
    "nonfinite",  # NaN or infinite time, position or velocity
    "range",      # |position| or |velocity| beyond MAX_ABS
    "tick",       # send tick outside the window or not yet reached
    "time",       # t_send differs from tick * dt
    "seq",        # sequence number replayed, going backwards, or beyond the send tick
    "control",    # a control message that is not a JSON object with a type
    "result",     # a result envelope that cannot be read
    "mac",        # its tag does not check: forged, altered, or of another run, key, sender or session
    "liveliness", # a liveliness token's going not taken as a loss: a token is still on its key, or no answer
    "early",      # a batch come while its receiver joins, beyond what it keeps until it can check it
)

MAX_ABS = 1e9  #: largest plausible |coordinate| (m) or |velocity| (m/s)
MAX_LIFE = 2**20  #: lives beyond this are implausible (and would not fit a float64 row exactly)
_NO_PROCS = np.zeros(0, dtype=np.int64)
_MAX_U32 = 2**32 - 1


def _clamp(tick: int) -> int:
    """A tick bound as an int64 (bounds from a header may be any u64)."""
    return min(max(int(tick), 0), 2**63 - 1)


def run_hash(run_id: str) -> int:
    """64-bit id of a run: the first 8 bytes of BLAKE2b(run_id), as a little-endian u64."""
    return int.from_bytes(hashlib.blake2b(run_id.encode(), digest_size=8).digest(), "little")


def short(buf: bytes, offset: int, n: int, size: int, rejected: dict[str, int]) -> bool:
    """Whether ``buf[offset:]`` cannot hold ``n`` records of ``size`` bytes (or there are
    none); a shortfall counted as ``length``, once per record."""
    if n > 0 and offset >= 0 and len(buf) - offset >= n * size:
        return False
    if n != 0:
        count(rejected, "length", max(n, 1))
    return True


def count(rejected: dict[str, int], reason: str, k: int = 1) -> None:
    """Add ``k`` rejections for ``reason``."""
    rejected[reason] = rejected.get(reason, 0) + k


# -- encoding ------------------------------------------------------------------------

def encode_beacon(row: tuple[float, ...] | npt.NDArray[np.float64], run: int) -> bytes:
    """One beacon (a row of :data:`cosim.model.beacon.FIELDS`) as an 88-byte record, or,
    a row of a run in space (:data:`cosim.model.beacon.WIDTH_3D` wide), a 112-byte one."""
    q = int(row[Col.SEQ])
    head = (int(row[Col.SENDER]), q >> 32, q & _MAX_U32, int(row[Col.TICK]), float(row[Col.T_SEND]),
            float(row[Col.X]), float(row[Col.Y]), float(row[Col.VX]), float(row[Col.VY]), float(row[Col.TX]),
            float(row[Col.TY]))
    if len(row) <= Col.Z:
        return BEACON.pack(MAGIC, VERSION, KIND_BEACON, run, *head)
    return BEACON_3D.pack(MAGIC, VERSION, KIND_BEACON_3D, run, *head, float(row[Col.Z]), float(row[Col.VZ]),
                          float(row[Col.TZ]))


def encode_entry(row: tuple[float, ...] | npt.NDArray[np.float64], run: int, origin: int) -> bytes:
    """One batch entry: the beacon record and the agent that really sent it (96 bytes,
    or 120 in space)."""
    return encode_beacon(row, run) + ENTRY_TAIL.pack(origin, 0)


def encode_entries(rows: npt.NDArray[np.float64], run: int) -> bytes:
    """Beacon rows (:class:`cosim.model.beacon.Col`) as consecutive batch entries
    (:func:`encode_entry` of each, the origin from the row's origin column), in one
    compiled pass."""
    lay = _of_rows(rows.shape[1])
    buf = np.empty(rows.shape[0] * lay.entry_size // 4, dtype="<u4")
    WK.encode_entries(np.ascontiguousarray(rows, dtype=np.float64), MAGIC | VERSION << 16 | lay.kind << 24,
                      run & _MAX_U32, run >> 32, ORIGIN, buf, buf.view("<f8"))
    return buf.tobytes()


def encode_records(rows: npt.NDArray[np.float64], run: int, origin: npt.NDArray[np.int64] | None = None
                   ) -> bytes:
    """Beacons ``rows`` as consecutive 88-byte records, or as 96-byte batch entries
    if ``origin`` (who really sent each) is given (112 and 120 bytes for rows in space)."""
    lay = _of_rows(rows.shape[1])
    rec = np.zeros(rows.shape[0], dtype=lay.dtype(origin is not None))
    rec["magic"], rec["version"], rec["kind"], rec["run"] = MAGIC, VERSION, lay.kind, run
    rec["sender"] = rows[:, Col.SENDER].astype(np.uint32)
    q = rows[:, Col.SEQ].astype(np.uint64)
    rec["life"] = (q >> np.uint64(32)).astype(np.uint32)
    rec["seq"] = (q & np.uint64(_MAX_U32)).astype(np.uint32)
    rec["tick"] = rows[:, Col.TICK].astype(np.uint64)
    for k, name in enumerate(_FLOATS):
        rec[name] = rows[:, Col.T_SEND + k]
    if lay.dims == 3:
        for k, name in enumerate(_FLOATS_3D):
            rec[name] = rows[:, Col.Z + k]
    if origin is not None:
        rec["origin"] = origin.astype(np.uint32)
    return rec.tobytes()


def encode_batch(rows: npt.NDArray[np.float64], run: int, proc: int, window: int,
                 start_tick: int, end_tick: int, origin: npt.NDArray[np.int64] | None = None,
                 flags: int = 0) -> bytes:
    """The beacons a process sent in window ``[start_tick, end_tick)``; ``origin``:
    who really sent each (default: the sender each claims); ``flags``: :data:`FLAG_STOP`."""
    head = BATCH.pack(MAGIC, VERSION, KIND_BATCH, run, proc, flags, window, start_tick, end_tick, rows.shape[0])
    if not rows.shape[0]:
        return head
    if origin is None:
        origin = rows[:, Col.SENDER].astype(np.int64)
    return head + encode_records(rows, run, origin)


def encode_aggregate(batches: Iterable[bytes], run: int, window: int, start_tick: int,
                     end_tick: int, flags: int = 0, lay: Layout = PLANAR) -> bytes:
    """One window's batches (whole, already checked; their entries of layout ``lay``) as
    one aggregate: the header, a table of (proc, count) and every batch's entries in
    table order."""
    table: list[bytes] = []
    bodies: list[memoryview] = []
    size = 0
    for b in batches:
        proc, n = _U32.unpack_from(b, 12)[0], _U32.unpack_from(b, 44)[0]
        table.append(PART.pack(proc, n))
        body = memoryview(b)[HEADER_SIZE:HEADER_SIZE + n * lay.entry_size]
        bodies.append(body)
        size += PART.size + len(body)
    head = AGGREGATE.pack(MAGIC, VERSION, KIND_AGGREGATE, run, len(table), flags, window, start_tick, end_tick, size)
    return b"".join([head, *table, *bodies])  # one copy of every entry


# -- decoding ------------------------------------------------------------------------

@dataclass(frozen=True)
class BatchHeader:
    proc: int
    flags: int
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


def batch_header(buf: bytes, rejected: dict[str, int], run: int, offset: int = 0,
                 lay: Layout = PLANAR) -> BatchHeader | None:
    """The header of the batch at ``buf[offset:]`` (its entries of layout ``lay``), or None
    (counted) if it is not one."""
    if len(buf) - offset < HEADER_SIZE:
        count(rejected, "length")
        return None
    if not preamble(buf[offset:offset + 12], KIND_BATCH, rejected, run):
        return None
    _, _, _, _, proc, flags, window, start, end, n = BATCH.unpack_from(buf, offset)
    if start > end:
        count(rejected, "window")
        return None
    if len(buf) - offset - HEADER_SIZE < n * lay.entry_size:
        count(rejected, "length")
        return None
    return BatchHeader(proc, flags, window, start, end, n)


def sent_batch(buf: bytes, proc: int, rejected: dict[str, int], run: int, lay: Layout = PLANAR
               ) -> BatchHeader | None:
    """The header of a whole batch (its tag removed) that process ``proc`` sent, or None
    (counted) if it is not one: :func:`batch_header`'s checks, another process
    (``proc``), a length that is not that of its entries (of layout ``lay``) exactly
    (``length``)."""
    size = lay.entry_size
    if len(buf) >= HEADER_SIZE:  # a good one at once; a bad one through the checks that count it
        magic, version, kind, r, p, flags, window, start, end, n = BATCH.unpack_from(buf)
        if magic == MAGIC and version == VERSION and kind == KIND_BATCH and r == run and p == proc \
                and start <= end and len(buf) == HEADER_SIZE + n * size:
            return BatchHeader(p, flags, window, start, end, n)
    head = batch_header(buf, rejected, run, lay=lay)
    if head is not None and head.proc != proc:
        count(rejected, "proc")
        return None
    if head is not None and len(buf) != HEADER_SIZE + head.count * size:
        count(rejected, "length")
        return None
    return head


def aggregate_header(buf: bytes, rejected: dict[str, int], run: int) -> AggregateHeader | None:
    """The header of an aggregate, or None (counted) if ``buf`` is not one."""
    if len(buf) < HEADER_SIZE:
        count(rejected, "length")
        return None
    magic, version, kind, r, parts, flags, window, start, end, length = AGGREGATE.unpack_from(buf, 0)
    if (magic != MAGIC or version != VERSION or kind != KIND_AGGREGATE or r != run) \
            and not preamble(buf, KIND_AGGREGATE, rejected, run):  # counts the reason
        return None
    if len(buf) != HEADER_SIZE + length:
        count(rejected, "length")
        return None
    if start > end:
        count(rejected, "window")
        return None
    return AggregateHeader(parts, flags, window, start, end, length)


def aggregate_parts(buf: bytes, head: AggregateHeader, rejected: dict[str, int], lay: Layout = PLANAR
                    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], int] | None:
    """(procs, entry counts, offset of the first entry) of an aggregate's parts, or
    None (counted) if the table and the entries (of layout ``lay``) do not add up to its
    length."""
    table = HEADER_SIZE + head.parts * PART.size
    if head.parts > (len(buf) - HEADER_SIZE) // PART.size:
        count(rejected, "length")
        return None
    t = np.frombuffer(buf, dtype="<u4", count=2 * head.parts, offset=HEADER_SIZE).reshape(-1, 2)
    procs, counts = t[:, 0].astype(np.int64), t[:, 1].astype(np.int64)
    if table + int(counts.sum()) * lay.entry_size != len(buf):
        count(rejected, "length")
        return None
    return procs, counts, table


def key_sender(key: str) -> int | None:
    """The agent id in ``cosim/<run>/agents/<id>/state`` (the id spelled as
    :class:`cosim.net.zsession.Keys` spells it), or None."""
    parts = key.rsplit("/", 3)
    if len(parts) != 4 or parts[1] != "agents" or parts[3] != "state":
        return None
    return zsession.key_id(parts[2])  # spelled as the keys spell it: "03" is no agent's key
