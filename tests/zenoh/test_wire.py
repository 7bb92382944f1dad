"""The wire format: round trips, layout, and a decoder that never raises, for planar
runs and for runs in space (records with the altitude)."""

from __future__ import annotations

import hashlib
import struct

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cosim.model.beacon import SNR, Col
from cosim.net import auth, wire, wire_check, wire_layout
from tests.zenoh import wire_reference

RUN = wire.run_hash("test-run")
N = 10
DT = 1e-3


def _rows(k: int, tick: int = 5, dims: int = 2) -> np.ndarray:
    """Beacon rows as a run in ``dims`` dimensions sends them (in space: altitude, climb rate
    and true altitude after the SNR's column, NaN)."""
    rows = np.zeros((k, wire.layout(dims).width))
    rows[:, 0] = np.arange(k)
    rows[:, 1] = tick
    rows[:, 2] = tick
    rows[:, 3] = tick * DT
    rows[:, 4:10] = np.arange(6) * 1.5 - 3
    if wire.ORIGIN is not None:
        rows[:, wire.ORIGIN] = rows[:, 0]
    if dims == 3:
        rows[:, SNR] = np.nan
        rows[:, Col.Z], rows[:, Col.VZ], rows[:, Col.TZ] = 40.0 + np.arange(k), -0.5, 40.25 + np.arange(k)
    return rows


def test_a_planar_run_s_bytes_are_as_they_were() -> None:
    """Every planar encoder's bytes, pinned (their digest taken on the code before records
    in space existed)."""
    rows = _rows(3)
    rows[:, 4] = [np.pi, -1e-300, 1e8]
    b = (wire.encode_beacon(tuple(rows[0]), RUN) + wire.encode_batch(rows, RUN, 0, 5, 5, 6)
         + wire.encode_entries(rows, RUN) + wire.encode_aggregate([wire.encode_batch(rows, RUN, 1, 5, 5, 6)], RUN,
                                                                  5, 5, 6) + wire.encode_records(rows, RUN))
    assert len(b) == 1320
    assert hashlib.sha256(b).hexdigest() == "a62e7f91e34cced9f3aed854d8c90caeca2a4be44235496bd6057624b8a62e79"


def test_a_record_in_space_is_the_planar_one_and_the_altitude() -> None:
    flat, space = _rows(1), _rows(1, dims=3)
    b2, b3 = wire.encode_beacon(tuple(flat[0]), RUN), wire.encode_beacon(tuple(space[0]), RUN)
    assert len(b3) == wire.SPACE.record_size == 112 and wire.SPACE.entry_size == 120 and b3[3] == wire.KIND_BEACON_3D
    assert b3[4:88] == b2[4:88] and b3[:3] == b2[:3]  # kind aside, the planar record, then z, vz, tz
    assert struct.unpack_from("<3d", b3, 88) == (40.0, -0.5, 40.25)
    assert wire.encode_entries(space, RUN) == wire.encode_entry(tuple(space[0]), RUN, 0) == \
        wire.encode_records(space, RUN, np.zeros(1, dtype=np.int64))


