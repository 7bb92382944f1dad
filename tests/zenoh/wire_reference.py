"""The wire decoders in NumPy, step by step: the reference the compiled ones
(:meth:`cosim.net.wire_check.Validator.records`, :mod:`cosim.net._wire_kernel`) are tested
against. Slow and clear; nothing in a run uses them,
so they live with the tests (tests/zenoh/test_wire.py)."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.model.beacon import EPOCH, NF, SNR, Col
from cosim.net.wire import (
    _FLOATS,
    _FLOATS_3D,
    MAGIC,
    MAX_ABS,
    MAX_LIFE,
    ORIGIN,
    VERSION,
    count,
    short,
)
from cosim.net.wire_check import Validator


def records(v: Validator, buf: bytes, offset: int, n: int, rejected: dict[str, int], tick_lo: int,
            tick_hi: int, *, origin: npt.NDArray[np.int64] | None = None,
            owner: npt.NDArray[np.int64] | None = None,
            proc_of: npt.NDArray[np.int64] | None = None) -> npt.NDArray[np.float64]:
    """:meth:`Validator.records` in NumPy, with ``v``'s run and sequence-number state: the
    reference the compiled one is tested against.

    Either records (88 bytes, 112 in space) whose origins are ``origin`` (per record, from
    the key expressions), or batch entries (96 or 120 bytes, ``origin`` None) that carry
    theirs; then ``owner`` (per record, the process it came from) and
    ``proc_of`` (per agent, its process) must agree. A valid record's tick lies
    in ``[tick_lo, tick_hi)``."""
    entries = origin is None
    lay = v.layout
    size = lay.entry_size if entries else lay.record_size
    if short(buf, offset, n, size, rejected):
        return np.empty((0, lay.width))
    rec = np.frombuffer(buf, dtype=lay.dtype(entries), count=n, offset=offset)
    org = rec["origin"].astype(np.int64) if entries else np.asarray(origin, dtype=np.int64)
    f = np.stack([rec[k] for k in _FLOATS], axis=1)
    fz = np.stack([rec[k] for k in _FLOATS_3D], axis=1) if lay.dims == 3 else np.zeros((n, 3))
    keep = np.flatnonzero(~_failures(v, rec, org, f, fz, rejected, tick_lo, tick_hi, owner, proc_of))
    if keep.size == 0:
        return np.empty((0, lay.width))
    rows = np.empty((keep.size, lay.width))
    rows[:, 0] = rec["sender"][keep]
    rows[:, 1] = rec["life"][keep].astype(np.float64) * EPOCH + rec["seq"][keep].astype(np.int64)
    rows[:, 2] = rec["tick"][keep].astype(np.float64)
    rows[:, 3:NF] = f[keep]
    if lay.dims == 3:
        rows[:, SNR] = np.nan
        rows[:, Col.Z:Col.TZ + 1] = fz[keep]
    org = org[keep]
    rows[:, ORIGIN] = org
    order = np.lexsort((rows[:, 1], org, rows[:, 2]))  # tick, origin, seq
    return _monotone(v, rows[order], org[order], rejected)


def _failures(v: Validator, rec: Any, org: npt.NDArray[np.int64], f: npt.NDArray[np.float64],
              fz: npt.NDArray[np.float64], rejected: dict[str, int], tick_lo: int, tick_hi: int, owner: npt.NDArray[np.int64] | None,
              proc_of: npt.NDArray[np.int64] | None) -> npt.NDArray[np.bool_]:
    """Per record, whether it fails a check; each failure counted under the first
    check it fails, in the compiled decoder's order."""
    bad = np.zeros(rec.shape[0], dtype=bool)

    def check(ok: Any, reason: str) -> None:
        new = ~ok & ~bad
        k = int(new.sum())
        if k:
            count(rejected, reason, k)
            bad[new] = True

    check(rec["magic"] == MAGIC, "magic")
    check(rec["version"] == VERSION, "version")
    check(rec["kind"] == v.layout.kind, "kind")
    check(rec["run"] == np.uint64(v.run), "run")
    in_range = (org >= 0) & (org < v.n_agents)
    ok_org = in_range.copy()
    if owner is not None and proc_of is not None:
        ok_org[in_range] = proc_of[org[in_range]] == owner[in_range]
    check(ok_org, "origin")
    tick = rec["tick"]
    check((tick >= np.uint64(max(tick_lo, 0))) & (tick < np.uint64(max(tick_hi, 0))), "tick")
    with np.errstate(invalid="ignore"):
        true = np.concatenate([f[:, 5:7], fz[:, 2:3]], axis=1)  # tx, ty (and tz)
        check(np.isfinite(true).all(axis=1) & (np.abs(true) <= MAX_ABS).all(axis=1), "nonfinite")
    tk = tick.astype(np.float64)
    check((rec["seq"].astype(np.int64) <= tick.astype(np.int64)) & (rec["life"] < MAX_LIFE), "seq")
    if v.semantic:
        check(rec["sender"].astype(np.int64) == org, "sender")
        said = np.concatenate([f[:, :5], fz[:, :2]], axis=1)  # t, x, y, vx, vy (and z, vz)
        check(np.isfinite(said).all(axis=1), "nonfinite")
        with np.errstate(invalid="ignore"):
            check((np.abs(said[:, 1:]) <= MAX_ABS).all(axis=1), "range")
            check(np.abs(f[:, 0] - tk * v.dt) <= 1e-9 * np.maximum(1.0, tk * v.dt), "time")
    return bad


def _monotone(v: Validator, rows: npt.NDArray[np.float64], org: npt.NDArray[np.int64],
              rejected: dict[str, int]) -> npt.NDArray[np.float64]:
    """Keep, per origin and in tick order, only sequence numbers above every one
    accepted before (a replay, a duplicate or a step back is rejected)."""
    q = rows[:, 1].astype(np.int64)
    order = np.lexsort((q, rows[:, 2], org))  # origin, tick, seq
    so, qo = org[order], q[order]
    same = np.zeros(so.size, dtype=bool)
    same[1:] = so[1:] == so[:-1]
    prev = np.full(so.size, -1, dtype=np.int64)
    if same.any():  # several records of one origin: each must beat all before it
        starts = np.flatnonzero(~same).tolist()
        run_max = qo.copy()
        for a, b in itertools.pairwise([*starts, so.size]):
            run_max[a:b] = np.maximum.accumulate(qo[a:b])
        prev[1:] = np.where(same[1:], run_max[:-1], -1)
    prev = np.maximum(prev, v.last_seq[so])
    ok = np.empty(so.size, dtype=bool)
    ok[order] = qo > prev
    k_bad = int((~ok).sum())
    if k_bad:
        count(rejected, "seq", k_bad)
        rows, org, q = rows[ok], org[ok], q[ok]
    if rows.shape[0]:
        np.maximum.at(v.last_seq, org, q)
    return rows


