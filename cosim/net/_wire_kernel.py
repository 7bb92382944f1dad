"""Compiled checks of :class:`cosim.net.wire_check.Validator` (same results as its NumPy reference).

Codes: 0 accepted, else 1 + the index of the reason in :data:`cosim.net.wire.REASONS`.

A record is planar (22 u32 words: ``ip[P_WORDS]``) or, in a run in space, 28 words: the
planar record and ``z, vz, tz`` (f64) after it, written into the row's columns
``Col.Z, VZ, TZ`` (its SNR's NaN). A batch entry is the record and 2 words more (origin, spare).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from cosim.jit import jit
from cosim.model.beacon import Col
from radios.kernels import EPOCH

# 1 + index in cosim.net.wire.REASONS
C_MAGIC, C_VERSION, C_KIND, C_RUN = 2, 3, 4, 5
C_ORIGIN, C_SENDER, C_NONFINITE, C_RANGE, C_TICK, C_TIME, C_SEQ = 8, 9, 10, 11, 12, 13, 14


@jit
def _one(magic: Any, version: Any, kind: Any, run: Any, sender: Any, life: Any, seq: Any,
         tick: Any, t: Any, x: Any, y: Any, vx: Any, vy: Any, tx: Any, ty: Any, z: Any, vz: Any, tz: Any,
         org: Any, owner: Any, proc_of: np.ndarray, use_owner: Any, n_agents: Any, want_run: Any,
         lo: Any, hi: Any, dt: Any, semantic: Any, max_abs: Any, max_life: Any,
         want_magic: Any, want_version: Any, want_kind: Any) -> int:
    """The reason code of one record (``z, vz, tz``: 0 for a planar one)."""
    if magic != want_magic:
        return C_MAGIC
    if version != want_version:
        return C_VERSION
    if kind != want_kind:
        return C_KIND
    if run != want_run:
        return C_RUN
    if org < 0 or org >= n_agents or (use_owner and proc_of[org] != owner):
        return C_ORIGIN
    if tick < lo or tick >= hi:
        return C_TICK
    if not (math.isfinite(tx) and math.isfinite(ty) and abs(tx) <= max_abs and abs(ty) <= max_abs
            and math.isfinite(tz) and abs(tz) <= max_abs):
        return C_NONFINITE
    if seq > np.int64(tick) or life >= max_life:
        return C_SEQ
    if semantic:
        if sender != org:
            return C_SENDER
        if not (math.isfinite(t) and math.isfinite(x) and math.isfinite(y) and math.isfinite(vx)
                and math.isfinite(vy) and math.isfinite(z) and math.isfinite(vz)):
            return C_NONFINITE
        if not (abs(x) <= max_abs and abs(y) <= max_abs and abs(vx) <= max_abs and abs(vy) <= max_abs
                and abs(z) <= max_abs and abs(vz) <= max_abs):
            return C_RANGE
        tk = float(tick)
        if not abs(t - tk * dt) <= 1e-9 * max(1.0, tk * dt):
            return C_TIME
    return 0


#: layout of the integer parameters of :func:`check`
P_N, P_RUN, P_LO, P_HI, P_MAXLIFE, P_MAGIC, P_VERSION, P_KIND, P_NF, P_OCOL, P_SEMANTIC, P_OWNER, P_WORDS = range(13)
PN = 13
SPACE_WORDS = 28  #: u32 words of a record in space (22 of a planar one)


@jit
def check(w: np.ndarray, f: np.ndarray, base: int, words: int, n: int, origin: np.ndarray,
          owner: np.ndarray, proc_of: np.ndarray, ip: np.ndarray, dt: float, max_abs: float,
          rows: np.ndarray, orgs: np.ndarray, codes: np.ndarray) -> int:
    """``n`` records of ``words`` u32 words each from word ``base`` of the u32 view ``w``
    and the f64 view ``f`` of the same bytes: accepted rows in input order; returns
    how many. Without ``origin`` (empty) the origin is in the record (batch entries)."""
    from_entry = origin.shape[0] == 0
    use_owner = ip[P_OWNER] != 0
    semantic = ip[P_SEMANTIC] != 0
    want_run = np.uint64(ip[P_RUN])
    lo = np.uint64(ip[P_LO])
    hi = np.uint64(ip[P_HI])
    k = 0
    for i in range(n):
        o = base + i * words
        org = np.int64(w[o + ip[P_WORDS]]) if from_entry else origin[i]
        c = _record(w, f, o, org, owner[i] if use_owner else 0, proc_of, use_owner, ip, want_run, lo, hi,
                    dt, semantic, max_abs, rows, k)
        codes[i] = c
        if c == 0:
            orgs[k] = org
            k += 1
    return k


@jit
def _fill(rows: np.ndarray, k: Any, sender: Any, life: Any, seq: Any, tick: Any, t: Any, x: Any,
          y: Any, vx: Any, vy: Any, tx: Any, ty: Any, org: Any, nf: Any, origin_col: Any, space: Any,
          z: Any, vz: Any, tz: Any) -> None:
    rows[k, Col.SENDER] = float(sender)
    rows[k, Col.SEQ] = float(life) * EPOCH + float(seq)
    rows[k, Col.TICK] = float(tick)
    rows[k, Col.T_SEND] = t
    rows[k, Col.X] = x
    rows[k, Col.Y] = y
    rows[k, Col.VX] = vx
    rows[k, Col.VY] = vy
    rows[k, Col.TX] = tx
    rows[k, Col.TY] = ty
    if origin_col >= 0:
        rows[k, origin_col] = float(org)
    if space:
        rows[k, Col.SNR] = np.nan
        rows[k, Col.Z] = z
        rows[k, Col.VZ] = vz
        rows[k, Col.TZ] = tz


@jit
def _record(w: np.ndarray, f: np.ndarray, o: Any, org: Any, owner: Any, proc_of: np.ndarray, use_owner: Any,
            ip: np.ndarray, want_run: Any, lo: Any, hi: Any, dt: Any, semantic: Any, max_abs: Any,
            rows: np.ndarray, k: Any) -> int:
    """The record at u32 word ``o`` of ``w`` (its floats in the f64 view ``f``), from
    origin ``org``: its reason code (:func:`_one`), and when accepted (0) its row
    written into ``rows[k]``."""
    g = o // 2
    w0 = w[o]
    run = np.uint64(w[o + 1]) | (np.uint64(w[o + 2]) << np.uint64(32))
    sender = np.int64(w[o + 3])
    life = np.int64(w[o + 4])
    seq = np.int64(w[o + 5])
    tick = np.uint64(w[o + 6]) | (np.uint64(w[o + 7]) << np.uint64(32))
    space = ip[P_WORDS] == SPACE_WORDS
    z = f[g + 11] if space else 0.0
    vz = f[g + 12] if space else 0.0
    tz = f[g + 13] if space else 0.0
    c = _one(w0 & 0xFFFF, (w0 >> 16) & 0xFF, (w0 >> 24) & 0xFF, run, sender, life, seq, tick,
             f[g + 4], f[g + 5], f[g + 6], f[g + 7], f[g + 8], f[g + 9], f[g + 10], z, vz, tz, org,
             owner, proc_of, use_owner, ip[P_N], want_run, lo, hi, dt, semantic,
             max_abs, ip[P_MAXLIFE], ip[P_MAGIC], ip[P_VERSION], ip[P_KIND])
    if c == 0:
        _fill(rows, k, sender, life, seq, tick, f[g + 4], f[g + 5], f[g + 6], f[g + 7], f[g + 8],
              f[g + 9], f[g + 10], org, ip[P_NF], ip[P_OCOL], space, z, vz, tz)
    return c


@jit
def monotone(seq: np.ndarray, orgs: np.ndarray, last_seq: np.ndarray, ok: np.ndarray) -> int:
    """In (tick, origin, seq) order: accept a record only if its sequence number beats
    every one accepted before from its origin (``last_seq`` is updated); returns rejections."""
    bad = 0
    for i in range(seq.shape[0]):
        o = orgs[i]
        if seq[i] > last_seq[o]:
            last_seq[o] = seq[i]
            ok[i] = True
        else:
            ok[i] = False
            bad += 1
    return bad


#: reasons of the aggregate-level checks (1 + index in cosim.net.wire.REASONS)
C_LENGTH, C_PROC, C_WINDOW = 1, 6, 7


@jit
def aggregate(w: np.ndarray, f: np.ndarray, nbytes: int, ip: np.ndarray, me: int, is_proc: np.ndarray,
              proc_of: np.ndarray, window: int, start: int, end: int, dt: float, max_abs: float,
              rows: np.ndarray, orgs: np.ndarray, tally: np.ndarray) -> int:
    """A whole aggregate (u32 and f64 views ``w``, ``f`` of its ``nbytes`` bytes): the
    accepted entries of every part but this process's (``me``), in input order;
    every rejection is added to ``tally`` by code. Returns how many were accepted."""
    if nbytes < 48:
        tally[C_LENGTH] += 1
        return 0
    w0 = w[0]
    if (w0 & 0xFFFF) != ip[P_MAGIC]:
        tally[C_MAGIC] += 1
        return 0
    if ((w0 >> 16) & 0xFF) != ip[P_VERSION]:
        tally[C_VERSION] += 1
        return 0
    if ((w0 >> 24) & 0xFF) != 3:
        tally[C_KIND] += 1
        return 0
    if (np.uint64(w[1]) | (np.uint64(w[2]) << np.uint64(32))) != np.uint64(ip[P_RUN]):
        tally[C_RUN] += 1
        return 0
    parts = np.int64(w[3])
    win = np.int64(w[5]) | (np.int64(w[6]) << 32)
    s0 = np.int64(w[7]) | (np.int64(w[8]) << 32)
    e0 = np.int64(w[9]) | (np.int64(w[10]) << 32)
    length = np.int64(w[11])
    if 48 + length != nbytes:
        tally[C_LENGTH] += 1
        return 0
    if win != window or s0 != start or e0 != end:
        tally[C_WINDOW] += 1
        return 0
    if 48 + 8 * parts > nbytes:
        tally[C_LENGTH] += 1
        return 0
    rec = np.int64(ip[P_WORDS])  # u32 words of a record; an entry has 2 more
    ew = rec + 2
    total = np.int64(0)
    for p in range(parts):
        total += np.int64(w[12 + 2 * p + 1])
    if 48 + 8 * parts + 4 * ew * total != nbytes:
        tally[C_LENGTH] += 1
        return 0
    semantic = ip[P_SEMANTIC] != 0
    want_run = np.uint64(ip[P_RUN])
    lo = np.uint64(ip[P_LO])
    hi = np.uint64(ip[P_HI])
    k = 0
    base = (48 + 8 * parts) // 4
    for p in range(parts):
        proc = np.int64(w[12 + 2 * p])
        cnt = np.int64(w[12 + 2 * p + 1])
        if proc == me:
            base += ew * cnt
            continue
        if proc < 0 or proc >= is_proc.shape[0] or not is_proc[proc]:
            tally[C_PROC] += cnt if cnt > 0 else 1
            base += ew * cnt
            continue
        for _ in range(cnt):
            org = np.int64(w[base + rec])
            c = _record(w, f, base, org, proc, proc_of, True, ip, want_run, lo, hi, dt, semantic, max_abs,
                        rows, k)
            if c == 0:
                orgs[k] = org
                k += 1
            else:
                tally[c] += 1
            base += ew
    return k


@jit
def sort_and_keep(rows: np.ndarray, orgs: np.ndarray, k: int, last_seq: np.ndarray, out: np.ndarray) -> int:
    """The first ``k`` rows in (tick, origin, seq) order (as ``np.lexsort``, stable), those
    that beat every sequence number accepted before from their origin (``last_seq``
    is updated), into ``out``; returns how many."""
    seq = np.empty(k, dtype=np.int64)
    for i in range(k):
        seq[i] = np.int64(rows[i, Col.SEQ])
    order = np.argsort(seq, kind="mergesort")
    o2 = np.argsort(orgs[:k][order], kind="mergesort")
    order = order[o2]
    tick = np.empty(k, dtype=np.float64)
    for i in range(k):
        tick[i] = rows[order[i], Col.TICK]
    o3 = np.argsort(tick, kind="mergesort")
    order = order[o3]
    m = 0
    for j in range(k):
        i = order[j]
        o = orgs[i]
        if seq[i] > last_seq[o]:
            last_seq[o] = seq[i]
            for c in range(rows.shape[1]):
                out[m, c] = rows[i, c]
            m += 1
    return m


@jit
def decode_aggregate(w: np.ndarray, f: np.ndarray, nbytes: int, ip: np.ndarray, me: int, is_proc: np.ndarray,
                     proc_of: np.ndarray, window: int, start: int, end: int, dt: float, max_abs: float,
                     rows: np.ndarray, orgs: np.ndarray, tally: np.ndarray, last_seq: np.ndarray,
                     out: np.ndarray) -> int:
    """:func:`aggregate`, then :func:`sort_and_keep` into ``out`` (the rejected sequence
    numbers added to ``tally``), in one call, ``tally`` zeroed first and its slot 0 the sum of
    the others at the end (every rejection). Returns how many rows are in ``out``."""
    tally[:] = 0
    k = aggregate(w, f, nbytes, ip, me, is_proc, proc_of, window, start, end, dt, max_abs, rows, orgs, tally)
    m = 0
    if k:
        m = sort_and_keep(rows, orgs, k, last_seq, out)
        tally[C_SEQ] += k - m
    tally[0] = tally[1:].sum()
    return m


@jit
def encode_entries(rows: np.ndarray, w0: int, run_lo: int, run_hi: int, origin_col: int, w: np.ndarray,
                   f: np.ndarray) -> None:
    """Beacon rows as batch entries (96 bytes each; rows in space, wider than ``Col.Z``,
    120) into the u32 and f64 views ``w``, ``f`` of one buffer: ``w0`` the first word
    (magic, version, kind), the run hash in two
    halves, the origin from column ``origin_col`` (< 0: the sender). The bytes of
    ``cosim.net.wire.encode_entry`` for every row it accepts."""
    space = rows.shape[1] > Col.Z
    rec = SPACE_WORDS if space else 22
    for i in range(rows.shape[0]):
        o = (rec + 2) * i
        g = o // 2
        q = np.int64(rows[i, Col.SEQ])
        w[o] = w0
        w[o + 1] = run_lo
        w[o + 2] = run_hi
        w[o + 3] = np.uint32(np.int64(rows[i, Col.SENDER]))
        w[o + 4] = np.uint32(q >> 32)
        w[o + 5] = np.uint32(q & 0xFFFFFFFF)
        t = np.int64(rows[i, Col.TICK])
        w[o + 6] = np.uint32(t & 0xFFFFFFFF)
        w[o + 7] = np.uint32(t >> 32)
        for c in range(7):
            f[g + 4 + c] = rows[i, Col.T_SEND + c]
        if space:
            for c in range(3):
                f[g + 11 + c] = rows[i, Col.Z + c]
        w[o + rec] = np.uint32(np.int64(rows[i, origin_col if origin_col >= 0 else Col.SENDER]))
        w[o + rec + 1] = 0
