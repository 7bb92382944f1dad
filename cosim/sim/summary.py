"""A run's ``summary.json``: a pure function of its configuration, its recorded time
series and its counters, the same whether the run was one process or a deployment
(:mod:`cosim.deploy.merge` adds up the processes' counters and calls it too).

The packet balance every summary keeps: ``sent + duplicated = delivered + lost +
rejected + in_flight`` (``foreign`` apart: payloads that were never packets of the
run's senders).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.config import tuning
from cosim.config.runspec import RunSpec
from cosim.model.params import AgentParams


def settle_s(p: AgentParams) -> float:
    """The settle time, s: connectivity is judged from it on. By then every sender in
    range has had a whole neighbour timeout (at least two beacon intervals) to be heard,
    and its beacon the largest delay and a tick to be seen: on a lossy channel the
    first beacons of a neighbour may be lost, and until the timeout has passed a
    sender not yet heard is not yet missing."""
    return max(2 * p.beacon_ticks * p.dt, p.nbr.timeout) + p.max_delay + 2 * p.dt


def packets(medium: Mapping[str, Any], agents: Sequence[Mapping[str, int]], in_flight: int,
            receiver_down: int = 0, down_in_flight: int = 0) -> dict[str, Any]:
    """The ``packets`` section from the medium's counters (:meth:`PacketCounters.as_dict`)
    and the agents' own (:meth:`cosim.sim.agent.Agent.counters`): what they took is what
    was delivered, their stale beacons are rejected; ``receiver_down`` pairs were
    delivered to an agent that was down (lost to it), ``down_in_flight`` of them counted
    in ``in_flight`` by the transport."""
    pk: dict[str, Any] = dict(medium)
    pk["lost_by_cause"] = dict(medium["lost_by_cause"])
    pk["rejected_by_reason"] = dict(medium["rejected_by_reason"])
    pk["foreign_by_reason"] = dict(medium["foreign_by_reason"])
    stale = sum(a["stale"] for a in agents)
    pk["delivered"] = sum(a["received"] for a in agents)
    if stale:  # duplicates and overtaken packets, dropped by the agents themselves
        pk["rejected_by_reason"]["stale"] = pk["rejected_by_reason"].get("stale", 0) + stale
        pk["rejected"] += stale
    pk["in_flight"] = in_flight
    if receiver_down:
        pk["lost_by_cause"]["receiver_down"] = receiver_down
        pk["lost"] += receiver_down
        pk["in_flight"] -= down_in_flight
    return pk


#: the raw counters of the ``medium`` section (:meth:`cosim.net.medium.Medium.summary`): integers
#: that a deployment's processes add up (``busy_ns`` and ``mac_delay_ns_max``: the largest)
MEDIUM_RAW = ("frames_offered", "frames_sent", "frames_queue_dropped", "frames_expired", "frames_overlapped",
              "airtime_ns_by_agent", "busy_ns", "mac_delay_ns_sum", "mac_delay_ns_max", "pairs_decided",
              "pairs_outage")


def medium_section(raw: Mapping[str, Any], sim_time: float) -> dict[str, Any]:
    """``summary.json``'s ``medium`` section: the raw counters and what they say per second
    of the run's ``sim_time`` (s): ``airtime_s``, ``utilisation_by_agent`` (airtime per
    second), ``busy_fraction`` (the share of time some frame was on the air),
    ``frames_in_queue`` at the end, the MAC delay (offer to end of transmission, ms) and
    ``outage_faced`` (the share of the pairs the radio decided that it lost to outage)."""
    out = dict(raw)
    span = sim_time if sim_time > 0 else float("nan")
    if "busy_ns" in raw:
        air = [a * 1e-9 for a in raw["airtime_ns_by_agent"]]
        sent = raw["frames_sent"]
        out.update({
            "airtime_s": sum(air), "utilisation_by_agent": [a / span for a in air],
            "busy_fraction": raw["busy_ns"] * 1e-9 / span,
            "frames_in_queue": raw["frames_offered"] - sent - raw["frames_queue_dropped"],
            "mac_delay_mean_ms": raw["mac_delay_ns_sum"] * 1e-6 / sent if sent else None,
            "mac_delay_max_ms": raw["mac_delay_ns_max"] * 1e-6 if sent else None})
    out["outage_faced"] = raw["pairs_outage"] / raw["pairs_decided"] if raw["pairs_decided"] else None
    return out


def summarize(run: RunSpec, p: AgentParams, ts: Mapping[str, npt.NDArray[Any]], *, end_tick: int, wall_s: float,
              complete: bool, transport: str, packets: Mapping[str, Any], links_born: int, links_died: int,
              faults: Mapping[str, Any], medium: Mapping[str, Any] | None = None,
              compile_s: float = 0.0, coherence: npt.NDArray[np.float64] | None = None,
              dither: npt.NDArray[np.float64] | None = None) -> dict[str, Any]:
    """``summary.json`` of a run that reached ``end_tick`` in ``wall_s`` s of wall time, after
    ``compile_s`` s spent loading and compiling its kernels (not in ``wall_s``);
    ``medium``: the raw counters of a medium with a MAC or shadowing (:func:`medium_section`);
    ``tuning``: what ran of the estimator, the dither, the gains and the link hold, and which
    rule chose each (:func:`cosim.config.tuning.explain`); ``coherence``: the coherence time (s)
    each link alive at the end has measured (:mod:`cosim.model.coherence`), reported there
    (:func:`cosim.config.tuning.coherence_section`) beside the configured radio's; ``dither``: the
    dither amplitude (m) each of those links ran (``tuning.dither.a_links_m``)."""
    sim_time = end_tick * p.dt
    s: dict[str, Any] = {
        "seed": run.seed,
        "complete": complete,
        "sim_time_s": sim_time,
        "wall_time_s": wall_s,
        "rtf": (sim_time / wall_s) if wall_s > 0 else None,
        "compile_s": compile_s,
        "j_source": p.j_source,
        "transport": transport,
        "n_agents": run.team.n,
    }
    s["settle_s"] = settle_s(p)
    # imported here: it imports scipy.spatial (0.35 s of CPU), of no use to a deployment's processes
    from cosim.sim import metrics

    s.update(metrics.summarize(dict(ts), p.channel.r_star, settle_s(p)))
    s.update(own_optimum(run, p, ts))
    if "r_star_seen" in ts:
        from cosim.sim import shadow_target

        s.update(shadow_target.figures(ts, metrics.links_sought(ts)))
    s["packets"] = dict(packets)
    s["faults"] = dict(faults)
    s["links_born"] = links_born
    s["links_died"] = links_died
    s["tuning"] = tuning.explain(run.table, coherence, dither)
    if medium is not None:
        s["medium"] = medium_section(medium, sim_time)
    return s


def own_optimum(run: RunSpec, p: AgentParams, ts: Mapping[str, npt.NDArray[Any]]) -> dict[str, Any]:
    """With shadowing, each link's optimum is its own: J's outage sees
    ``SNR(r) 10^(S/10)``, so the link's argmax is r* of the channel with
    ``snr0 10^(S/10)``, S (dB) its shadowing at the final positions. Returns
    ``estimate_error_own_median`` and ``_max`` (|r_hat - r*_own| / r*_own over the links
    alive at the last sample) and ``r_star_own_median`` / ``_min`` / ``_max`` (m); {}
    without shadowing."""
    import dataclasses

    import numpy as np

    from cosim.config import build
    from cosim.sim.metrics import links_sought
    from radios import ShadowField

    shadowing = build.shadowing(dict(run.table))
    if shadowing is None or not len(ts["t"]):
        return {}
    fin = (ts["link_sample"] == len(ts["t"]) - 1) & links_sought(ts)
    if not fin.any():
        return {}
    n = int(ts["positions"].shape[1])
    field = ShadowField(shadowing, run.seed, n)
    i, j = ts["link_i"][fin].astype(np.int64), ts["link_j"][fin].astype(np.int64)
    pos = ts["positions"][-1]
    s_db = field.db(i, j, np.ascontiguousarray(pos[i]), np.ascontiguousarray(pos[j]))
    ch = p.channel
    own = np.array([dataclasses.replace(ch, snr0=ch.snr0 * 10.0 ** (x / 10.0)).r_star for x in s_db.tolist()])
    err = np.abs(ts["r_hat"][fin] - own) / own
    return {"estimate_error_own_median": float(np.median(err)), "estimate_error_own_max": float(np.max(err)),
            "r_star_own_median": float(np.median(own)), "r_star_own_min": float(np.min(own)),
            "r_star_own_max": float(np.max(own))}



def seen_series(run: RunSpec, p: AgentParams, ts: Mapping[str, npt.NDArray[Any]]) -> dict[str, npt.NDArray[Any]]:
    """With ``radio.shadowing.seen``, the time series ``r_star_seen`` (m, per link row: the
    optimum its seeker can see, :mod:`cosim.sim.shadow_target`); {} otherwise."""
    from cosim.config import build

    table = dict(run.table)
    shadowing = build.shadowing(table)
    if shadowing is None or not build.shadowing_seen(table) or not len(ts["t"]):
        return {}
    from cosim.sim import shadow_target
    from radios import ShadowField

    field = ShadowField(shadowing, run.seed, int(ts["positions"].shape[1]))
    return {"r_star_seen": shadow_target.series(field.db, p.channel, p.esc.a, ts)}
