"""Checks of a whole resolved configuration (what no single key can tell), and the
warnings of what it allows but probably does not mean."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from cosim.config import agents as components
from cosim.config.errors import ConfigError


def cross_checks(cfg: dict[str, dict[str, Any]]) -> None:
    components.check(cfg)
    esc, radio = cfg["esc"], cfg["radio"]
    pos = cfg["scenario"]["positions"]
    _position_checks(pos)
    space_checks(cfg)
    _time_checks(cfg)
    if esc["rhat_max"] <= esc["rhat_min"]:
        raise ConfigError(
            f"esc.rhat_max = {esc['rhat_max']!r} must be > esc.rhat_min = {esc['rhat_min']!r}"
        )
    n = len(pos)
    for link in cfg["neighbours"]["links"]:
        if not all(0 <= c < n for c in link) or link[0] == link[1]:
            raise ConfigError(f"neighbours.links has a bad link {link!r} for {n} agents")
    if cfg["neighbours"]["rule"] == "fixed" and not cfg["neighbours"]["links"]:
        raise ConfigError("neighbours.rule = 'fixed' needs neighbours.links")
    if radio["snr_max_db"] < radio["snr_min_db"]:
        raise ConfigError(f"radio.snr_max_db = {radio['snr_max_db']!r} must be >= radio.snr_min_db = "
                          f"{radio['snr_min_db']!r}")
    if cfg["estimator"]["kind"] == "snr" and cfg["channel"]["delta"] <= 0:
        raise ConfigError(f"estimator.kind = 'snr' needs channel.delta > 0 (the link's rate threshold), "
                          f"got {cfg['channel']['delta']!r}")
    for sec, key in (("estimator", "memory"), ("esc", "dither")):  # what follows the measured coherence time
        if cfg[sec][key] == "measured" and cfg["estimator"]["kind"] != "snr":
            raise ConfigError(f"{sec}.{key} = 'measured' needs estimator.kind = 'snr' (the coherence time is "
                              f"measured from the received SNR), got estimator.kind = {cfg['estimator']['kind']!r}")
    if radio["delay_kind"] == "normal" and radio["jitter_ms"] > 0 and radio["jitter_std_ms"] <= 0:
        raise ConfigError(f"radio.jitter_std_ms must be > 0 for a normal jitter, got {radio['jitter_std_ms']!r}")
    if radio["delay_kind"] == "exponential" and radio["jitter_ms"] > 0 and radio["jitter_mean_ms"] <= 0:
        raise ConfigError(f"radio.jitter_mean_ms must be > 0 for an exponential jitter, got {radio['jitter_mean_ms']!r}")
    mac_checks(cfg)
    backend_checks(cfg)


def _position_checks(pos: list[list[float]]) -> None:
    """At least two agents, no two at the same place."""
    if len(pos) < 2:
        raise ConfigError(f"scenario.positions must hold at least two agents, got {len(pos)}")
    seen: dict[tuple[float, ...], int] = {}
    for i, p in enumerate(pos):
        key = tuple(float(c) for c in p)
        if key in seen:
            raise ConfigError(
                f"scenario.positions has duplicate positions: agents {seen[key]} and {i} at {list(key)}"
            )
        seen[key] = i


#: what a run in space (scenario.dimensions = 3) does not have yet: (key, its planar value)
PLANAR_ONLY: tuple[tuple[str, str, Any], ...] = (("agent", "controller", "paper"), ("scenario", "external", []))


def space_checks(cfg: Mapping[str, Any]) -> None:
    """``scenario.dimensions`` against the positions and the parts: every position has as many
    coordinates; the ``3d`` body in space only, in space no planar body; a run in space has
    eq. 10, with the default medium (no MAC, no shadowing)."""
    sc, agent = cfg["scenario"], cfg["agent"]
    dims = sc["dimensions"]
    for i, p in enumerate(sc["positions"]):
        if len(p) != dims:
            raise ConfigError(f"scenario.positions: agent {i} at {p!r} has {len(p)} coordinates; scenario.dimensions "
                              f"= {dims} needs {dims} ({'[x, y]' if dims == 2 else '[x, y, z]'}) for every agent")
    if dims == 2:
        if agent["dynamics"] == "3d":
            raise ConfigError("agent.dynamics = '3d' is a body in space: it needs scenario.dimensions = 3")
        return
    if agent["dynamics"] not in ("single", "3d"):
        raise ConfigError(f"agent.dynamics = {agent['dynamics']!r} is a planar body; with scenario.dimensions = 3 "
                          f"use 'single' or '3d'")
    for sec, key, planar in PLANAR_ONLY:
        if cfg[sec][key] != planar:
            raise ConfigError(f"{sec}.{key} = {cfg[sec][key]!r} is not supported with scenario.dimensions = 3 yet "
                              f"(only {planar!r})")
    if cfg["radio"]["mac"]["kind"] != "none" or cfg["radio"]["shadowing"]["sigma_db"] > 0:
        what = "radio.mac.kind" if cfg["radio"]["mac"]["kind"] != "none" else "radio.shadowing.sigma_db"
        raise ConfigError(f"{what} is not supported with scenario.dimensions = 3 yet (the medium's distance in "
                          f"space is that of the default medium, without a MAC or shadowing)")


def _time_checks(cfg: dict[str, dict[str, Any]]) -> None:
    """The time grid holds the dither, the beacons, the samples and the horizon."""
    sim, esc, radio = cfg["sim"], cfg["esc"], cfg["radio"]
    if esc["a"] > 0 and esc["omega0"] * sim["dt"] > 2 * math.pi / 8:
        raise ConfigError(
            f"sim.dt = {sim['dt']!r} s is too coarse for the dither esc.omega0 = {esc['omega0']!r} rad/s: "
            f"need at least 8 ticks per dither period (dt <= {2 * math.pi / 8 / esc['omega0']:.3g} s)"
        )
    f_dither = esc["omega0"] / (2 * math.pi)
    if esc["j_source"] == "packets" and radio["beacon_hz"] < 2 * f_dither:
        raise ConfigError(
            f"radio.beacon_hz = {radio['beacon_hz']!r} Hz is below twice the dither frequency "
            f"({2 * f_dither:.4g} Hz for esc.omega0 = {esc['omega0']!r} rad/s) with esc.j_source = 'packets'"
        )
    period_ticks = 1.0 / radio["beacon_hz"] / sim["dt"]
    if period_ticks < 1.0 - 1e-9:
        raise ConfigError(
            f"radio.beacon_hz = {radio['beacon_hz']!r} Hz is faster than the tick 1/sim.dt = {1 / sim['dt']:.6g} Hz"
        )
    beacon_ticks(cfg)
    if sim["sample_interval"] < sim["dt"]:
        raise ConfigError(
            f"sim.sample_interval = {sim['sample_interval']!r} s is shorter than sim.dt = {sim['dt']!r} s"
        )
    sample_ticks(cfg)
    if sim["duration"] < sim["dt"]:
        raise ConfigError(f"sim.duration = {sim['duration']!r} s is shorter than sim.dt")
    if sim["duration"] / sim["dt"] > MAX_TICKS:
        raise ConfigError(f"sim.duration = {sim['duration']!r} s is {sim['duration'] / sim['dt']:.3g} ticks of "
                          f"sim.dt = {sim['dt']!r} s: more than the {MAX_TICKS:.3g} a run can count")


def mac_phy(mac: Mapping[str, Any]) -> str:
    """The PHY ``radio.mac.phy`` names (``auto``: for csma the PHY of ``radio.mac.profile``,
    802.11g for ``bianchi``; 802.15.4 for tdma)."""
    from radios.mac import PROFILES

    if mac["phy"] != "auto":
        return str(mac["phy"])
    return PROFILES[mac["profile"]].phy.name if mac["kind"] == "csma" else "802.15.4"


def mac_airtime(mac: Mapping[str, Any]) -> float:
    """A frame's airtime, s: ``radio.mac.airtime_us``, or the PHY's for the payload."""
    from radios.airtime import phy

    if mac["airtime_us"] > 0:
        return float(mac["airtime_us"]) * 1e-6
    p = phy(mac_phy(mac))
    size = mac["payload_bytes"] + p.mac_overhead
    if size > p.max_frame:
        raise ConfigError(f"radio.mac.payload_bytes = {mac['payload_bytes']!r} plus the {p.name} MAC overhead of "
                          f"{p.mac_overhead} bytes exceeds its frame limit of {p.max_frame} bytes")
    return p.airtime(mac["payload_bytes"])


def mac_checks(cfg: Mapping[str, Any]) -> None:
    """``radio.mac`` against the team and itself (what no single key can tell)."""
    mac = cfg["radio"]["mac"]
    if cfg["radio"]["reception"] == "sinr" and mac["kind"] == "none":
        raise ConfigError("radio.reception = 'sinr' needs a MAC to sum the interference of: radio.mac.kind = 'csma' "
                          "or 'tdma'")
    if cfg["radio"]["reception"] == "sinr" and cfg["radio"]["outage"] == "correlated":
        raise ConfigError("radio.reception = 'sinr' fades the received power with radio.outage = 'rayleigh' or not "
                          "at all with 'none'; 'correlated' is not supported with it")
    if mac["kind"] != "csma" and mac["profile"] != "bianchi":
        raise ConfigError(f"radio.mac.profile = {mac['profile']!r} is a csma profile, but radio.mac.kind = "
                          f"{mac['kind']!r}")
    if mac["kind"] == "none":
        return
    if not mac["send_jitter_us"] * 1e-6 < cfg["sim"]["dt"]:
        raise ConfigError(f"radio.mac.send_jitter_us = {mac['send_jitter_us']!r} must be below a tick, sim.dt = "
                          f"{cfg['sim']['dt']!r} s: a frame is offered within its beacon's tick")
    airtime = mac_airtime(mac)
    if mac["kind"] != "tdma":
        return
    n = len(cfg["scenario"]["positions"])
    if mac["tx_offset_ms"] * 1e-3 + airtime > mac["slot_ms"] * 1e-3 * (1 + 1e-12):
        raise ConfigError(f"radio.mac.slot_ms = {mac['slot_ms']!r} ms is shorter than radio.mac.tx_offset_ms + the "
                          f"airtime = {mac['tx_offset_ms'] + airtime * 1e3:.6g} ms: a frame would not fit its slot")
    sched = mac["schedule"]
    if not sched:
        return
    if mac["n_slots"] and mac["n_slots"] != len(sched):
        raise ConfigError(f"radio.mac.n_slots = {mac['n_slots']!r} differs from the {len(sched)} slots of "
                          f"radio.mac.schedule")
    owned: set[int] = set()
    for k, agents in enumerate(sched):
        for a in agents:
            if not 0 <= a < n:
                raise ConfigError(f"radio.mac.schedule slot {k} names agent {a!r}, but the agents are 0..{n - 1}")
            owned.add(a)
    missing = sorted(set(range(n)) - owned)
    if missing:
        raise ConfigError(f"radio.mac.schedule gives agent {missing[0]} no slot (agents without one: {missing})")


#: the most ticks a run counts (2**53: a tick's time, tick * dt, exact; the compiled kernels' int64)
MAX_TICKS = 2**53


def backend_checks(cfg: Mapping[str, Any]) -> None:
    """``radio.backend = "ns3"``: the wheel is installed, and nothing is asked of the emulated
    radio that ns-3 does not do (its MAC, shadowing)."""
    radio = cfg["radio"]
    if radio["backend"] != "ns3":
        return
    from cosim.net import ns3

    if not ns3.available():
        raise ConfigError(f"radio.backend = 'ns3' needs the PyPI ns3 wheel: {ns3.EXTRA}")
    if radio["mac"]["kind"] != "none":
        raise ConfigError(f"radio.backend = 'ns3' is ns-3's own 802.11g MAC: radio.mac.kind must be 'none', "
                          f"got {radio['mac']['kind']!r}")
    if radio["shadowing"]["sigma_db"] > 0:
        raise ConfigError("radio.backend = 'ns3' has no shadowing: radio.shadowing.sigma_db must be 0")
    if radio["propagation"]["bandwidth_mhz"] != 20:
        raise ConfigError(f"radio.propagation.bandwidth_mhz = {radio['propagation']['bandwidth_mhz']!r}: "
                          f"the ns-3 backend's 802.11g channel is 20 MHz wide")
    if not radio["mac"]["send_jitter_us"] * 1e-6 < cfg["sim"]["dt"]:
        raise ConfigError(f"radio.mac.send_jitter_us = {radio['mac']['send_jitter_us']!r} must be below a tick, "
                          f"sim.dt = {cfg['sim']['dt']!r} s: a frame is offered within its beacon's tick")


def whole_ticks(seconds: float, dt: float, what: str) -> int:
    """``seconds`` as a whole number (>= 1, at most :data:`MAX_TICKS`) of ticks of ``dt`` s,
    or :class:`ConfigError` saying that ``what`` (the key and its value) is not one."""
    ticks = seconds / dt
    if not ticks <= MAX_TICKS:
        raise ConfigError(f"{what} is {ticks:.3g} ticks of sim.dt = {dt!r} s: more than the {MAX_TICKS:.3g} a run "
                          f"can count")
    n = round(ticks)
    if n < 1 or abs(ticks - n) > 1e-6 * ticks:
        raise ConfigError(f"{what} must be a whole number of ticks of sim.dt = {dt!r} s (got {ticks:.6g})")
    return n


def beacon_ticks(cfg: Mapping[str, Any]) -> int:
    """Ticks between two beacons of an agent (``1 / radio.beacon_hz``)."""
    hz = cfg["radio"]["beacon_hz"]
    return whole_ticks(1.0 / hz, cfg["sim"]["dt"], f"radio.beacon_hz = {hz!r} Hz: its period")


def sample_ticks(cfg: Mapping[str, Any]) -> int:
    """Ticks between two samples of the time series (``sim.sample_interval``)."""
    si = cfg["sim"]["sample_interval"]
    return whole_ticks(si, cfg["sim"]["dt"], f"sim.sample_interval = {si!r} s")


def warnings_for(cfg: Mapping[str, Any]) -> list[str]:
    """What a resolved configuration allows but probably does not mean (the run goes on;
    the commands print each once on stderr)."""
    from cosim import faults

    out = faults.warnings_for(faults.of(cfg), cfg["sim"]["duration"])
    arena = cfg["defence"]["arena_m"]
    outside = [i for i, p in enumerate(cfg["scenario"]["positions"]) if max(abs(p[0]), abs(p[1])) > arena]
    if outside:
        first = cfg["scenario"]["positions"][outside[0]]
        out.append(f"{len(outside)} agent(s) start outside defence.arena_m = {arena!r} m (agent {outside[0]} "
                   f"at {list(first)}"
                   + (f"; all: {outside}" if 1 < len(outside) <= 20 else "")
                   + "): every receiver drops their beacons as out of range")
    mac = cfg["radio"]["mac"]
    if mac["kind"] != "none" and cfg["radio"]["preset"] in ("wifi-adhoc", "wirelesshart"):
        out.append(f"radio.preset = {cfg['radio']['preset']!r} is a delay model of a whole radio, MAC included; "
                   f"with radio.mac.kind = {mac['kind']!r} its latency comes on top of the MAC's own delays")
    ch = cfg["channel"]
    if ch["r_min"] >= ch["r_x"]:
        from radios import ChannelParams

        out.append(f"channel.r_min = {ch['r_min']!r} m >= channel.r_x = {ch['r_x']!r} m: J's maximum then "
                   f"falls below r_min (r* = {ChannelParams(**ch).r_star:.4g} m)")
    return out


def external(cfg: dict[str, dict[str, Any]]) -> None:
    """``scenario.external``: ids of agents of the scenario, none with an agent fault (a
    fault acts inside the co-simulation, which does not run them)."""
    ext = cfg["scenario"]["external"]
    n = len(cfg["scenario"]["positions"])
    bad = [i for i in ext if not 0 <= i < n]
    if bad:
        raise ConfigError(f"scenario.external = {ext!r}: ids must be agents of the scenario (0 to {n - 1}), "
                          f"got {bad}")
    tables: list[Any] = list(cfg.get("faults", []))  # a list of tables, whatever the type of cfg says
    faulty = sorted({int(f["agent"]) for f in tables if isinstance(f, dict) and f.get("agent") in ext})
    if faulty:
        raise ConfigError(f"scenario.external = {ext!r}: agent(s) {faulty} have faults, which act inside the "
                          f"co-simulation; an external agent runs outside it")
