"""From a resolved configuration to the parameter objects of the parts."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from cosim import faults as F
from cosim.config import agents, tuning
from cosim.config.checks import mac_phy
from cosim.config.errors import ConfigError
from cosim.config.runspec import TimeGrid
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
from radios.mac import PROFILES, Sinr, profile
from radios.propagation import Propagation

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
        tg = TimeGrid.of(cfg)
        fading = CorrelatedFading(r["doppler_hz"], tg.beacon_ticks * tg.dt, model=r["fading_model"])
    blackouts = tuple(Blackout(f.start, f.end, link=f.link, agent=f.agent)
                      for f in F.of(cfg) if isinstance(f, F.Blackout))
    return RadioParams(
        channel=channel(cfg),
        blackouts=blackouts,
        outage=r["outage"] if r["reception"] == "outage" else "none",  # sinr: the noise is the MAC's reception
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


def shadowing_seen(cfg: Cfg) -> bool:
    """``radio.shadowing.seen`` with shadowing on: judge each link against the optimum its
    seeker can see (:mod:`cosim.sim.shadow_target`)."""
    return shadowing(cfg) is not None and bool(cfg["radio"]["shadowing"]["seen"])


def propagation(cfg: Cfg) -> Propagation:
    """``radio.propagation``: the path loss and noise floor of reception by SINR and of ns-3."""
    p = cfg["radio"]["propagation"]
    return Propagation(tx_power_dbm=p["tx_power_dbm"], ref_loss_db=p["ref_loss_db"], exponent=p["exponent"],
                       ref_distance_m=p["ref_distance_m"], noise_figure_db=p["noise_figure_db"],
                       bandwidth_hz=p["bandwidth_mhz"] * 1e6)


def sinr(cfg: Cfg) -> Sinr | None:
    """``radio.reception``: the :class:`Sinr` of ``radio.propagation`` and ``radio.sinr`` (None: outage)."""
    r = cfg["radio"]
    if r["reception"] == "outage":
        return None
    s = r["sinr"]
    return Sinr(propagation=propagation(cfg), detect_db=s["detect_db"], rssi_min_dbm=s["rssi_min_dbm"], decode_db=s["decode_db"],
                frame_capture_db=s["frame_capture_db"] if s["frame_capture"] else None)


def mac(cfg: Cfg) -> Csma | Tdma | None:
    """``radio.mac``: the MAC's parameters, None for ``kind = "none"``."""
    m = cfg["radio"]["mac"]
    if m["kind"] == "none":
        return None
    rc = Reception(interference_range=m["interference_range"],
                   capture_db=m["capture_db"] if m["capture"] else None,
                   fading=cfg["radio"]["outage"] == "rayleigh", shadowing=shadowing(cfg), sinr=sinr(cfg))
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
    ch, tg = channel(cfg), TimeGrid.of(cfg)
    links = frozenset((min(a, b), max(a, b)) for a, b in n["links"])
    return AgentParams(
        dt=tg.dt,
        n_agents=len(cfg["scenario"]["positions"]),
        beacon_ticks=tg.beacon_ticks,
        j_source=e["j_source"],
        esc=EscParams(
            omega0=e["omega0"], a=e["a"], k=e["k"], omega_l=e["omega_l"], omega_h=e["omega_h"],
            rhat_min=e["rhat_min"], rhat_max=e["rhat_max"], variant=e["variant"],
            phase=-1.0 if e["phase_auto"] else e["phase"], freq_spread=e["freq_spread"],
            k_newton=e["k_newton"], h_min=e["h_min"], rate_max=e["rate_max"], track=e["track"],
            band=e["band"], k_decay=e["k_decay"], decay_clock=e["decay_clock"],
            birth_min=ch.r_min if e["birth_clamp"] else 0.0,
            birth_max=ch.r_x if e["birth_clamp"] else math.inf, resume=e["resume"],
            inherit=e["birth_inherit"],
        ),
        control=ControlParams(cfg["control"]["mu"]),
        channel=ch,
        nbr=NeighbourParams(n["rule"], n["range"] if n["range"] > 0 else ch.r_x, n["k"], n["timeout"], n["hold"],
                            links, n["seek"], fade_hold=n["fade_hold"], hold_max=n["hold_max"],
                            gabriel_keep=n["gabriel_keep"], gabriel_birth=n["gabriel_birth"],
                            seek_age=n["seek_age"],
                            seek_clock=n["seek_clock"], seek_young=n["seek_young"]),
        estimator=estimator(cfg),
        max_delay=max_delay(cfg),
        extrapolate=cfg["control"]["extrapolate"],
        beacon_offsets=beacon_offsets(cfg),
        j_lag=estimator(cfg).lag_s(tg.beacon_ticks * tg.dt) if e["lag_match"] else 0.0,
        parts=agents.parts(cfg),
        memory=tuning.measured_memory(tg.beacon_ticks * tg.dt, tuning.graph_changes(cfg["neighbours"]["rule"]))
        if cfg["estimator"]["memory"] == "measured"
        else (0.0, 0.0, 0.0),
        dither=tuning.measured_dither(e["a"]) if e["dither"] == "measured" else (0.0, 0.0, 0.0),
    )


