"""Faults at work: on the medium (per delivered pair) and on the agents.

:class:`MediumFaults` applies ``partition``, ``burst_loss``, ``corrupt``,
``duplicate`` and ``reorder`` to the pairs the radio delivered (``blackout`` is
the radio's own, :class:`radios.Blackout`). :func:`agent_schedule` gives each
agent its ``clock_offset`` and ``spoof`` windows; the kernel runs ``crash``.
"""

from __future__ import annotations

import struct
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from cosim.config.faults import FaultLog
from radios import GilbertElliott, rng
from radios.loss import BurstChain

if TYPE_CHECKING:
    from cosim.net.medium import Medium

EPOCH = float(2**32)  #: a beacon's seq field is epoch * 2**32 + sequence number
_STREAM = 1000  #: fault k draws from streams 1000 + 8 k + j


def _flip(value: float, field: int, bit: int) -> float:
    """``value`` with one bit flipped: in the IEEE double of a float field, in the
    low 32 bits of an integer field (sender, seq, tick)."""
    if field <= 2:
        v = int(value)
        return float((v & ~0xFFFFFFFF) | ((v & 0xFFFFFFFF) ^ (1 << (bit % 32))))
    (u,) = struct.unpack("<Q", struct.pack("<d", value))
    (out,) = struct.unpack("<d", struct.pack("<Q", u ^ (1 << bit)))
    return float(out)


class MediumFaults:
    def __init__(self, entries: list[dict[str, Any]], log: FaultLog, seed: int, n_agents: int,
                 dt: float) -> None:
        self.entries = entries
        self.log = log
        self.seed = seed
        self.dt = dt
        self.group_of: dict[int, npt.NDArray[np.int64]] = {}
        self.chains: dict[int, BurstChain] = {}
        for k, e in enumerate(entries):
            if e["kind"] == "partition":
                g = np.full(n_agents, -1, dtype=np.int64)
                for gi, members in enumerate(e["groups"]):
                    g[members] = gi
                self.group_of[k] = g
            elif e["kind"] == "burst_loss":
                ge = GilbertElliott(e["p_gb"], e["p_bg"], e["loss_good"], e["loss_bad"])
                self.chains[k] = BurstChain(n_agents, seed ^ (0x5EED << 20) ^ k, ge)

    def _u(self, k: int, j: int, snd: npt.NDArray[np.float64], rec: npt.NDArray[np.int64],
           seq: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return rng.uniform(self.seed, snd.astype(np.int64), rec, seq.astype(np.int64), _STREAM + 8 * k + j)

    def apply(self, rec: npt.NDArray[np.int64], ticks: npt.NDArray[np.int64],
              prow: npt.NDArray[np.float64], b: npt.NDArray[np.int64], medium: Medium
              ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64],
                         npt.NDArray[np.int64]]:
        t = prow[:, 3]
        snd = prow[:, 0]
        keep = np.ones(rec.size, dtype=bool)
        extra_rows: list[npt.NDArray[np.float64]] = []
        extra_rec: list[npt.NDArray[np.int64]] = []
        extra_ticks: list[npt.NDArray[np.int64]] = []
        for k, e in enumerate(self.entries):
            kind = e["kind"]
            on = (t >= e["start"]) & (t < e["end"])
            if "agent" in e and kind in ("corrupt", "duplicate", "reorder"):
                on &= snd == e["agent"]
            if not on.any():
                continue
            if kind == "partition":
                g = self.group_of[k]
                hit = on & keep & (g[snd.astype(np.int64)] != g[rec]) & (g[rec] >= 0) & (g[snd.astype(np.int64)] >= 0)
            elif kind == "burst_loss":
                a, c = e["link"]
                hit = np.zeros(rec.size, dtype=bool)
                on_link = on & keep & (((snd == a) & (rec == c)) | ((snd == c) & (rec == a)))
                for q in np.flatnonzero(on_link).tolist():
                    s_, r_ = int(snd[q]), rec[q:q + 1]
                    hit[q] = bool(self.chains[k].lost(s_, r_, int(prow[q, 1]))[0])
            elif kind == "corrupt":
                hit = np.zeros(rec.size, dtype=bool)
                u = self._u(k, 0, snd, rec, prow[:, 1])
                sel = np.flatnonzero(on & keep & (u < e["fraction"]))
                if sel.size and medium.defence.checksum:  # the frame check sequence fails
                    keep[sel] = False
                    rej = medium.counters.rejected
                    rej["checksum"] = rej.get("checksum", 0) + int(sel.size)
                    self.log.add(k, "corrupted", sel.size)
                elif sel.size:
                    f = np.floor(self._u(k, 1, snd[sel], rec[sel], prow[sel, 1]) * 8).astype(int)
                    bit = np.floor(self._u(k, 2, snd[sel], rec[sel], prow[sel, 1]) * 64).astype(int)
                    for q, fq, bq in zip(sel.tolist(), f.tolist(), bit.tolist(), strict=True):
                        prow[q, fq] = _flip(prow[q, fq], fq, bq)
                    self.log.add(k, "corrupted", sel.size)
                continue
            elif kind == "duplicate":
                u = self._u(k, 0, snd, rec, prow[:, 1])
                sel = on & keep & (u < e["fraction"])
                if sel.any():
                    extra_rows.append(prow[sel].copy())
                    extra_rec.append(rec[sel])
                    extra_ticks.append(ticks[sel] + 1)
                    medium.counters.duplicated += int(sel.sum())
                    self.log.add(k, "duplicated", int(sel.sum()))
                continue
            elif kind == "reorder":
                u = self._u(k, 0, snd, rec, prow[:, 1])
                sel = on & keep & (u < e["fraction"])
                ticks = ticks.copy()
                ticks[sel] += round(e["extra_ms"] * 1e-3 / self.dt)
                self.log.add(k, "held back", int(sel.sum()))
                continue
            else:
                continue
            n = int(hit.sum())
            if n:
                keep &= ~hit
                medium.counters.lost["fault"] += n
                self.log.add(k, "dropped", n)
        rec, ticks, prow, b = rec[keep], ticks[keep], prow[keep], b[keep]
        if extra_rows:
            rec = np.concatenate([rec, *extra_rec])
            ticks = np.concatenate([ticks, *extra_ticks])
            prow = np.concatenate([prow, *extra_rows])
            b = np.concatenate([b, np.full(sum(r.size for r in extra_rec), -1, dtype=np.int64)])
        return rec, ticks, prow, b


def agent_schedule(entries: list[dict[str, Any]], agent: int) -> list[tuple[int, dict[str, Any]]]:
    """The ``clock_offset`` and ``spoof`` faults of one agent, with their indices."""
    return [(k, e) for k, e in enumerate(entries)
            if e["kind"] in ("clock_offset", "spoof") and e["agent"] == agent]
