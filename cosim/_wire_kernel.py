"""Compiled checks of :class:`cosim.wire.Validator` (same results as its NumPy reference).

Codes: 0 accepted, else 1 + the index of the reason in :data:`cosim.wire.REASONS`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from radios._kernels import jit

# 1 + index in cosim.wire.REASONS
C_MAGIC, C_VERSION, C_KIND, C_RUN = 2, 3, 4, 5
C_ORIGIN, C_SENDER, C_NONFINITE, C_RANGE, C_TICK, C_TIME, C_SEQ = 8, 9, 10, 11, 12, 13, 14


@jit
def _one(magic: Any, version: Any, kind: Any, run: Any, sender: Any, epoch: Any, seq: Any,
         tick: Any, t: Any, x: Any, y: Any, vx: Any, vy: Any, tx: Any, ty: Any,
         org: Any, owner: Any, proc_of: np.ndarray, use_owner: Any, n_agents: Any, want_run: Any,
         lo: Any, hi: Any, dt: Any, semantic: Any, max_abs: Any, max_epoch: Any,
         want_magic: Any, want_version: Any, want_kind: Any) -> int:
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
    if not (math.isfinite(tx) and math.isfinite(ty) and abs(tx) <= max_abs and abs(ty) <= max_abs):
        return C_NONFINITE
    if seq > np.int64(tick) or epoch >= max_epoch:
        return C_SEQ
    if semantic:
        if sender != org:
            return C_SENDER
        if not (math.isfinite(t) and math.isfinite(x) and math.isfinite(y) and math.isfinite(vx)
                and math.isfinite(vy)):
            return C_NONFINITE
        if not (abs(x) <= max_abs and abs(y) <= max_abs and abs(vx) <= max_abs and abs(vy) <= max_abs):
            return C_RANGE
        tk = float(tick)
        if not abs(t - tk * dt) <= 1e-9 * max(1.0, tk * dt):
            return C_TIME
    return 0


@jit
def check_entries(rec: np.ndarray, owner: np.ndarray, proc_of: np.ndarray, use_owner: bool, n_agents: int,
                  want_run: np.uint64, lo: np.uint64, hi: np.uint64, dt: float, semantic: bool,
                  max_abs: float, max_epoch: int, want: np.ndarray, nf: int, origin_col: int,
                  rows: np.ndarray, orgs: np.ndarray, codes: np.ndarray) -> int:
    """Batch entries (origin inside): accepted rows in input order; returns how many."""
    k = 0
    for i in range(rec.shape[0]):
        r = rec[i]
        org = np.int64(r["origin"])
        c = _one(r["magic"], r["version"], r["kind"], r["run"], np.int64(r["sender"]), np.int64(r["epoch"]),
                 np.int64(r["seq"]), r["tick"], r["t_send"], r["x"], r["y"], r["vx"], r["vy"], r["tx"], r["ty"],
                 org, owner[i] if use_owner else 0, proc_of, use_owner, n_agents, want_run, lo, hi, dt,
                 semantic, max_abs, max_epoch, want[0], want[1], want[2])
        codes[i] = c
        if c == 0:
            _fill(rows, k, r["sender"], r["epoch"], r["seq"], r["tick"], r["t_send"], r["x"], r["y"], r["vx"],
                  r["vy"], r["tx"], r["ty"], org, nf, origin_col)
            orgs[k] = org
            k += 1
    return k


@jit
def check_beacons(rec: np.ndarray, origin: np.ndarray, n_agents: int, want_run: np.uint64, lo: np.uint64,
                  hi: np.uint64, dt: float, semantic: bool, max_abs: float, max_epoch: int, want: np.ndarray,
                  nf: int, origin_col: int, proc_of: np.ndarray, rows: np.ndarray, orgs: np.ndarray,
                  codes: np.ndarray) -> int:
    """Beacon records whose origins come from their key expressions."""
    k = 0
    for i in range(rec.shape[0]):
        r = rec[i]
        org = origin[i]
        c = _one(r["magic"], r["version"], r["kind"], r["run"], np.int64(r["sender"]), np.int64(r["epoch"]),
                 np.int64(r["seq"]), r["tick"], r["t_send"], r["x"], r["y"], r["vx"], r["vy"], r["tx"], r["ty"],
                 org, 0, proc_of, False, n_agents, want_run, lo, hi, dt, semantic, max_abs, max_epoch,
                 want[0], want[1], want[2])
        codes[i] = c
        if c == 0:
            _fill(rows, k, r["sender"], r["epoch"], r["seq"], r["tick"], r["t_send"], r["x"], r["y"], r["vx"],
                  r["vy"], r["tx"], r["ty"], org, nf, origin_col)
            orgs[k] = org
            k += 1
    return k


@jit
def _fill(rows: np.ndarray, k: Any, sender: Any, epoch: Any, seq: Any, tick: Any, t: Any, x: Any,
          y: Any, vx: Any, vy: Any, tx: Any, ty: Any, org: Any, nf: Any, origin_col: Any) -> None:
    rows[k, 0] = float(sender)
    rows[k, 1] = float(epoch) * 4294967296.0 + float(seq)
    rows[k, 2] = float(tick)
    rows[k, 3] = t
    rows[k, 4] = x
    rows[k, 5] = y
    rows[k, 6] = vx
    rows[k, 7] = vy
    rows[k, 8] = tx
    rows[k, 9] = ty
    if origin_col >= 0:
        rows[k, origin_col] = float(org)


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
