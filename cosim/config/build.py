"""From a resolved configuration to the parameter objects of the parts."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from cosim import faults as F
from cosim.config import agents
from cosim.config.checks import beacon_ticks, mac_phy
from cosim.config.errors import ConfigError
from cosim.model.control import ControlParams
from cosim.model.esc import EscParams
from cosim.model.neighbours import NeighbourParams
from cosim.model.params import AgentParams
from cosim.net.access import Access, worst_delay
from cosim.net.medium import Defence, Medium
from radios import (
    Blackout,
    ChannelParams,
    CorrelatedFading,
    Csma,
    DelayModel,
    GilbertElliott,
    Radio,
    RadioParams,
    Reception,
    Shadowing,
    SnrReport,
    Tdma,
    rng,
)
from radios.airtime import PHYS, phy
from radios.estimators import EstimatorParams
from radios.mac import PROFILES, profile

Cfg = dict[str, dict[str, Any]]


def channel(cfg: Cfg) -> ChannelParams:
    return ChannelParams(**cfg["channel"])


def delay(cfg: Cfg) -> DelayModel:
    r = cfg["radio"]
    return DelayModel(
        kind=r["delay_kind"],
        latency=r["latency_ms"] * 1e-3,
        jitter=r["jitter_ms"] * 1e-3,
        jitter_mean=r["jitter_mean_ms"] * 1e-3,
        jitter_std=r["jitter_std_ms"] * 1e-3,
    )


def radio(cfg: Cfg) -> RadioParams:
    r = cfg["radio"]
    burst = None
    if r["burst_p_gb"] > 0.0:
        burst = GilbertElliott(r["burst_p_gb"], r["burst_p_bg"], r["burst_loss_good"], r["burst_loss_bad"])
    fading = None
    if r["outage"] == "correlated":
        fading = CorrelatedFading(r["doppler_hz"], beacon_ticks(cfg) * cfg["sim"]["dt"], model=r["fading_model"])
    blackouts = tuple(Blackout(f.start, f.end, link=f.link, agent=f.agent)
                      for f in F.of(cfg) if isinstance(f, F.Blackout))
    return RadioParams(
        channel=channel(cfg),
        blackouts=blackouts,
        outage=r["outage"],
        extra_loss=r["extra_loss"],
        burst=burst,
        fading=fading,
        delay=delay(cfg),
        fifo=r["fifo"],
        cutoff=r["cutoff"],
    )


def shadowing(cfg: Cfg) -> Shadowing | None:
    """``radio.shadowing``: None when ``sigma_db`` is 0 (off)."""
    sh = cfg["radio"]["shadowing"]
    return Shadowing(sigma_db=sh["sigma_db"], d_corr=sh["d_corr"]) if sh["sigma_db"] > 0 else None


def mac(cfg: Cfg) -> Csma | Tdma | None:
    """``radio.mac``: the MAC's parameters, None for ``kind = "none"``."""
    m = cfg["radio"]["mac"]
    if m["kind"] == "none":
        return None
    rc = Reception(interference_range=m["interference_range"],
                   capture_db=m["capture_db"] if m["capture"] else None,
                   fading=cfg["radio"]["outage"] == "rayleigh", shadowing=shadowing(cfg))
    common: dict[str, Any] = {
        "phy": phy(mac_phy(m)), "payload_bytes": m["payload_bytes"], "queue_len": m["queue_len"],
        "airtime_s": m["airtime_us"] * 1e-6 if m["airtime_us"] > 0 else None, "reception": rc}
    if m["kind"] == "csma":
        if PROFILES[m["profile"]].eifs and not common["phy"].ack_time > 0:
            with_ack = ", ".join(n for n, p in PHYS.items() if p.ack_time > 0)
            raise ConfigError(f"radio.mac.phy = {m['phy']!r} has no ACK time, which the EIFS of radio.mac.profile = "
                              f"{m['profile']!r} needs: use 'auto' (the profile's PHY) or one of {with_ack}")
        return profile(m["profile"], cw=m["cw"] or None, sensing_range=m["sensing_range"], **common)
    return Tdma(slot_s=m["slot_ms"] * 1e-3, tx_offset_s=m["tx_offset_ms"] * 1e-3, n_slots=m["n_slots"] or None,
                schedule=tuple(tuple(s) for s in m["schedule"]) or None, **common)


def lifetime(cfg: Cfg) -> float:
    """The longest MAC delay a beacon may have and still be used, s (0 without a MAC):
    ``radio.mac.lifetime_ms``, or the MAC's worst case (:func:`cosim.net.access.worst_delay`)."""
    p = mac(cfg)
    if p is None:
        return 0.0
    ms = cfg["radio"]["mac"]["lifetime_ms"]
    return ms * 1e-3 if ms > 0 else worst_delay(p, len(cfg["scenario"]["positions"]))


def max_delay(cfg: Cfg) -> float:
    """The largest delay a delivered beacon can have, s: the delay model's, plus the MAC's lifetime."""
    return delay(cfg).max + lifetime(cfg)


def access(cfg: Cfg) -> Access | None:
    """The team's MAC (None for ``radio.mac.kind = "none"``)."""
    p = mac(cfg)
    if p is None:
        return None
    n, seed, dt = len(cfg["scenario"]["positions"]), int(cfg["run"]["seed"]), float(cfg["sim"]["dt"])
    return Access(p, seed, n, dt, channel(cfg), lifetime(cfg), delay(cfg).min,
                  cfg["radio"]["mac"]["send_jitter_us"] * 1e-6)