def test_space_round_trips_are_exact() -> None:
    rows = _rows(4, dims=3)
    rows[:, Col.Z] = [np.pi, -1e-300, 1e8, 0.1]
    rej: dict[str, int] = {}
    v = wire_check.Validator(RUN, N, DT, dims=3)
    out = wire_check.decode_beacon(wire.encode_beacon(tuple(rows[0]), RUN), 0, v, rej, 5, 6)
    assert rej == {} and np.array_equal(out, rows[:1], equal_nan=True)
    buf = wire.encode_batch(rows, RUN, proc=0, window=5, start_tick=5, end_tick=6)
    assert len(buf) == 48 + 4 * 120
    assert wire.sent_batch(buf, 0, rej, RUN, wire.SPACE) is not None and rej == {}
    assert wire.sent_batch(buf, 0, rej, RUN) is None and rej == {"length": 1}  # not a planar batch
    rej = {}
    out = wire_check.Validator(RUN, N, DT, dims=3).records(buf, wire.HEADER_SIZE, 4, rej, 5, 6)
    assert rej == {} and np.array_equal(out, rows, equal_nan=True)
    theirs = _rows(2, dims=3)
    theirs[:, [Col.SENDER, Col.ORIGIN]] += 4
    agg = wire.encode_aggregate([buf, wire.encode_batch(theirs, RUN, 4, 5, 5, 6)], RUN, 5, 5, 6, lay=wire.SPACE)
    head = wire.aggregate_header(agg, rej, RUN)
    assert head is not None and wire.aggregate_parts(agg, head, rej, wire.SPACE) is not None and rej == {}
    is_proc = np.zeros(N, dtype=bool)
    is_proc[[0, 4]] = True
    proc_of = np.array([0] * 4 + [4] * (N - 4), dtype=np.int64)
    v = wire_check.Validator(RUN, N, DT, semantic=False, dims=3)
    assert np.array_equal(v.aggregate(agg, rej, 4, is_proc, proc_of, 5, 5, 6), rows, equal_nan=True) and rej == {}
    got = wire_check.Validator(RUN, N, DT, semantic=False, dims=3).aggregate(agg, rej, 0, is_proc, proc_of, 5, 5, 6)
    assert rej == {} and np.array_equal(got, theirs, equal_nan=True)


def test_layout_is_the_documented_one() -> None:
    assert wire.BEACON.size == 88
    assert wire.BATCH.size == wire.HEADER_SIZE == 48
    assert wire.BEACON_DTYPE.itemsize == 88
    assert wire.ENTRY_DTYPE.itemsize == wire.ENTRY_SIZE == 96
    offsets = [o for o, *_ in wire_layout.describe()]
    assert offsets == [0, 2, 3, 4, 12, 16, 20, 24, 32, 40, 48, 56, 64, 72, 80, 88]  # the tag last
    assert wire_layout.describe()[-1] == (88, 16, "u8[16]", "tag", "") and wire.BEACON_MESSAGE_SIZE == 104
    for kind, last in (("batch", "count"), ("aggregate", "length")):
        d = wire_layout.describe(kind)
        assert sum(size for _, size, *_ in d) == 48 and d[-1][3] == last
    b = wire.encode_beacon(tuple(_rows(1)[0]), RUN)
    assert b[:2] == b"CZ" and b[2] == 2 and b[3] == 1
    assert struct.unpack_from("<Q", b, 4)[0] == RUN


def test_run_hash_is_stable() -> None:
    assert wire.run_hash("abc") == wire.run_hash("abc") != wire.run_hash("abd")
    assert 0 <= wire.run_hash("abc") < 2**64


def test_batch_round_trip_is_exact() -> None:
    rows = _rows(4)
    rows[:, 4] = [np.pi, -1e-300, 1e8, 0.1]
    buf = wire.encode_batch(rows, RUN, proc=0, window=5, start_tick=5, end_tick=6)
    rej: dict[str, int] = {}
    h = wire.batch_header(buf, rej, RUN)
    assert h is not None and (h.proc, h.window, h.start_tick, h.end_tick, h.count) == (0, 5, 5, 6, 4)
    out = wire_check.Validator(RUN, N, DT).records(buf, wire.HEADER_SIZE, h.count, rej, 5, 6)
    assert rej == {}
    assert np.array_equal(out, rows)


def test_epochs_travel_in_the_sequence_number() -> None:
    rows = _rows(1)
    rows[0, 1] = 3 * 2.0**32 + 5
    buf = wire.encode_beacon(tuple(rows[0]), RUN)
    assert struct.unpack_from("<II", buf, 16) == (3, 5)
    rej: dict[str, int] = {}
    out = wire_check.decode_beacon(buf, 0, wire_check.Validator(RUN, N, DT), rej, 5, 6)
    assert rej == {} and out[0, 1] == rows[0, 1]


