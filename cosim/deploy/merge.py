"""Merge the agent processes' recordings and counters into one run's result.

Each process records only its own agents: their positions (NaN for the others)
and their links, whose true spacing it cannot know when the neighbour lives
elsewhere. The merge takes, sample by sample, every process's positions and
link rows (in agent order, as one process would have recorded them), then
recomputes the columns that need everyone's positions exactly as
:class:`cosim.sim.recorder.Recorder` does. The summary is
:func:`cosim.sim.summary.summarize` of the merged pieces, so a deployment reports
the same figures, computed by the same code, as ``cosim run``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from cosim import faults as F
from cosim.config import build
from cosim.config.runspec import RunSpec
from cosim.net.medium import PacketCounters
from cosim.sim import summary
from cosim.sim.kernel import Result
from cosim.sim.recorder import true_columns

Part = tuple[dict[str, Any], dict[str, npt.NDArray[Any]]]


def add_up(a: Any, b: Any) -> Any:
    """``a + b`` for counters: numbers add, dicts add key by key, anything else keeps ``a``."""
    if isinstance(a, bool) or isinstance(b, bool):
        return a
    if isinstance(a, int | float) and isinstance(b, int | float):
        return a + b
    if isinstance(a, dict) and isinstance(b, dict):
        out = dict(a)
        for k, v in b.items():
            out[k] = add_up(out[k], v) if k in out else v
        return out
    return a


LINK_KEYS = ("link_i", "link_j", "r_hat", "spacing", "outage_est", "outage_true")


def merge_series(parts: list[Part], n: int, channel: Any) -> tuple[dict[str, npt.NDArray[Any]], int]:
    """The whole team's time series from its processes' parts, and the number of
    samples dropped (parts of unequal length are cut to the shortest)."""
    lens = [int(arrays["t"].shape[0]) for _, arrays in parts]
    n_s = min(lens, default=0)
    dropped = max(lens, default=0) - n_s
    first = parts[0][1]
    out: dict[str, npt.NDArray[Any]] = {"t": first["t"][:n_s].copy()}
    link_keys = [k for k in first if k in LINK_KEYS or (k.startswith("link_") and k != "link_sample")]
    for key, arr in first.items():
        if key == "t" or key == "link_sample" or key in link_keys:
            continue
        if arr.ndim >= 2 and arr.shape[0] == lens[0] and arr.shape[1] == n:  # per sample and agent
            m = arr[:n_s].copy()
            for meta, arrays in parts:
                ids = np.asarray(meta["agents"], dtype=np.int64)
                m[:, ids] = arrays[key][:n_s, ids]
            out[key] = m
        else:
            out[key] = arr.copy()
    # links: sample by sample, every process's rows in agent order
    chunks: dict[str, list[npt.NDArray[Any]]] = {k: [] for k in link_keys}
    counts = np.zeros(n_s, dtype=np.int64)
    bounds = [np.searchsorted(arrays["link_sample"], np.arange(n_s + 1)) for _, arrays in parts]
    for s_ in range(n_s):
        pieces = [(arrays, int(bd[s_]), int(bd[s_ + 1])) for (_, arrays), bd in zip(parts, bounds, strict=True)
                  if bd[s_ + 1] > bd[s_]]
        if not pieces:
            continue
        li = np.concatenate([a["link_i"][lo:hi] for a, lo, hi in pieces])
        order = np.argsort(li, kind="stable")  # each agent's rows keep their order
        for k in link_keys:
            chunks[k].append(np.concatenate([a[k][lo:hi] for a, lo, hi in pieces])[order])
        counts[s_] = li.size
    for k in link_keys:
        out[k] = np.concatenate(chunks[k]) if chunks[k] else first[k][:0].copy()
    out["link_sample"] = np.repeat(np.arange(n_s), counts).astype(np.int64)
    # what needs everyone's positions, as the recorder computes it (true_columns)
    if "spacing" in out and out["link_i"].size:
        sp, true = true_columns(out["positions"], out["link_sample"], out["link_i"], out["link_j"], channel)
        out["spacing"] = sp
        if "outage_true" in out:
            out["outage_true"] = true
    return out, dropped


def merge(run: RunSpec, parts: list[Part], *, end_tick: int, complete: bool, wall_s: float,
          rejected: dict[str, int] | None = None) -> Result:
    """The result of the whole run from its processes' parts (sorted by process).

    The summary is :func:`cosim.sim.summary.summarize` of the merged time series with
    the processes' counters added up (``packets``, links born and died, fault effects);
    ``rejected``: the coordinator's own rejections, counted as foreign."""
    p = build.agent(run.table)
    n = run.team.n
    ts, dropped = merge_series(parts, n, p.channel)
    local = [m["summary"] for m, _ in parts]
    pk: Any = local[0]["packets"] if local else summary.packets(PacketCounters().as_dict(), [], 0)
    for x in local[1:]:
        pk = add_up(pk, x["packets"])
    for reason, k in (rejected or {}).items():  # the coordinator's: all foreign
        pk["foreign_by_reason"][reason] = pk["foreign_by_reason"].get(reason, 0) + k
        pk["foreign"] += k
    base = {"injected": F.FaultLog(run.faults).as_list(), "events": []}
    ts.update(summary.seen_series(run, p, ts))
    s = summary.summarize(run, p, ts, end_tick=end_tick, wall_s=wall_s, complete=complete, transport="zenoh-deploy",
                          packets=pk, links_born=sum(int(x.get("links_born", 0)) for x in local),
                          links_died=sum(int(x.get("links_died", 0)) for x in local),
                          faults=_faults(base, [x.get("faults", {}) for x in local]),
                          medium=_medium([x["medium"] for x in local if "medium" in x]),
                          coherence=_numbers(local, "coherence"), dither=_numbers(local, "dither"))
    if dropped:
        s["samples_dropped"] = dropped
    errors = [x["error"] for x in local if isinstance(x.get("error"), str)]
    if errors:  # a component failed in a process (cosim.model.components): why the run stopped early
        s["error"] = "; ".join(errors)
    return Result(run.table, s, ts)