def beacon_offsets(cfg: Cfg) -> tuple[int, ...]:
    """``radio.beacon_phase = "random"``: the tick of its first beacon period each agent's
    beacons start at, uniform over the period, drawn from the seed (keyed by the agent);
    ``"aligned"``: () (every agent at its start)."""
    if cfg["radio"]["beacon_phase"] == "aligned":
        return ()
    n, period = len(cfg["scenario"]["positions"]), TimeGrid.of(cfg).beacon_ticks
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
    user = agents.user_estimator(cfg)
    kind: Any = "external" if user else e["kind"]  # a user's: it writes the estimate, and declares its lag
    return EstimatorParams(kind=kind, alpha=e["alpha"], window=e["window"], forgetting=e["forgetting"],
                           tau=e["tau"], delta=cfg["channel"]["delta"], report=snr_report(cfg),
                           external_lag=agents.user_estimator_lag(cfg) if user else 0.0)


def medium(cfg: Cfg, log: F.FaultLog | None = None) -> Medium:
    """The run's medium: its radio (seeded), its MAC and shadowing, the receivers' checks
    and the faults that act on the medium (counted in ``log``; none without a log)."""
    from cosim.faults.medium import MediumFaults

    n, seed, dt = len(cfg["scenario"]["positions"]), int(cfg["run"]["seed"]), float(cfg["sim"]["dt"])
    faults = F.of(cfg)
    medium_faults = MediumFaults(faults, log, seed, n, dt) if faults and log is not None else None
    reads_snr = cfg["estimator"]["kind"] == "snr" or agents.user_estimator(cfg)
    snr = snr_report(cfg) if reads_snr else None  # measured if read (a user's estimator may read it)
    if cfg["radio"]["backend"] == "ns3":
        return ns3_medium(cfg, medium_faults is not None, snr)
    return Medium(Radio(radio(cfg), seed, n), dt, defence(cfg), medium_faults, access(cfg), shadowing(cfg), snr)


def ns3_medium(cfg: Cfg, faulty: bool, snr: SnrReport | None) -> Medium:
    """The medium of ``radio.backend = "ns3"`` (:class:`cosim.net.ns3.backend.Ns3Medium`):
    ns-3 with :class:`cosim.net.ns3.Ns3Params`, a beacon of ``radio.mac.payload_bytes``,
    the receivers' checks allowing ns-3's queueing delay; ``faulty``: the run has faults
    on the medium, which ns-3 does not take."""
    from cosim.net.ns3 import Ns3Params
    from cosim.net.ns3.backend import Ns3Medium

    if faulty:
        raise ConfigError("radio.backend = 'ns3' takes no faults on the medium (partition, burst_loss, corrupt, "
                          "duplicate, reorder, ...): run them on the emulated radio")
    n, seed, dt = len(cfg["scenario"]["positions"]), int(cfg["run"]["seed"]), float(cfg["sim"]["dt"])
    p = Ns3Params(propagation=propagation(cfg), payload_bytes=int(cfg["radio"]["mac"]["payload_bytes"]))
    d = defence(cfg)
    d = Defence(arena=d.arena, max_delay=d.max_delay + p.queue_max_delay_s, tolerance=d.tolerance,
                checksum=d.checksum, beacon_ticks=d.beacon_ticks)
    return Ns3Medium(Radio(radio(cfg), seed, n), dt, p, cfg["radio"]["mac"]["send_jitter_us"] * 1e-6, d, snr)


def defence(cfg: Cfg) -> Defence:
    """Receivers' checks: the delay bound includes what reorder faults add."""
    extra = max((f.extra_ms * 1e-3 for f in F.of(cfg) if isinstance(f, F.Reorder)),
                default=0.0)
    return Defence(arena=cfg["defence"]["arena_m"], max_delay=max_delay(cfg) + extra,
                   tolerance=cfg["defence"]["time_tolerance_ms"] * 1e-3, beacon_ticks=TimeGrid.of(cfg).beacon_ticks,
                   checksum=cfg["defence"]["checksum"])


def ticks(cfg: Cfg, seconds: float) -> int:
    """:meth:`cosim.config.runspec.TimeGrid.ticks` of the table's time grid."""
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