def test_aggregate_round_trip() -> None:
    parts = [wire.encode_batch(_rows(2), RUN, p, 5, 5, 6) for p in (0, 3)]
    agg = wire.encode_aggregate(parts, RUN, 5, 5, 6, wire.FLAG_LAST)
    rej: dict[str, int] = {}
    head = wire.aggregate_header(agg, rej, RUN)
    assert head is not None and head.parts == 2 and head.flags == wire.FLAG_LAST
    parts = wire.aggregate_parts(agg, head, rej)
    assert parts is not None and rej == {}
    procs, counts, off = parts
    assert procs.tolist() == [0, 3] and counts.tolist() == [2, 2] and off == 48 + 2 * 8
    out = wire_check.Validator(RUN, N, DT).records(agg, off, 4, rej, 5, 6)
    assert out.shape[0] == 2 and rej == {"seq": 2}  # the same two beacons twice: a replay


def test_each_check_has_its_reason() -> None:
    good = wire.encode_beacon(tuple(_rows(1)[0]), RUN)

    def reason(buf: bytes, key: int | None = 0, lo: int = 5, hi: int = 6) -> dict[str, int]:
        rej: dict[str, int] = {}
        out = wire_check.decode_beacon(buf, key, wire_check.Validator(RUN, N, DT), rej, lo, hi)
        assert out.shape[0] == 0
        return rej

    def patch(off: int, fmt: str, v: object) -> bytes:
        b = bytearray(good)
        struct.pack_into(fmt, b, off, v)
        return bytes(b)

    assert reason(good[:-1]) == {"length": 1}
    assert reason(patch(0, "<H", 0x1234)) == {"magic": 1}
    assert reason(patch(2, "<B", 9)) == {"version": 1}
    assert reason(patch(3, "<B", 2)) == {"kind": 1}
    assert reason(patch(4, "<Q", RUN ^ 1)) == {"run": 1}
    assert reason(good, key=3) == {"sender": 1}
    assert reason(good, key=None) == {"origin": 1}
    assert reason(good, key=N) == {"origin": 1}
    assert reason(patch(16, "<I", 2**20)) == {"seq": 1}
    assert reason(patch(72, "<d", float("inf"))) == {"nonfinite": 1}
    assert reason(patch(40, "<d", float("nan"))) == {"nonfinite": 1}
    assert reason(patch(40, "<d", 1e12)) == {"range": 1}
    assert reason(good, lo=6, hi=7) == {"tick": 1}
    assert reason(patch(32, "<d", 0.5)) == {"time": 1}
    assert reason(patch(20, "<I", 99)) == {"seq": 1}
    # a replay of an accepted beacon
    v = wire_check.Validator(RUN, N, DT)
    rej: dict[str, int] = {}
    assert wire_check.decode_beacon(good, 0, v, rej, 5, 6).shape[0] == 1
    assert wire_check.decode_beacon(good, 0, v, rej, 5, 6).shape[0] == 0
    assert rej == {"seq": 1}