def _numbers(local: list[dict[str, Any]], key: str) -> npt.NDArray[np.float64]:
    """The per-link figures ``key`` of the processes' parts (``coherence``: the coherence times, s,
    their links measured; ``dither``: the amplitudes, m, they ran), one array (the order of the
    links does not enter the summary's figures: a count and quantiles); a value that is
    not a number is left out."""
    values = [c for x in local if isinstance(x.get(key), list) for c in x[key]]
    return np.asarray([float(c) for c in values if isinstance(c, int | float) and not isinstance(c, bool)],
                      dtype=np.float64)


def _medium(parts: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The processes' raw medium counters added up (each counts the frames of its own
    senders); the busy time is the whole team's in each, and the largest delay the largest."""
    if not parts:
        return None
    out = {k: v for k, v in parts[0].items() if k in summary.MEDIUM_RAW or k in ("mac", "shadowing_db")}
    for x in parts[1:]:
        for k in summary.MEDIUM_RAW:
            if k not in x:
                continue
            if k in ("busy_ns", "mac_delay_ns_max"):
                out[k] = max(out[k], x[k])
            elif k == "airtime_ns_by_agent":
                out[k] = [a + b for a, b in zip(out[k], x[k], strict=True)]
            else:
                out[k] = add_up(out[k], x[k])
    return out


def _faults(base: dict[str, Any], parts: list[dict[str, Any]]) -> dict[str, Any]:
    """Every process's fault effects added up, their events in time order."""
    injected: list[dict[str, Any]] = [dict(e, effects={}) for e in base.get("injected", [])]
    events: list[dict[str, Any]] = []
    for f in parts:
        for k, e in enumerate(f.get("injected", [])):
            if k < len(injected):
                injected[k]["effects"] = add_up(injected[k]["effects"], e.get("effects", {}))
        events += list(f.get("events", []))
    events.sort(key=lambda e: (e.get("t", 0.0), e.get("fault", 0), e.get("agent", -1)))
    return {**base, "injected": injected, "events": events}
