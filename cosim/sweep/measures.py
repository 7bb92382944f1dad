"""What a sweep measures: the summary figures it reports by default, the checked names of ``--metric``, and the measures it derives from a run's time series."""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.config import ConfigError

#: the measures of a sweep's run: the numeric scalars of summary.json (nested keys
#: joined with dots), packets.loss_ratio and those of :func:`extra_measures`
MEASURES: tuple[str, ...] = (
    "connected_throughout", "convergence_time_s", "estimate_error_max", "estimate_error_median",
    "estimate_error_median_tail", "hull_area_final", "hull_area_initial", "lambda2_final",
    "lambda2_min", "links_born", "links_died", "links_final", "n_agents", "outage_estimate_error",
    "outage_estimate_bias", "outage_estimate_rms", "outage_estimate_bias_link_median",
    "outage_estimate_bias_link_max", "outage_estimate_rms_link_median", "outage_estimate_rms_link_max",
    "settle_s",
    "packets.delivered", "packets.duplicated", "packets.foreign", "packets.in_flight", "packets.late",
    "packets.lost", "packets.rejected", "packets.sent", "packets.loss_ratio", "r_star", "rtf",
    "sim_time_s", "spacing_error_median", "spacing_error_median_tail", "spacing_max",
    "spacing_median", "spacing_min", "tail_s", "wall_time_s", "compile_s",
    "outage_lag_s", "tail_spacing_range_max", "tail_spacing_range_median", "tail_speed_rms",
    # with radio.mac or radio.shadowing (summary.json's medium section)
    "medium.airtime_s", "medium.busy_fraction", "medium.frames_offered", "medium.frames_sent",
    "medium.frames_queue_dropped", "medium.mac_delay_mean_ms", "medium.mac_delay_max_ms", "medium.outage_faced",
    # with radio.shadowing: each link against its own optimum (cosim.sim.summary.own_optimum)
    "estimate_error_own_median", "estimate_error_own_max", "r_star_own_median", "r_star_own_min", "r_star_own_max",
    # with radio.shadowing.seen: each link against the optimum its seeker can see (cosim.sim.shadow_target)
    "estimate_error_seen_median", "estimate_error_seen_max", "r_star_seen_median", "r_star_seen_min",
    "r_star_seen_max", "seen_from_s",
    # with neighbours.seek sparser than the law's graph: the links the estimate errors are over
    "links_sought_final",
)


#: counters by cause or reason: any name under these prefixes is a measure
MEASURE_FAMILIES = ("packets.lost_by_cause.", "packets.rejected_by_reason.", "packets.foreign_by_reason.")


#: figures of interest drawn by default (those present in the results)
DEFAULT_METRICS: tuple[str, ...] = (
    "estimate_error_median",
    "convergence_time_s",
    "spacing_median",
    "spacing_min",
    "spacing_max",
    "lambda2_min",
    "connected_throughout",
    "hull_area_final",
    "packets.loss_ratio",
    "tail_spacing_range_median",
    "outage_estimate_error",
)


def check_metrics(metrics: Sequence[str], where: str = "--metric", present: Iterable[str] = ()) -> list[str]:
    """``metrics`` when each is a measure (:data:`MEASURES`, :data:`MEASURE_FAMILIES`,
    or one of ``present``, e.g. the measures of a results.csv); else a
    :class:`ConfigError` naming the first unknown one and the known ones."""
    known = list(dict.fromkeys([*MEASURES, *present]))
    for m in metrics:
        if not isinstance(m, str):
            raise ConfigError(f"{where}: a metric is a name, got {m!r}")
        if m in known or (m.startswith(MEASURE_FAMILIES) and m.count(".") == 2 and not m.endswith(".")):
            continue
        close = difflib.get_close_matches(m, known, n=3)
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        raise ConfigError(f"{where}: unknown metric {m!r}{hint}; known: {', '.join(known)}, and "
                          f"{', '.join(f + '<name>' for f in MEASURE_FAMILIES)}")
    return list(metrics)