def test_each_check_in_space_has_its_reason() -> None:
    """The altitude is checked as the position is; a record of the other layout, or a short
    one, is dropped as ``length``."""
    good = wire.encode_beacon(tuple(_rows(1, dims=3)[0]), RUN)

    def reason(buf: bytes, dims: int = 3, semantic: bool = True) -> dict[str, int]:
        rej: dict[str, int] = {}
        out = wire_check.decode_beacon(buf, 0, wire_check.Validator(RUN, N, DT, semantic, dims), rej, 5, 6)
        assert out.shape[0] == 0
        return rej

    def patch(off: int, fmt: str, v: object) -> bytes:
        b = bytearray(good)
        struct.pack_into(fmt, b, off, v)
        return bytes(b)

    assert reason(good[:-8]) == reason(good + bytes(8)) == {"length": 1}
    assert reason(good, dims=2) == {"length": 1}  # a record in space is no planar record
    assert reason(wire.encode_beacon(tuple(_rows(1)[0]), RUN)) == {"length": 1}
    assert reason(patch(3, "<B", wire.KIND_BEACON)) == {"kind": 1}
    assert reason(patch(104, "<d", float("inf"))) == reason(patch(104, "<d", -1e12)) == {"nonfinite": 1}  # tz
    assert reason(patch(104, "<d", float("nan")), semantic=False) == {"nonfinite": 1}
    assert reason(patch(88, "<d", float("nan"))) == {"nonfinite": 1}  # z
    assert reason(patch(96, "<d", 1e12)) == {"range": 1}  # vz
    rej: dict[str, int] = {}
    v = wire_check.Validator(RUN, N, DT, semantic=False, dims=3)  # z, vz are left to the medium then
    assert wire_check.decode_beacon(patch(88, "<d", float("nan")), 0, v, rej, 5, 6).shape[0] == 1 and rej == {}
    rej = {}
    batch = wire.encode_batch(_rows(3, dims=3), RUN, 0, 5, 5, 6)
    out = wire_check.Validator(RUN, N, DT, dims=3).records(batch[:-1], 48, 3, rej, 5, 6)  # one byte short
    assert out.shape == (0, wire.SPACE.width) and rej == {"length": 3}


def test_batch_origin_must_belong_to_its_process() -> None:
    buf = wire.encode_batch(_rows(3), RUN, 0, 5, 5, 6)
    proc_of = np.array([0, 0, 1] + [1] * (N - 3), dtype=np.int64)
    rej: dict[str, int] = {}
    out = wire_check.Validator(RUN, N, DT).records(buf, 48, 3, rej, 5, 6,
                                             owner=np.zeros(3, dtype=np.int64), proc_of=proc_of)
    assert out.shape[0] == 2 and rej == {"origin": 1}


def test_without_semantic_checks_only_integrity_is_checked() -> None:
    """A spoofed sender or an offset clock is left to the receiver's medium (as in process)."""
    rows = _rows(2)
    rows[0, 0] = 7  # claims to be agent 7
    rows[1, 3] += 0.004  # clock offset
    origin = np.array([0, 1])
    buf = wire.encode_batch(rows, RUN, 0, 5, 5, 6, origin=origin)
    for semantic, want in ((True, {"sender": 1, "time": 1}), (False, {})):
        rej: dict[str, int] = {}
        out = wire_check.Validator(RUN, N, DT, semantic=semantic).records(buf, 48, 2, rej, 5, 6)
        assert rej == want and out.shape[0] == 2 - sum(want.values())


def _decode_everything(buf: bytes, dims: int = 2) -> tuple[int, dict[str, int]]:
    """Run every decoder of a run in ``dims`` dimensions on ``buf``; returns (accepted
    records, rejections)."""
    rej: dict[str, int] = {}
    lay = wire.layout(dims)
    v = wire_check.Validator(RUN, N, DT, dims=dims)
    got = wire_check.decode_beacon(buf, 0, v, rej, 0, 10).shape[0]
    h = wire.batch_header(buf, rej, RUN, lay=lay)
    if h is not None:
        got += v.records(buf, 48, h.count, rej, h.start_tick, h.end_tick).shape[0]
    a = wire.aggregate_header(buf, rej, RUN)
    if a is not None:
        parts = wire.aggregate_parts(buf, a, rej, lay)
        if parts is not None:
            got += v.records(buf, parts[2], int(parts[1].sum()), rej, a.start_tick, a.end_tick).shape[0]
    ra: dict[str, int] = {}
    is_proc = np.zeros(N, dtype=bool)
    is_proc[[0, 1, 3]] = True
    got += wire_check.Validator(RUN, N, DT, dims=dims).aggregate(buf, ra, 3, is_proc, np.zeros(N, dtype=np.int64),
                                                           5, 5, 6).shape[0]
    assert all(r in wire.REASONS for r in ra) and all(k > 0 for k in ra.values()), ra
    assert all(r in wire.REASONS for r in rej), rej
    assert all(k > 0 for k in rej.values())
    return got, rej


