"""The validating decoder of the wire's beacon records (:mod:`cosim.net.wire`): a
:class:`Validator` checks records against what the run allows and returns the rows
that pass; everything else is dropped and counted by reason (:data:`wire.REASONS`).
Decoding never raises.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from cosim.model.beacon import NF, ORIGIN, Col
from cosim.net import _wire_kernel as WK
from cosim.net.wire import (
    _NO_PROCS,
    HEADER_SIZE,
    MAGIC,
    MAX_ABS,
    MAX_LIFE,
    REASONS,
    ROW_WIDTH,
    VERSION,
    Layout,
    _clamp,
    count,
    encode_aggregate,
    encode_batch,
    encode_beacon,
    encode_entries,
    layout,
    run_hash,
    short,
)

if TYPE_CHECKING:
    from cosim.net.medium import PacketCounters


@dataclass
class Validator:
    """Checks beacon records against what the run allows.

    Always (the *integrity* of a message, which an in-process run cannot break):
    magic, version, kind, run, the origin (the agent the key expression or the
    batch entry says sent it) one that may send there, the send tick inside the
    expected window, a finite true position (the emulation header), and a
    sequence number that grows per origin and does not exceed the send tick.

    With ``semantic`` (default) also what a faulty or hostile sender could get
    wrong: the claimed sender is the origin, reported values are finite and
    within :data:`MAX_ABS`, and ``t_send == tick * dt``. The transports leave
    these to the receiver's :meth:`cosim.net.medium.Medium.deliver` when the medium has
    one (so that they are counted per receiver, exactly as in process).

    ``dims``: the run's (3: records of :data:`SPACE`, whose true altitude is checked as the
    true position is, and the reported altitude and climb rate as the position and velocity).
    """

    run: int
    n_agents: int
    dt: float
    semantic: bool = True
    dims: int = 2
    layout: Layout = field(init=False)
    last_seq: npt.NDArray[np.int64] = field(init=False)
    _ip: npt.NDArray[np.int64] = field(init=False, repr=False)
    _rows_buf: npt.NDArray[np.float64] = field(init=False, repr=False)
    _orgs_buf: npt.NDArray[np.int64] = field(init=False, repr=False)
    _tally: npt.NDArray[np.int64] = field(init=False, repr=False)

    def tally(self, counters: PacketCounters) -> dict[str, int]:
        """Where this decoder's rejections go in a medium's ``counters``: with only the
        structural checks (the medium checks the rest per receiver) whatever fails was
        never a packet of the run's senders (``foreign``); otherwise ``rejected``."""
        return counters.rejected if self.semantic else counters.foreign

    def __post_init__(self) -> None:
        self.layout = lay = layout(self.dims)
        self.last_seq = np.full(self.n_agents, -1, dtype=np.int64)
        ip = np.zeros(WK.PN, dtype=np.int64)
        ip[WK.P_N], ip[WK.P_RUN], ip[WK.P_MAXLIFE] = self.n_agents, np.uint64(self.run).view(np.int64), MAX_LIFE
        ip[WK.P_MAGIC], ip[WK.P_VERSION], ip[WK.P_KIND] = MAGIC, VERSION, lay.kind
        ip[WK.P_NF], ip[WK.P_OCOL], ip[WK.P_SEMANTIC] = NF, ORIGIN, int(self.semantic)
        ip[WK.P_WORDS] = lay.record_size // 4
        self._ip = ip
        self._rows_buf = np.empty((64, lay.width))
        self._orgs_buf = np.empty(64, dtype=np.int64)
        self._tally = np.zeros(len(REASONS) + 1, dtype=np.int64)

    def records(self, buf: bytes, offset: int, n: int, rejected: dict[str, int], tick_lo: int,
                tick_hi: int, *, origin: npt.NDArray[np.int64] | None = None,
                owner: npt.NDArray[np.int64] | None = None,
                proc_of: npt.NDArray[np.int64] | None = None) -> npt.NDArray[np.float64]:
        """Decode ``n`` records at ``buf[offset:]`` into rows (k, the layout's ``width``) of
        the valid ones, sorted by (tick, origin, seq).

        Either records (88 bytes; 112 in space) whose origins are ``origin`` (per record, from
        the key expressions), or batch entries (96 or 120 bytes, ``origin`` None) that carry
        theirs; then ``owner`` (per record, the process it came from) and
        ``proc_of`` (per agent, its process) must agree. A valid record's tick lies
        in ``[tick_lo, tick_hi)``. Compiled (:mod:`cosim.net._wire_kernel`)."""
        entries = origin is None
        lay = self.layout
        size = lay.entry_size if entries else lay.record_size
        if short(buf, offset, n, size, rejected):
            return np.empty((0, lay.width))
        if offset % 8 or len(buf) % 8:  # the views below need 8-byte alignment: copy the records
            buf, offset = bytes(buf[offset:offset + n * size]), 0
        w = np.frombuffer(buf, dtype="<u4")
        f = np.frombuffer(buf, dtype="<f8")
        rows = np.empty((n, lay.width))
        orgs = np.empty(n, dtype=np.int64)
        codes = np.empty(n, dtype=np.int8)
        ip = self._ip
        own = owner if owner is not None and proc_of is not None else _NO_PROCS
        ip[WK.P_LO], ip[WK.P_HI], ip[WK.P_OWNER] = _clamp(tick_lo), _clamp(tick_hi), int(own.size > 0)
        k = WK.check(w, f, offset // 4, size // 4, n, _NO_PROCS if entries else np.asarray(origin, dtype=np.int64),
                     own, proc_of if proc_of is not None else _NO_PROCS, ip, self.dt, MAX_ABS, rows, orgs, codes)
        if k < n:
            for code, c in enumerate(np.bincount(codes, minlength=len(REASONS) + 1).tolist()):
                if code and c:
                    count(rejected, REASONS[code - 1], c)
        if k == 0:
            return np.empty((0, lay.width))
        rows, orgs = rows[:k], orgs[:k]
        if k > 1:
            order = np.lexsort((rows[:, Col.SEQ], orgs, rows[:, Col.TICK]))  # tick, origin, seq
            rows, orgs = rows[order], orgs[order]
        ok = np.empty(k, dtype=bool)
        bad = WK.monotone(rows[:, Col.SEQ].astype(np.int64), orgs, self.last_seq, ok)
        if bad:
            count(rejected, "seq", bad)
            rows = rows[ok]
        return rows

    def aggregate(self, buf: bytes, rejected: dict[str, int], me: int, is_proc: npt.NDArray[np.bool_],
                  proc_of: npt.NDArray[np.int64], window: int, start: int, end: int) -> npt.NDArray[np.float64]:
        """Every valid entry of an aggregate for ``window`` (``[start, end)``) but those of
        process ``me``, as rows sorted by (tick, origin, seq), in one compiled pass
        (the checks of :func:`aggregate_header`, :func:`aggregate_parts` and :meth:`records`).
        ``is_proc``: by id, whether it is a process of the run."""
        n = len(buf)
        width = self.layout.width
        if n % 8:
            count(rejected, "length")
            return np.empty((0, width))
        w = np.frombuffer(buf, dtype="<u4")
        f = np.frombuffer(buf, dtype="<f8")
        cap = max((n - HEADER_SIZE) // self.layout.entry_size, 0)
        if self._rows_buf.shape[0] < cap:
            self._rows_buf = np.empty((2 * cap, width))
            self._orgs_buf = np.empty(2 * cap, dtype=np.int64)
        tally = self._tally
        ip = self._ip
        ip[WK.P_LO], ip[WK.P_HI], ip[WK.P_OWNER] = _clamp(start), _clamp(end), 1
        out = np.empty((cap, width))
        m = WK.decode_aggregate(w, f, n, ip, me, is_proc, proc_of, window, start, end, self.dt, MAX_ABS,
                                self._rows_buf, self._orgs_buf, tally, self.last_seq, out)
        if tally[0]:
            for code, c in enumerate(tally.tolist()):
                if code and c:
                    count(rejected, REASONS[code - 1], c)
        return out[:m]


def decode_beacon(buf: bytes, origin: int | None, v: Validator, rejected: dict[str, int],
                  tick_lo: int, tick_hi: int) -> npt.NDArray[np.float64]:
    """One beacon message put on ``agents/<origin>/state``: rows (0 or 1, ``v``'s layout's width)."""
    if len(buf) != v.layout.record_size:
        count(rejected, "length")
        return np.empty((0, v.layout.width))
    if origin is None or not 0 <= origin < v.n_agents:
        count(rejected, "origin")
        return np.empty((0, v.layout.width))
    return v.records(buf, 0, 1, rejected, tick_lo, tick_hi, origin=np.array([origin], dtype=np.int64))


def warm_up() -> None:
    """Compile (or load from numba's cache) the decoders, on a tiny made-up window."""
    rows = np.zeros((2, ROW_WIDTH))
    rows[:, Col.SENDER] = [0, 1]
    rows[:, Col.TICK], rows[:, Col.T_SEND] = 1, 1e-3
    rows[:, ORIGIN] = rows[:, Col.SENDER]
    run = run_hash("warm-up")
    agg = encode_aggregate([encode_batch(rows, run, 0, 1, 1, 2)], run, 1, 1, 2)
    encode_entries(rows, run)
    rej: dict[str, int] = {}
    for semantic in (False, True):
        v = Validator(run, 2, 1e-3, semantic)
        v.aggregate(agg, rej, 1, np.ones(2, dtype=bool), np.zeros(2, dtype=np.int64), 1, 1, 2)
        v.records(encode_beacon(tuple(rows[0]), run), 0, 1, rej, 1, 2, origin=np.zeros(1, dtype=np.int64))
