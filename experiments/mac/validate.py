"""The emulated CSMA MAC against ns-3 and against Bianchi: n saturated stations on a circle.

The scenario of ``ns3_reference.py`` (issue 28's table): ``n`` stations on a circle of
5 m radius, each offered an 88-byte broadcast every 250 us (4 kHz: the queues stay full),
counted over the steady window [warmup, warmup + seconds): transmissions by their start,
(transmission, receiver) pairs delivered by the frame's end, the busy time as the union
of the transmissions' intervals. Figures: successful frames/s = delivered pairs / (n - 1)
/ seconds, PDR = delivered pairs / ((n - 1) transmissions), pairs lost = 1 - PDR, busy
fraction.

* **ns-3**: the figures of ``ns3_reference.py`` (``experiments/mac/ns3_reference.json``, or
  run afresh with ``--ns3-python``, the python of a venv with the PyPI ``ns3`` wheel), or with
  ``--ns3-backend`` of the same scenarios through the project's own ns-3 backend
  (``radio.backend = "ns3"``, ``ns3_backend.py``, in process: the ns3 extra).
* **emulated**: ``radios.mac`` with the profile ``--profile`` (default ``802.11g-adhoc``,
  ns-3's timings), every station sensing every other, and the reception model
  :class:`radios.mac.Sinr` with ns-3's propagation (:class:`radios.propagation.Propagation`:
  log-distance, exponent 3, 46.68 dB at 1 m, 16.02 dBm, noise floor -93.97 dBm), no fading:
  the SINR of every overlapping frame summed plus noise, the first preamble detected at
  ``--detect-db`` (4 dB, ns-3's threshold, also the decoding threshold) held, the strongest
  of those beginning together kept.
* **the paper's ten agents** (SPEC 1, frozen), when ns-3's JSON has them: beacons at 100
  to 1000 Hz from ns-3's own send offsets, the same propagation on both sides (the
  emulation sensing as far as the model detects a preamble, 51.5 m, and receiving by the
  same SINR); PDR over the pairs within that range, as ns-3 counts it.
* **Bianchi**: the closed form (:func:`radios.mac.bianchi`) against the ``bianchi`` profile
  (the fixed-window model, no capture), as ``bianchi.py`` has it.

    python experiments/mac/validate.py [--n 2 5 10 20] [--seconds 10] [--warmup 1] [--seed 1]
        [--profile 802.11g-adhoc] [--detect-db 4] [--ns3-python PATH | --ns3-backend] [--ablate]
        [--out FILE.md]

prints the tables with each relative difference (``--ablate``: also the matched profile
with each of its behaviours set back, one at a time); ``--out`` also writes them (atomically) as
Markdown. Exit 0; 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from radios.channel import ChannelParams
from radios.mac import Reception, Sinr, Transmissions, bianchi, make_mac
from radios.mac_params import PROFILES, Csma, profile

HERE = Path(__file__).resolve().parent
PERIOD_S = 250e-6  #: s between offers at one station (4 kHz)
RADIUS_M = 5.0
CHUNK_S = 0.05  #: s offered and advanced at a time


@dataclass(frozen=True)
class Figures:
    """The figures of one saturated circle."""

    n: int
    frames_per_s: float  #: delivered pairs / (n - 1) / s
    pdr: float  #: delivered pairs / ((n - 1) transmissions)
    busy: float  #: fraction of the window with a transmission on the air
    transmissions: int

    @property
    def pairs_lost(self) -> float:
        return 1.0 - self.pdr


def circle(n: int) -> np.ndarray:
    """Positions (n, 2) of ``n`` stations on the circle, m (ns3_reference.py's)."""
    a = 2.0 * math.pi * np.arange(n) / n
    return np.stack([RADIUS_M * np.cos(a), RADIUS_M * np.sin(a)], axis=1)


def busy_time(start: np.ndarray, end: np.ndarray, t0: float, t1: float) -> float:
    """Length of the union of the intervals [start, end) within [t0, t1), s."""
    order = np.argsort(start, kind="stable")
    s = np.clip(start[order], t0, t1)
    e = np.clip(end[order], t0, t1)
    reach = np.maximum.accumulate(e)
    prev = np.concatenate([[t0], reach[:-1]])
    return float(np.sum(np.clip(e - np.maximum(s, prev), 0.0, None)))


def emulate(params: Csma, n: int, seconds: float, warmup: float, seed: int) -> Figures:
    """The saturated circle of ``n`` stations on the emulated MAC ``params``."""
    pos = circle(n)
    mac = make_mac(params, seed, n, ChannelParams(nu_p=3.0))
    t_end = warmup + seconds
    parts: list[Transmissions] = []
    delivered = 0
    seq0 = 0
    t0 = 0.0
    while t0 < t_end - 1e-12:
        t1 = min(t_end, t0 + CHUNK_S)
        k0 = math.ceil(t0 / PERIOD_S - 1e-9)
        k1 = math.ceil(t1 / PERIOD_S - 1e-9)
        ticks = PERIOD_S * np.arange(k0, k1)
        k = ticks.size
        mac.offer(np.tile(np.arange(n), k), np.repeat(np.arange(seq0, seq0 + k), n), np.repeat(ticks, n),
                  np.tile(pos[:, 0], k), np.tile(pos[:, 1], k))
        seq0 += k
        tx = mac.advance(t1)
        f, _, out = mac.receive_all(tx, pos)
        in_window = (tx.end[f] >= warmup) & (tx.end[f] < t_end)
        delivered += int(np.count_nonzero(out.delivered & in_window))
        parts.append(tx)
        t0 = t1
    tx = Transmissions.concat(parts)
    sent = ~tx.dropped & (tx.start >= warmup) & (tx.start < t_end)
    count = int(np.count_nonzero(sent))
    on_air = ~tx.dropped
    busy = busy_time(tx.start[on_air], tx.end[on_air], warmup, t_end)
    return Figures(n, delivered / (n - 1) / seconds, delivered / ((n - 1) * count), busy / seconds, count)


def emulate_paper(params: Csma, row: dict, seconds: float, warmup: float, seed: int, reach: float) -> Figures:
    """The stations of ns-3's ``row`` (its positions, send offsets and period) on the
    emulated MAC ``params`` (its reception by SINR decides every pair, at any distance;
    a reception without noise receives nothing farther than ``reach``). PDR:
    delivered pairs / pairs within ``reach`` (m: ns-3's preamble detection range), as
    ns-3's figures count it."""
    pos = np.asarray(row["positions"], dtype=np.float64)
    off = np.asarray(row["offsets_s"], dtype=np.float64)
    period = float(row["period_s"])
    n = pos.shape[0]
    d = np.hypot(pos[:, None, 0] - pos[None, :, 0], pos[:, None, 1] - pos[None, :, 1])
    near = (d <= reach).sum(axis=1) - 1
    mac = make_mac(params, seed, n, ChannelParams(nu_p=3.0))
    t_end = warmup + seconds
    parts: list[Transmissions] = []
    delivered = 0
    t0 = 0.0
    while t0 < t_end - 1e-12:
        t1 = min(t_end, t0 + CHUNK_S)
        k0 = np.ceil((t0 - off) / period - 1e-9).clip(0).astype(np.int64)
        k1 = np.ceil((t1 - off) / period - 1e-9).clip(0).astype(np.int64)
        snd = np.repeat(np.arange(n), k1 - k0)
        seq = np.concatenate([np.arange(a, b) for a, b in zip(k0, k1, strict=True)]).astype(np.int64)
        t = off[snd] + seq * period
        mac.offer(snd, seq, t, pos[snd, 0], pos[snd, 1])
        tx = mac.advance(t1)
        f, r, out = mac.receive_all(tx, pos)
        ok = out.delivered & (tx.end[f] >= warmup) & (tx.end[f] < t_end)
        if params.reception.sinr is None:  # a reception without noise: cut at ns-3's range
            ok &= d[tx.sender[f], r] <= reach
        delivered += int(np.count_nonzero(ok))
        parts.append(tx)
        t0 = t1
    tx = Transmissions.concat(parts)
    sent = ~tx.dropped & (tx.start >= warmup) & (tx.start < t_end)
    pairs = int(near[tx.sender[sent]].sum())
    on_air = ~tx.dropped
    busy = busy_time(tx.start[on_air], tx.end[on_air], warmup, t_end)
    return Figures(n, delivered / (n - 1) / seconds, delivered / pairs, busy / seconds, int(np.count_nonzero(sent)))


def closed_form(params: Csma, n: int) -> Figures:
    """Bianchi's figures of ``n`` stations (broadcast, no capture): frames/s = S / E[P],
    PDR = 1 - p, busy = P_tr airtime / E[virtual slot]."""
    tau, p, s = bianchi(params, n)
    e_p = 8.0 * params.payload_bytes / params.phy.rate
    p_tr = 1.0 - (1.0 - tau) ** n
    slot = (1.0 - p_tr) * params.phy.slot + p_tr * (params.airtime + params.phy.difs)
    return Figures(n, s / e_p, 1.0 - p, p_tr * params.airtime / slot, 0)


def ns3_paper(path: Path) -> tuple[float, list[dict]]:
    """ns-3's detection range (m) and its paper-layout rows (``ns3_reference.py --paper-hz``)."""
    doc = json.loads(path.read_text())
    return float(doc.get("detect_range_m", math.nan)), list(doc.get("paper", []))


def ns3_figures(path: Path) -> dict[int, Figures]:
    """The rows of ``ns3_reference.py``'s JSON, by n."""
    doc = json.loads(path.read_text())
    return {int(r["n"]): Figures(int(r["n"]), float(r["frames_per_s"]), 1.0 - float(r["pairs_lost"]),
                                 float(r["busy"]), int(r["transmissions"])) for r in doc["rows"]}


def rel(a: float, b: float) -> float:
    """Relative difference of ``a`` from the reference ``b`` (NaN if ``b`` is 0)."""
    return a / b - 1.0 if b else math.nan


def table(title: str, ref_name: str, ref: dict[int, Figures], emu_name: str, emu: dict[int, Figures],
          key: str = "n") -> list[str]:
    """A Markdown table of ``emu`` against ``ref`` (rows by ``key``), with each relative difference."""
    lines = [f"**{title}**", "",
             f"| {key} | frames/s {ref_name} | {emu_name} | rel | PDR {ref_name} | {emu_name} | rel | "
             f"pairs lost {ref_name} | {emu_name} | rel | busy {ref_name} | {emu_name} | rel |",
             "|---|" + "---|" * 12]
    for n in sorted(emu):
        r, e = ref[n], emu[n]
        lines.append(
            f"| {n} | {r.frames_per_s:.0f} | {e.frames_per_s:.0f} | {rel(e.frames_per_s, r.frames_per_s):+.1%} | "
            f"{r.pdr:.3f} | {e.pdr:.3f} | {rel(e.pdr, r.pdr):+.1%} | {r.pairs_lost:.3f} | {e.pairs_lost:.3f} | "
            f"{rel(e.pairs_lost, r.pairs_lost):+.1%} | {r.busy:.3f} | {e.busy:.3f} | {rel(e.busy, r.busy):+.1%} |")
    return lines


def sinr_reception(detect_db: float = 4.0) -> Reception:
    """ns-3's reception as the model has it: :class:`Sinr` with ns-3's propagation and noise,
    preamble detection and decoding at ``detect_db`` (dB), no fading."""
    return Reception(fading=False, sinr=Sinr(detect_db=detect_db, decode_db=detect_db))


def ablations(profile_name: str, detect_db: float, sensing: float = math.inf) -> dict[str, Csma]:
    """The matched profile (sensing ``sensing`` m) with one behaviour at a time set back (``--ablate``)."""
    base = {"sensing_range": sensing, "reception": sinr_reception(detect_db)}
    return {
        f"`{profile_name}`": profile(profile_name, **base),
        "no capture": profile(profile_name, sensing_range=sensing, reception=Reception(interference_range=math.inf)),
        "capture by SIR (the outage model's: summed SIR >= 4 dB, no noise, no first-preamble lock)": profile(
            profile_name, sensing_range=sensing,
            reception=Reception(interference_range=math.inf, capture_db=detect_db, fading=False)),
        "frame capture on (ns-3's SimpleFrameCaptureModel, 5 dB, 16 us)": profile(
            profile_name, sensing_range=sensing,
            reception=Reception(fading=False, sinr=Sinr(detect_db=detect_db, decode_db=detect_db,
                                                        frame_capture_db=5.0))),
        "Bianchi's freezing": profile(profile_name, **base, freeze="bianchi"),
        "no EIFS": profile(profile_name, **base, eifs=False),
        "no idle access": profile(profile_name, **base, idle_access=False),
        "`802.11g` (short slot)": profile("802.11g", **base),
        "`bianchi` timings and freezing": profile("bianchi", **base),
    }


def ablation_table(ns3: dict[int, Figures], rows: dict[str, dict[int, Figures]], where: str = "the circle",
                   key: str = "n = ") -> list[str]:
    """Frames/s and PDR of each variant, relative to ns-3 (columns ``key`` and each row's key)."""
    ns = sorted(next(iter(rows.values())))
    lines = [f"**One behaviour at a time, {where}: frames/s and PDR relative to ns-3**", "",
             "| variant | " + " | ".join(f"{key}{n}" for n in ns) + " |", "|---|" + "---|" * len(ns)]
    for name, figs in rows.items():
        cells = [f"{rel(figs[n].frames_per_s, ns3[n].frames_per_s):+.1%} / {rel(figs[n].pdr, ns3[n].pdr):+.1%}"
                 for n in ns]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def _fail(msg: str) -> int:
    print(msg, file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[2, 5, 10, 20])
    ap.add_argument("--seconds", type=float, default=10.0, help="counted window, s")
    ap.add_argument("--warmup", type=float, default=1.0, help="left out before the window, s")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--profile", default="802.11g-adhoc", help=f"csma profile, one of {sorted(PROFILES)}")
    ap.add_argument("--detect-db", type=float, default=4.0,
                    help="SINR threshold of preamble detection and of decoding, dB")
    ap.add_argument("--ns3-python", type=Path, default=None,
                    help="run ns3_reference.py with this python (a venv with the ns3 wheel)")
    ap.add_argument("--ns3-backend", action="store_true",
                    help="ns-3's figures through the project's ns-3 backend (radio.backend = \"ns3\"), in process")
    ap.add_argument("--ns3-json", type=Path, default=HERE / "ns3_reference.json")
    ap.add_argument("--ablate", action="store_true", help="also each behaviour of the profile set back, one at a time")
    ap.add_argument("--out", type=Path, default=None, help="also write the tables here (Markdown)")
    a = ap.parse_args(argv)
    if any(k < 2 for k in a.n):
        return _fail(f"--n: every n must be >= 2, got {a.n}")
    if not a.seconds > 0 or not a.warmup >= 0:
        return _fail(f"--seconds must be > 0 and --warmup >= 0, got {a.seconds}, {a.warmup}")
    if a.profile not in PROFILES:
        return _fail(f"--profile: unknown {a.profile!r}; known: {sorted(PROFILES)}")
    if not math.isfinite(a.detect_db):
        return _fail(f"--detect-db must be a finite number of dB, got {a.detect_db}")
    if a.ns3_python is not None and a.ns3_backend:
        return _fail("--ns3-python and --ns3-backend: one source of ns-3's figures, not both")
    if a.ns3_python is not None:
        fd, tmp = tempfile.mkstemp(suffix=".json")
        os.close(fd)
        cmd = [str(a.ns3_python), str(HERE / "ns3_reference.py"), "--n", *map(str, a.n), "--seconds",
               str(a.seconds), "--warmup", str(a.warmup), "--seed", str(a.seed), "--out", tmp]
        if subprocess.run(cmd, check=False).returncode != 0:
            return _fail(f"--ns3-python: {' '.join(cmd)} failed")
        a.ns3_json = Path(tmp)
    if a.ns3_backend:
        from ns3_backend import figures  # experiments/mac/ns3_backend.py, beside this script

        from cosim.net import ns3 as backend

        if not backend.available():
            return _fail(f"--ns3-backend: no ns3 wheel here: {backend.EXTRA}")
        fd, tmp = tempfile.mkstemp(suffix=".json")
        os.close(fd)
        write_text(Path(tmp), json.dumps(figures(a.n, [100.0, 250.0, 500.0, 1000.0], a.seconds, a.warmup, a.seed)))
        a.ns3_json = Path(tmp)
    if not a.ns3_json.is_file():
        return _fail(f"--ns3-json: no file {a.ns3_json}")
    ns3 = ns3_figures(a.ns3_json)
    missing = [k for k in a.n if k not in ns3]
    if missing:
        return _fail(f"--n: {a.ns3_json} has no ns-3 figures for n = {missing}")
    reception = sinr_reception(a.detect_db)
    matched = profile(a.profile, sensing_range=math.inf, reception=reception)
    fixed = profile("bianchi", sensing_range=math.inf, reception=Reception(interference_range=math.inf))
    emu = {k: emulate(matched, k, a.seconds, a.warmup, a.seed) for k in a.n}
    bia_sim = {k: emulate(fixed, k, a.seconds, a.warmup, a.seed) for k in a.n}
    bia = {k: closed_form(fixed, k) for k in a.n}
    head = (f"Saturated circle of 5 m, 4 kHz offered per station, 88-byte broadcasts, {a.seconds:g} s after "
            f"{a.warmup:g} s, seed {a.seed}.")
    lines = [head, "",
             *table(f"ns-3 against the emulated `{a.profile}` (reception by SINR, ns-3's propagation, detection "
                    f"and decoding at {a.detect_db:g} dB, no fading)", "ns-3", ns3, "emulated", emu), "",
             *table("Bianchi's closed form against the emulated `bianchi` profile (no capture)",
                    "Bianchi", bia, "emulated", bia_sim), ""]
    reach, paper = ns3_paper(a.ns3_json)
    pairs = [(emu[k], ns3[k]) for k in a.n]
    by_hz = {int(r["hz"]): r for r in paper}
    ref = {h: Figures(len(r["positions"]), float(r["frames_per_s"]), float(r["pdr_in_range"]),
                      float(r["busy"]), int(r["transmissions"])) for h, r in by_hz.items()}
    if paper:
        # the emulation senses as far as its own model detects a preamble (ns-3's JSON has the same range)
        sensed = profile(a.profile, sensing_range=reception.sinr.detect_range_m, reception=reception)
        got = {h: emulate_paper(sensed, r, a.seconds, a.warmup, a.seed, reach) for h, r in by_hz.items()}
        pairs += [(got[h], ref[h]) for h in got]
        lines += [*table(f"The paper's ten agents (frozen), beacons from ns-3's send offsets: ns-3 against the "
                         f"emulated `{a.profile}` with the same propagation, sensing {reception.sinr.detect_range_m:.1f} m "
                         "(PDR over the pairs within it)", "ns-3", ref, "emulated", got, key="Hz"), ""]
    if a.ablate:
        rows = {name: {k: emulate(p, k, a.seconds, a.warmup, a.seed) for k in a.n}
                for name, p in ablations(a.profile, a.detect_db).items()}
        lines += [*ablation_table(ns3, rows), ""]
        if paper:
            rows = {name: {h: emulate_paper(p, r, a.seconds, a.warmup, a.seed, reach) for h, r in by_hz.items()}
                    for name, p in ablations(a.profile, a.detect_db, reach).items()}
            lines += [*ablation_table(ref, rows, "the paper's agents", "Hz: "), ""]
    worst = max(max(abs(rel(e.frames_per_s, r.frames_per_s)), abs(rel(e.pdr, r.pdr)), abs(rel(e.busy, r.busy)))
                for e, r in pairs)
    lines.append(f"Largest relative difference from ns-3 (frames/s, PDR, busy): {worst:.1%}.")
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if a.out is not None:
        write_text(a.out, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