@settings(max_examples=400, suppress_health_check=[HealthCheck.too_slow], deadline=None)
@given(st.binary(max_size=600), st.sampled_from([2, 3]))
def test_random_bytes_never_raise(buf: bytes, dims: int) -> None:
    got, rej = _decode_everything(buf, dims)
    assert got == 0 and sum(rej.values()) >= 1  # random bytes are never a valid message


_VALID = [
    (wire.encode_beacon(tuple(_rows(1, dims=d)[0]), RUN), d) for d in (2, 3)] + [
    (wire.encode_batch(_rows(3, dims=d), RUN, 0, 5, 5, 6), d) for d in (2, 3)] + [
    (wire.encode_aggregate([wire.encode_batch(_rows(2, dims=d), RUN, 1, 5, 5, 6)], RUN, 5, 5, 6,
                           lay=wire.layout(d)), d) for d in (2, 3)]


def test_the_valid_messages_are_valid() -> None:
    """Each base message of the mutation tests decodes whole in its own layout."""
    for base, dims in _VALID:
        got, rej = _decode_everything(base, dims)
        assert got >= 1, (dims, rej)


@settings(max_examples=600, suppress_health_check=[HealthCheck.too_slow], deadline=None)
@given(st.sampled_from(_VALID), st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), max_size=6),
       st.integers(-20, 20), st.booleans())
def test_mutated_packets_never_raise_and_each_rejection_has_a_reason(
        base: tuple[bytes, int], flips: list[tuple[int, int]], cut: int, other: bool) -> None:
    """Also read in the other layout (a planar message by a run in space, and back)."""
    b = bytearray(base[0])
    for pos, val in flips:
        b[pos % len(b)] = val
    if cut < 0:
        b = b[:cut]
    else:
        b += bytes(cut)
    _decode_everything(bytes(b), 5 - base[1] if other else base[1])


@settings(max_examples=400, suppress_health_check=[HealthCheck.too_slow], deadline=None)
@given(st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), max_size=8),
       st.booleans(), st.booleans(), st.integers(0, 2), st.sampled_from([2, 3]))
def test_compiled_checks_equal_the_numpy_reference(flips: list[tuple[int, int]], entries: bool,
                                                    semantic: bool, replay: int, dims: int) -> None:
    rows = _rows(6, dims=dims)
    rows[:, 0] = [0, 1, 2, 2, 3, 9]
    rows[:, 1] = [5, 5, 4, 5, 5, 5]
    rows[[2], 2] = 4
    rows[[2], 3] = 0.004
    body = wire.encode_records(rows, RUN, rows[:, 0].astype(np.int64) if entries else None)
    b = bytearray(body)
    for pos, val in flips:
        b[pos % len(b)] = val
    buf = bytes(b)
    lay = wire.layout(dims)
    size = lay.entry_size if entries else lay.record_size
    n = len(buf) // size
    origin = None if entries else np.array([0, 1, 2, 2, 3, 9][:n], dtype=np.int64)
    proc_of = np.array([0, 0, 0, 1, 1, 1, 1, 1, 1, 1], dtype=np.int64)
    owner = np.array([0, 0, 0, 0, 1, 1][:n], dtype=np.int64) if entries else None
    va, vb = wire_check.Validator(RUN, N, DT, semantic, dims), wire_check.Validator(RUN, N, DT, semantic, dims)
    for _ in range(1 + replay):  # again: replays meet the sequence-number state
        ra: dict[str, int] = {}
        rb: dict[str, int] = {}
        a = va.records(buf, 0, n, ra, 4, 6, origin=origin, owner=owner, proc_of=proc_of if entries else None)
        b_ = wire_reference.records(vb, buf, 0, n, rb, 4, 6, origin=origin, owner=owner,
                                    proc_of=proc_of if entries else None)
        assert ra == rb
        assert np.array_equal(a, b_, equal_nan=True)
        assert np.array_equal(va.last_seq, vb.last_seq)