def agent(cfg: Cfg) -> AgentParams:
    e, n = cfg["esc"], cfg["neighbours"]
    ch = channel(cfg)
    links = frozenset((min(a, b), max(a, b)) for a, b in n["links"])
    return AgentParams(
        dt=cfg["sim"]["dt"],
        n_agents=len(cfg["scenario"]["positions"]),
        beacon_ticks=beacon_ticks(cfg),
        j_source=e["j_source"],
        esc=EscParams(
            omega0=e["omega0"], a=e["a"], k=e["k"], omega_l=e["omega_l"], omega_h=e["omega_h"],
            rhat_min=e["rhat_min"], rhat_max=e["rhat_max"], variant=e["variant"],
            phase=-1.0 if e["phase_auto"] else e["phase"], freq_spread=e["freq_spread"],
            k_newton=e["k_newton"], h_min=e["h_min"], rate_max=e["rate_max"], track=e["track"],
            band=e["band"], k_decay=e["k_decay"], decay_clock=e["decay_clock"],
            birth_min=ch.r_min if e["birth_clamp"] else 0.0,
            birth_max=ch.r_x if e["birth_clamp"] else math.inf, resume=e["resume"],
        ),
        control=ControlParams(cfg["control"]["mu"]),
        channel=ch,
        nbr=NeighbourParams(n["rule"], n["range"] if n["range"] > 0 else ch.r_x, n["k"], n["timeout"], n["hold"],
                            links, fade_hold=n["fade_hold"], hold_max=n["hold_max"]),
        estimator=estimator(cfg),
        max_delay=max_delay(cfg),
        extrapolate=cfg["control"]["extrapolate"],
        beacon_offsets=beacon_offsets(cfg),
        j_lag=estimator(cfg).lag_s(beacon_ticks(cfg) * cfg["sim"]["dt"]) if e["lag_match"] else 0.0,
        parts=agents.parts(cfg),
    )


def beacon_offsets(cfg: Cfg) -> tuple[int, ...]:
    """``radio.beacon_phase = "random"``: the tick of its first beacon period each agent's
    beacons start at, uniform over the period, drawn from the seed (keyed by the agent);
    ``"aligned"``: () (every agent at its start)."""
    if cfg["radio"]["beacon_phase"] == "aligned":
        return ()
    n, period = len(cfg["scenario"]["positions"]), beacon_ticks(cfg)
    u = rng.uniform(int(cfg["run"]["seed"]), np.arange(n), 0, 0, rng.Stream.BEACON_PHASE)
    return tuple(int(k) for k in np.minimum(np.floor(u * period), period - 1).astype(np.int64))


def snr_report(cfg: Cfg) -> SnrReport:
    """How the radios report the SNR of a received packet (``radio.snr_*_db``)."""
    r = cfg["radio"]
    return SnrReport(step_db=r["snr_step_db"], min_db=r["snr_min_db"], max_db=r["snr_max_db"])


def estimator(cfg: Cfg) -> EstimatorParams:
    """Every link's outage estimator; ``snr`` knows the link's rate threshold
    (``channel.delta``) and how its radio reports the SNR."""
    e = cfg["estimator"]
    kind: Any = "external" if agents.user_estimator(cfg) else e["kind"]  # a user's: it writes the estimate
    return EstimatorParams(kind=kind, alpha=e["alpha"], window=e["window"], forgetting=e["forgetting"],
                           tau=e["tau"], delta=cfg["channel"]["delta"], report=snr_report(cfg))


def medium(cfg: Cfg, log: F.FaultLog | None = None) -> Medium:
    """The run's medium: its radio (seeded), its MAC and shadowing, the receivers' checks
    and the faults that act on the medium (counted in ``log``; none without a log)."""
    from cosim.faults.medium import MediumFaults

    n, seed, dt = len(cfg["scenario"]["positions"]), int(cfg["run"]["seed"]), float(cfg["sim"]["dt"])
    faults = F.of(cfg)
    medium_faults = MediumFaults(faults, log, seed, n, dt) if faults and log is not None else None
    reads_snr = cfg["estimator"]["kind"] == "snr" or agents.user_estimator(cfg)
    snr = snr_report(cfg) if reads_snr else None  # measured if read (a user's estimator may read it)
    return Medium(Radio(radio(cfg), seed, n), dt, defence(cfg), medium_faults, access(cfg), shadowing(cfg), snr)


def defence(cfg: Cfg) -> Defence:
    """Receivers' checks: the delay bound includes what reorder faults add."""
    extra = max((f.extra_ms * 1e-3 for f in F.of(cfg) if isinstance(f, F.Reorder)),
                default=0.0)
    return Defence(arena=cfg["defence"]["arena_m"], max_delay=max_delay(cfg) + extra,
                   tolerance=cfg["defence"]["time_tolerance_ms"] * 1e-3, beacon_ticks=beacon_ticks(cfg),
                   checksum=cfg["defence"]["checksum"])


def ticks(cfg: Cfg, seconds: float) -> int:
    """:meth:`cosim.config.runspec.TimeGrid.ticks` of the table's time grid."""
    from cosim.config.runspec import TimeGrid

    return TimeGrid.of(cfg).ticks(seconds)


def validate(cfg: Cfg) -> None:
    """Build every part once so that any remaining error shows before the run."""
    try:
        radio(cfg)
        mac(cfg)
        shadowing(cfg)
        agent(cfg)
    except ValueError as e:
        if isinstance(e, ConfigError):
            raise
        raise ConfigError(str(e)) from None