def extra_measures(ts: Mapping[str, npt.NDArray[Any]], tail: float = 0.25) -> dict[str, float | None]:
    """Measures a sweep adds to each run (written to ``extra.json``), from its time series.

    * ``tail_spacing_range_median``, ``tail_spacing_range_max`` (m): for each link
      alive at the end, max - min of its true spacing over the last ``tail``
      fraction of the horizon; median and max over those links. A formation that
      has settled moves only by the dither (centimetres); one that oscillates or
      drifts shows metres.
    * ``tail_speed_rms`` (m/s): RMS speed of the agents over the same window, from
      position differences between samples.
    """
    t = np.asarray(ts["t"])
    out: dict[str, float | None] = {
        "tail_spacing_range_median": None, "tail_spacing_range_max": None, "tail_speed_rms": None,
    }
    if t.size < 2:
        return out
    last = t.size - 1
    k0 = int(np.searchsorted(t, t[-1] - tail * (t[-1] - t[0])))
    s_idx, li, lj, sp = ts["link_sample"], ts["link_i"], ts["link_j"], ts["spacing"]
    m = s_idx >= k0
    fin = s_idx == last
    if fin.any():
        n = int(ts["positions"].shape[1])
        key = li[m] * n + lj[m]
        alive = np.unique(li[fin] * n + lj[fin])
        keep = np.isin(key, alive)
        key, val = key[keep], sp[m][keep]
        order = np.argsort(key, kind="stable")
        key, val = key[order], val[order]
        starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
        rng = np.maximum.reduceat(val, starts) - np.minimum.reduceat(val, starts)
        rng = rng[np.isfinite(rng)]
        if rng.size:
            out["tail_spacing_range_median"] = float(np.median(rng))
            out["tail_spacing_range_max"] = float(np.max(rng))
    pos = np.asarray(ts["positions"])[k0:]
    if pos.shape[0] >= 2:
        v = np.linalg.norm(np.diff(pos, axis=0), axis=2) / np.diff(t[k0:])[:, None]
        v = v[np.isfinite(v)]
        if v.size:
            out["tail_speed_rms"] = float(np.sqrt(np.mean(v**2)))
    out["outage_lag_s"] = outage_lag(ts)
    return out


def outage_lag(ts: Mapping[str, npt.NDArray[Any]], max_lag_s: float = 1.0, min_samples: int = 100) -> float | None:
    """Median over links of the lag (s) of the estimated outage behind the true one.

    For every link sampled at least ``min_samples`` times in a row over the second
    half of the run: the lag in [0, ``max_lag_s``] that maximizes the correlation
    of the estimate with the delayed true outage. None when no link qualifies or
    the true outage does not vary.
    """
    t = np.asarray(ts["t"])
    if t.size < 2 * min_samples:
        return None
    dt = float(np.median(np.diff(t)))
    half = t.size // 2
    n = int(ts["positions"].shape[1])
    s_idx = ts["link_sample"]
    m = s_idx >= half
    if not m.any():
        return None
    key = ts["link_i"][m] * n + ts["link_j"][m]
    samp, est, true = s_idx[m], ts["outage_est"][m], ts["outage_true"][m]
    max_lag = max(1, round(max_lag_s / dt))
    lags: list[float] = []
    for k in np.unique(key):
        sel = key == k
        e, tr, sm = est[sel], true[sel], samp[sel]
        if e.size < min_samples or np.any(np.diff(sm) != 1) or not (np.all(np.isfinite(e)) and np.all(np.isfinite(tr))):
            continue
        e = e - e.mean()
        tr = tr - tr.mean()
        if np.std(tr) < 1e-9 or np.std(e) < 1e-12:
            continue
        best, best_c = 0, -np.inf
        for lag in range(min(max_lag, e.size - min_samples // 2) + 1):
            a, b = e[lag:], tr[: tr.size - lag]
            c = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b) + 1e-300))
            if c > best_c:
                best, best_c = lag, c
        lags.append(best * dt)
    return float(np.median(lags)) if lags else None