@settings(max_examples=300, suppress_health_check=[HealthCheck.too_slow], deadline=None)
@given(st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), max_size=4), st.integers(0, 3),
       st.sampled_from([2, 3]))
def test_the_one_pass_aggregate_decoder_equals_the_step_by_step_one(flips: list[tuple[int, int]], me: int,
                                                                    dims: int) -> None:
    lay = wire.layout(dims)
    rows = _rows(4, dims=dims)
    rows[:, 0] = [0, 1, 5, 6]
    if wire.ORIGIN is not None:
        rows[:, wire.ORIGIN] = rows[:, 0]
    parts = [wire.encode_batch(rows[:2], RUN, 0, 5, 5, 6), wire.encode_batch(rows[2:], RUN, 5, 5, 5, 6)]
    b = bytearray(wire.encode_aggregate(parts, RUN, 5, 5, 6, lay=lay))
    for pos, val in flips:
        b[pos % len(b)] = val
    buf = bytes(b)
    proc_of = np.array([0, 0, 0, 0, 0, 5, 5, 5, 5, 5], dtype=np.int64)
    is_proc = np.zeros(N, dtype=bool)
    is_proc[[0, 5]] = True
    mine = [0, 5, 7, 9][me]
    ra: dict[str, int] = {}
    a = wire_check.Validator(RUN, N, DT, semantic=False, dims=dims).aggregate(buf, ra, mine, is_proc, proc_of, 5, 5, 6)
    # step by step
    rb: dict[str, int] = {}
    want = np.empty((0, lay.width))
    head = wire.aggregate_header(buf, rb, RUN)
    if head is not None and (head.window, head.start_tick, head.end_tick) != (5, 5, 6):
        wire.count(rb, "window")
        head = None
    got = wire.aggregate_parts(buf, head, rb, lay) if head is not None else None
    if got is not None:
        procs, counts, off = got
        v = wire_check.Validator(RUN, N, DT, semantic=False, dims=dims)
        chunks, owners = [], []
        for p_, c in zip(procs.tolist(), counts.tolist(), strict=True):
            if p_ == mine:
                pass
            elif not (0 <= p_ < N and is_proc[p_]):
                wire.count(rb, "proc", c or 1)
            else:
                chunks.append(buf[off:off + c * lay.entry_size])
                owners += [p_] * c
            off += c * lay.entry_size
        if owners:
            want = v.records(b"".join(chunks), 0, len(owners), rb, 5, 6,
                             owner=np.array(owners, dtype=np.int64), proc_of=proc_of)
    assert ra == rb
    assert np.array_equal(a, want, equal_nan=True)


_CH = auth.RunAuth(bytes(range(32)), "test-run").channel("sync", "cosim/test-run/sync", "session")


@settings(max_examples=400, suppress_health_check=[HealthCheck.too_slow], deadline=None)
@given(st.sampled_from(_VALID), st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), max_size=6),
       st.binary(max_size=200))
def test_the_tag_is_checked_before_the_decoders_read_anything(base_dims: tuple[bytes, int],
                                                                flips: list[tuple[int, int]], raw: bytes) -> None:
    """As on the wire: message and tag. Random bytes and any change to a real message
    (body or tag) fail the tag and reach no decoder; a random or changed body under a
    valid tag (what only the secret's holder can make) meets total decoders."""
    base, dims = base_dims
    sealed = bytearray(_CH.seal(base))
    for pos, val in flips:
        sealed[pos % len(sealed)] = val
    opened = _CH.open(bytes(sealed))
    assert (opened is not None) == (bytes(sealed) == _CH.seal(base))  # any change: the tag fails
    assert _CH.open(raw) is None
    for body in (opened, raw, bytes(sealed[:-auth.TAG_SIZE])):
        if body is not None:
            inner = _CH.open(_CH.seal(body))
            assert inner == body
            _decode_everything(inner, dims)
