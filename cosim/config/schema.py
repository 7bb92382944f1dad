"""The configuration's keys: :data:`SCHEMA` lists every key of every section with its
type, default, unit and range; :func:`check_value` checks one value against it."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, get_args

from cosim.config.errors import ConfigError
from cosim.model.components import CONTROLLERS, DYNAMICS
from cosim.model.control import ControlParams
from cosim.model.dynamics import Body3D, DoubleIntegrator, Unicycle
from cosim.model.esc import DECAY_CLOCKS, VARIANTS, EscParams, is_user_name
from cosim.model.neighbours import RULES as _RULES
from cosim.model.neighbours import SEEKS as _SEEKS
from cosim.model.neighbours import NeighbourParams
from cosim.model.tick import J_SOURCES as _J_SOURCES
from cosim.net.medium import Defence
from radios.airtime import PHYS
from radios.channel import ChannelParams
from radios.delay import KIND_CODES as _DELAY_KINDS
from radios.delay import PRESETS as _DELAY_PRESETS
from radios.delay import DelayModel
from radios.estimators import KINDS as _ESTIMATOR_KINDS
from radios.estimators import EstimatorParams
from radios.loss import FADING_MODELS, CorrelatedFading, GilbertElliott
from radios.mac import PROFILES as MAC_PROFILES
from radios.mac import Csma, Reception, Sinr, Tdma
from radios.propagation import Propagation
from radios.radio import OutageModel, RadioParams, SnrReport
from radios.shadowing import Shadowing

Check = Callable[[Any], str | None]  # returns an error text or None


@dataclass(frozen=True)
class Field:
    type: type | tuple[type, ...]
    default: Any
    help: str
    check: Check | None = None
    choices: tuple[str, ...] | None = None


def _gt(lo: float) -> Check:
    return lambda x: None if x > lo else f"must be > {lo:g}"


def _ge(lo: float) -> Check:
    return lambda x: None if x >= lo else f"must be >= {lo:g}"


def _prob(x: float) -> str | None:
    return None if 0.0 <= x <= 1.0 else "must be a probability in [0, 1]"


def _within(lo: float, hi: float, unit: str) -> Check:
    """A number in [lo, hi] (what a key's physics allows: beyond, the radio's powers of
    ten and of two overflow)."""
    return lambda x: None if lo <= x <= hi else f"must be in [{lo:g}, {hi:g}] {unit}"


#: a level in dB (a power ratio of 10**(dB/10)), and a rate threshold in bit/s/Hz (2**delta): at most these
DB_RANGE, RATE_MAX = 1000.0, 100.0


def _open01(x: float) -> str | None:
    return None if 0.0 < x < 1.0 else "must be in (0, 1)"


def _ids(x: list[Any]) -> str | None:
    if not all(isinstance(i, int) and not isinstance(i, bool) for i in x):
        return "must be a list of agent ids (integers)"
    if len(set(x)) != len(x):
        return "must not repeat an id"
    return None


def _points(x: list[Any]) -> str | None:
    for p in x:
        if not (isinstance(p, list) and len(p) in (2, 3) and all(_is_num(c) for c in p)):
            return "must be a list of [x, y] (or, in space, [x, y, z]) coordinates (m)"
        if not all(math.isfinite(c) for c in p):
            return "must hold finite coordinates"
        for c in p:  # a coordinate may be as near 0 as it likes (cos(pi / 2) * 20 m is 1.2e-15 m)
            if abs(c) > HUGE:
                return f"holds {c!r} (in {p!r}), out of range: a coordinate is at most {HUGE:g} m from 0"
    return None


#: every number of a configuration's keys is 0 or of a magnitude in [TINY, HUGE]: beyond
#: them no key means anything physical (seconds, metres, hertz, decibels...), and what the
#: run derives from them (tick counts, n x n distances, the optimum of J) would overflow;
#: a position's coordinates only need be within HUGE of 0
TINY, HUGE = 1e-12, 1e12
RANGE = f"every number of a configuration is finite, and 0 or of a magnitude between {TINY:g} and {HUGE:g}"


def out_of_range(x: float) -> bool:
    """Whether the number ``x`` is out of every key's range (:data:`RANGE`)."""
    return not math.isfinite(x) or (x != 0 and not TINY <= abs(x) <= HUGE)


def _pairs(x: list[Any]) -> str | None:
    for p in x:
        if not (isinstance(p, list) and len(p) == 2 and all(isinstance(c, int) and not isinstance(c, bool) for c in p)):
            return "must be a list of [i, j] pairs of agent indices"
    return None


def _schedule(x: list[Any]) -> str | None:
    for slot in x:
        if not (isinstance(slot, list) and all(isinstance(a, int) and not isinstance(a, bool) for a in slot)):
            return "must be a list of slots, each a list of agent indices ([[0], [1, 5], ...])"
    return None


def _component(builtin: Any) -> Check:
    def check(x: str) -> str | None:
        if x in builtin or is_user_name(x):
            return None  # a built-in name, module:attribute, or an entry point's name
        return f"must be one of {sorted(builtin)}, 'package.module:attribute' or an entry point's name"
    return check


def _kwargs(x: dict[str, Any]) -> str | None:
    for k, v in x.items():
        if not k.isidentifier():
            return f"must have keys that are Python names (keyword arguments), not {k!r}"
        if not isinstance(v, int | float | str | bool | list):
            return f"must hold numbers, strings, booleans or lists, not {k} = {v!r}"
    return None


def _is_num(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


NUM = (int, float)
SEED_LIMIT = 2**63  #: seeds are in [0, 2**63) (the radio's counter-based draws, radios.Radio)
SCENARIOS = ("paper", "chain", "grid", "custom")
J_SOURCES = tuple(_J_SOURCES)
RULES = tuple(_RULES)
SEEKS = tuple(_SEEKS)
#: the estimators the agents' tick feeds: every kind of radios.estimators (``snr`` reads the
#: SNR each beacon was received with, which the medium then measures)
ESTIMATORS = tuple(_ESTIMATOR_KINDS)
PRESETS = ("none", *_DELAY_PRESETS)
DELAY_KINDS = tuple(_DELAY_KINDS)
OUTAGE_MODELS = get_args(OutageModel)
MAC_KINDS = ("none", "csma", "tdma")
RECEPTIONS = ("outage", "sinr")
#: what each ``radio.mac.preset`` sets (below the user's own keys): Remark 1's two radios
MAC_PRESETS: dict[str, dict[str, Any]] = {
    "wifi-adhoc": {"kind": "csma"},  # the PHY of radio.mac.profile: 802.11g for bianchi
    "wirelesshart": {"kind": "tdma", "phy": "802.15.4", "slot_ms": 10.0, "tx_offset_ms": 2.12},
}
PHY_NAMES = ("auto", *PHYS)


def _d(cls: Any, name: str, scale: float = 1.0) -> Any:
    """The default of field ``name`` of the dataclass ``cls`` (times ``scale``, for a unit
    change): the schema's defaults are the parameter dataclasses' own."""
    v: Any = next(f.default for f in dataclasses.fields(cls) if f.name == name)
    return v * scale if scale != 1.0 else v

SCHEMA: dict[str, dict[str, Field]] = {
    "run": {
        "seed": Field(int, 1, "the run's one seed, in [0, 2**63)",
                      lambda x: None if 0 <= x < SEED_LIMIT else "must be in [0, 2**63)"),
    },
    "scenario": {
        "name": Field(str, "paper", "built-in scenario", choices=SCENARIOS),
        "n": Field(int, 10, "number of agents (chain, grid)", _ge(2)),
        "spacing": Field(NUM, 40.0, "initial spacing, m (chain, grid)", _gt(0)),
        "jitter": Field(NUM, 10.0, "grid position jitter, m", _ge(0)),
        "positions": Field(list, [], "explicit initial positions [[x, y], ...], m (in space, "
                           "scenario.dimensions = 3: [[x, y, z], ...], z the altitude)", _points),
        "dimensions": Field(int, 2, "2: agents in the plane (the paper's); 3: in space (aerial teams: "
                            "positions, beacons and the radio's distance in 3-D)",
                            lambda x: None if x in (2, 3) else "must be 2 (the plane) or 3 (space)"),
        "external": Field(list, [], "ids of agents run outside the co-simulation (hardware in the loop; "
                          "cosim deploy --realtime only; cosim/docs/hil.md)", _ids),
    },
    "sim": {
        "duration": Field(NUM, 30.0, "simulated horizon, s", _gt(0)),
        "dt": Field(NUM, 1e-3, "control tick, s", _gt(0)),
        "sample_interval": Field(NUM, 0.01, "time-series sampling interval, s", _gt(0)),
        "transport": Field(str, "inproc", "packet transport", choices=("inproc", "zenoh")),
        "threads": Field(int, 1, "threads that share the team's compiled tick (from 64 agents on; a core each "
                         "is best); the results do not depend on it", _ge(1)),
    },
    "control": {
        "mu": Field(NUM, _d(ControlParams, "mu"), "cooperative control gain mu, 1/s", _gt(0)),
        "extrapolate": Field(bool, False, "extrapolate neighbour positions by their reported velocity"),
    },
    "agent": {
        "dynamics": Field(str, "single", "the agents' bodies: single (integrator, the paper's), double (damped double integrator, PD-tracked), unicycle (driven through a point ahead of the axle), 3d (a double integrator in space with a bounded thrust; scenario.dimensions = 3), or user code 'package.module:Class' / an entry point of group cosim.components (cosim/docs/agents.md)", _component(DYNAMICS)),
        "controller": Field(str, "paper", "formation controller: paper (eq. 10), potential (Ji and Egerstedt 2007, connectivity-preserving), or user code 'package.module:attribute' / an entry point (cosim/docs/agents.md)", _component(CONTROLLERS)),
        "controller_params": Field(dict, {}, "keyword arguments of a user controller's class", _kwargs),
        "dynamics_params": Field(dict, {}, "keyword arguments of a user dynamics' class", _kwargs),
        "double.damping": Field(NUM, _d(DoubleIntegrator, "damping"), "double: damping c of x'' = a - c x', 1/s", _ge(0)),
        "double.accel_max": Field(NUM, _d(DoubleIntegrator, "accel_max"), "double: largest |a|, m/s^2", _gt(0)),
        "double.kp": Field(NUM, _d(DoubleIntegrator, "kp"), "double: PD loop's gain on the error to the reference path, 1/s^2", _gt(0)),
        "double.kd": Field(NUM, _d(DoubleIntegrator, "kd"), "double: PD loop's gain on the velocity error, 1/s", _gt(0)),
        "3d.damping": Field(NUM, _d(Body3D, "damping"), "3d: damping c of x'' = f - g e_z - c x', 1/s", _ge(0)),
        "3d.thrust_max": Field(NUM, _d(Body3D, "thrust_max"), "3d: largest |thrust| per unit mass f, m/s^2 (> 3d.gravity)", _gt(0)),
        "3d.gravity": Field(NUM, _d(Body3D, "gravity"), "3d: gravity g along -z, m/s^2 (0: free space)", _ge(0)),
        "3d.kp": Field(NUM, _d(Body3D, "kp"), "3d: PD loop's gain on the error to the reference path, 1/s^2", _gt(0)),
        "3d.kd": Field(NUM, _d(Body3D, "kd"), "3d: PD loop's gain on the velocity error, 1/s", _gt(0)),
        "unicycle.speed_max": Field(NUM, _d(Unicycle, "speed_max"), "unicycle: largest |v|, m/s", _gt(0)),
        "unicycle.turn_max": Field(NUM, _d(Unicycle, "turn_max"), "unicycle: largest |turn rate|, rad/s", _gt(0)),
        "unicycle.offset": Field(NUM, _d(Unicycle, "offset"), "unicycle: the driven point (and the radio) this far ahead of the axle, m", _gt(0)),
        "unicycle.heading": Field(NUM, _d(Unicycle, "heading"), "unicycle: every agent's heading at the start, rad"),
        "potential.range": Field(NUM, 0.0, "potential: connectivity range Delta, m (0 = neighbours.range, itself channel.r_x if 0)", _ge(0)),
    },
    "esc": {
        "j_source": Field(str, "model", "where J comes from", choices=J_SOURCES),
        "tuning": Field(str, "auto", "default gains: paper (printed); auto (paper for model; for J at the true spacing set from the beacon rate and the estimator, normalised by J's curvature scale); measured-2026 (= measured: the measured tuning before issue 14)", choices=("auto", "paper", "measured", "measured-2026")),
        "omega0": Field(NUM, _d(EscParams, "omega0"), "dither frequency, rad/s", _gt(0)),
        "a": Field(NUM, _d(EscParams, "a"), "dither amplitude, m", _ge(0)),
        "dither": Field(str, "fixed", "each link's dither amplitude: fixed (esc.a on every link) or measured (per link from the coherence time the agent measures from the link's received SNR, esc.a sqrt(T_c / 0.15 s) within esc.a and 2 esc.a, low-passed over 2 s; esc.tuning = auto chooses measured for J from packets with the snr estimator: cosim/docs/model.md section 7)", choices=("fixed", "measured")),
        "k": Field(NUM, _d(EscParams, "k"), "integrator gain k", _gt(0)),
        "omega_l": Field(NUM, _d(EscParams, "omega_l"), "low-pass corner of the gradient filter, rad/s", _gt(0)),
        "omega_h": Field(NUM, _d(EscParams, "omega_h"), "corner of the mean (eta) filter, rad/s", _gt(0)),
        "rhat_min": Field(NUM, _d(EscParams, "rhat_min"), "lower bound of r_hat (anti-windup), m", _gt(0)),
        "rhat_max": Field(NUM, _d(EscParams, "rhat_max"), "upper bound of r_hat (anti-windup), m", _gt(0)),
        "variant": Field(str, _d(EscParams, "variant"), "extremum seeker: classic (eq. 11), newton, regress, normalised, or user code 'package.module:attribute' / an entry point (cosim/docs/agents.md)", _component(VARIANTS)),
        "params": Field(dict, {}, "keyword arguments of a user seeker's class (esc.variant = user code)", _kwargs),
        "phase": Field(NUM, _d(EscParams, "phase"), "demodulation lag phi, rad", _ge(0)),
        "phase_auto": Field(bool, False, "demodulation lag from the inner loop, atan(w / (2 mu / (1 + |N_i|))), less the washout lead atan(omega_h / w)"),
        "freq_spread": Field(NUM, _d(EscParams, "freq_spread"), "per-link dither frequencies within omega0 (1 +- spread)", lambda x: None if 0 <= x < 1 else "must be in [0, 1)"),
        "k_newton": Field(NUM, _d(EscParams, "k_newton"), "Newton variant's rate, 1/s", _gt(0)),
        "h_min": Field(NUM, _d(EscParams, "h_min"), "smallest |Hessian| of the Newton step, J/m^2", _gt(0)),
        "rate_max": Field(NUM, _d(EscParams, "rate_max"), "largest |r_hat'|, m/s", _gt(0)),
        "track": Field(NUM, _d(EscParams, "track"), "tracking anti-windup gain towards the measured spacing, 1/s (0 = off)", _ge(0)),
        "band": Field(NUM, _d(EscParams, "band"), "tracking anti-windup dead band, m", _ge(0)),
        "k_decay": Field(NUM, _d(EscParams, "k_decay"), "gains fall as 1/(1 + age/k_decay), s (0 = constant)", _ge(0)),
        "birth_clamp": Field(bool, False, "a link born outside [channel.r_min, channel.r_x] starts with r_hat clamped into it, not at its spacing (SPEC 2.3): its seeker does not start in J's flat tails"),
        "birth_inherit": Field(bool, False, "a link born new (not resumed) starts with r_hat at the median of its agent's other sought links' r_hat, not at its spacing (SPEC 2.3; none sought: at its spacing): a Gabriel link born long when a witness leaves starts near the team's estimate"),
        "resume": Field(NUM, _d(EscParams, "resume"), "a link born again within this of its death keeps its estimate and its gain's age (its filters start afresh), s (0 = never: r_hat at the spacing, SPEC 2.3)", _ge(0)),
        "lag_match": Field(bool, False, "J from packets and the spacing the seeker pairs it with lagged alike, by the outage estimator's mean lag: J = g(r_lagged) (1 - P_hat)"),
        "decay_clock": Field(str, _d(EscParams, "decay_clock"), "what the age of k_decay counts: the link's life, or only its time near the optimum (settled: the sign of its gradient estimate keeps changing)", choices=tuple(DECAY_CLOCKS)),
    },
    "channel": {
        "delta": Field(NUM, _d(ChannelParams, "delta"), "outage rate threshold, bit/s/Hz", _within(0, RATE_MAX, "bit/s/Hz")),
        "nu_p": Field(NUM, _d(ChannelParams, "nu_p"), "path-loss exponent of eq. 6", _gt(0)),
        "r0": Field(NUM, _d(ChannelParams, "r0"), "reference distance, m", _gt(0)),
        "snr0": Field(NUM, _d(ChannelParams, "snr0"), "SNR at the reference distance (linear)", _gt(0)),
        "r_min": Field(NUM, _d(ChannelParams, "r_min"), "minimum preferred spacing, m", _gt(0)),
        "r_x": Field(NUM, _d(ChannelParams, "r_x"), "spacing of worst tolerable outage, m", _gt(0)),
        "nu_s": Field(NUM, _d(ChannelParams, "nu_s"), "shape exponent of eq. 8", _gt(0)),
        "j_scale": Field(NUM, _d(ChannelParams, "j_scale"), "scale factor on J (100 = J in percent, the reading that reproduces Fig. 5; 1 = the printed gains)", _gt(0)),
    },
    "radio": {
        "beacon_hz": Field(NUM, 1000.0, "beacon rate per agent, Hz", _gt(0)),
        "backend": Field(str, "emulated", "the radio: emulated (radios, the paper's outage model and the MACs of radio.mac) or ns3 (ns-3 3.44's 802.11g ad hoc, in lock step; pip install -e \".[ns3]\"; cosim/docs/radio.md)", choices=("emulated", "ns3")),
        "beacon_phase": Field(str, "aligned", "when each agent's beacons start: aligned (all at tick 0) or random (at a tick of its first period drawn from the seed: unsynchronised timers)", choices=("aligned", "random")),
        "outage": Field(str, _d(RadioParams, "outage"), "outage model", choices=OUTAGE_MODELS),
        "doppler_hz": Field(NUM, _d(CorrelatedFading, "doppler_hz"), "Doppler of the correlated fading, Hz", _ge(0)),
        "fading_model": Field(str, _d(CorrelatedFading, "model"), "correlated fading: clarke (correlated in time, "
                              "J0(2 pi f_D tau)) or gauss-markov (a chain per packet, the older model)",
                              choices=FADING_MODELS),
        "extra_loss": Field(NUM, _d(RadioParams, "extra_loss"), "independent extra loss probability", _prob),
        "burst_p_gb": Field(NUM, 0.0, "Gilbert-Elliott P(good->bad) per packet (0 = off)", _prob),
        "burst_p_bg": Field(NUM, _d(GilbertElliott, "p_bg"), "Gilbert-Elliott P(bad->good) per packet", _prob),
        "burst_loss_good": Field(NUM, _d(GilbertElliott, "loss_good"), "loss probability in the good state", _prob),
        "burst_loss_bad": Field(NUM, _d(GilbertElliott, "loss_bad"), "loss probability in the bad state", _prob),
        "preset": Field(str, "none", "named delay preset", choices=PRESETS),
        "delay_kind": Field(str, _d(DelayModel, "kind"), "jitter distribution", choices=DELAY_KINDS),
        "latency_ms": Field(NUM, _d(DelayModel, "latency", 1e3), "fixed latency, ms", _ge(0)),
        "jitter_ms": Field(NUM, _d(DelayModel, "jitter", 1e3), "largest jitter, ms", _ge(0)),
        "jitter_mean_ms": Field(NUM, _d(DelayModel, "jitter_mean", 1e3), "jitter mean (normal, exponential), ms", _ge(0)),
        "jitter_std_ms": Field(NUM, _d(DelayModel, "jitter_std", 1e3), "jitter std (normal), ms", _ge(0)),
        "fifo": Field(bool, _d(RadioParams, "fifo"), "no overtaking on a link"),
        "cutoff": Field(NUM, _d(RadioParams, "cutoff"), "radio range beyond which nothing is delivered, m", _gt(0)),
        "mac.kind": Field(str, "none", "medium access (radios/MAC.md): none (unlimited airtime), csma (802.11 DCF broadcast) or tdma (a superframe of slots)", choices=MAC_KINDS),
        "mac.preset": Field(str, "none", "sets mac.kind and its PHY: wifi-adhoc (csma, 802.11g 6 Mbit/s), wirelesshart (tdma, 802.15.4, 10 ms slots)", choices=("none", *MAC_PRESETS)),
        "mac.phy": Field(str, "auto", "PHY timings (auto: the csma profile's, 802.11g for bianchi; 802.15.4 for tdma)", choices=PHY_NAMES),
        "mac.send_jitter_us": Field(NUM, 0.0, "each frame is offered to the MAC up to this long after its beacon's tick (a draw per frame), us, below sim.dt: beacons off the tick grid, as real stations send (0 = at the tick)", _ge(0)),
        "mac.profile": Field(str, "bianchi", "csma's behaviours by name (radios/MAC.md): bianchi (fixed window, Bianchi's model), 802.11g-adhoc (ns-3's 802.11g ad hoc: long slot, EIFS, the standard's backoff freezing, access at once on an idle medium), 802.11g (the same, short slot), 802.11p (OFDM 10 MHz)", choices=tuple(MAC_PROFILES)),
        "mac.payload_bytes": Field(int, _d(Csma, "payload_bytes"), "a beacon's size on the wire, bytes (MAC and PHY overheads added)", _ge(0)),
        "mac.airtime_us": Field(NUM, 0.0, "a frame's airtime, us (0 = from the PHY and mac.payload_bytes)", _ge(0)),
        "mac.queue_len": Field(int, _d(Csma, "queue_len"), "transmit queue per agent, frames (a beacon offered to a full one is dropped)", _ge(1)),
        "mac.lifetime_ms": Field(NUM, 0.0, "receivers drop a beacon whose MAC delay exceeds this, ms (0 = the MAC's worst case with every agent in sensing range)", _ge(0)),
        "mac.cw": Field(int, 0, "csma contention window: backoff uniform over 0..cw slots (0 = the PHY's CWmin)", _ge(0)),
        "mac.sensing_range": Field(NUM, _d(Csma, "sensing_range"), "csma carrier-sense range, m", _gt(0)),
        "mac.interference_range": Field(NUM, _d(Reception, "interference_range"), "a transmission overlapping a frame interferes within this range of the receiver, m", _gt(0)),
        "mac.capture": Field(bool, False, "capture: a frame survives interference if its SIR reaches mac.capture_db"),
        "mac.capture_db": Field(NUM, 10.0, "SIR threshold of capture, dB", _within(-DB_RANGE, DB_RANGE, "dB")),
        "mac.slot_ms": Field(NUM, _d(Tdma, "slot_s", 1e3), "tdma slot, ms", _gt(0)),
        "mac.tx_offset_ms": Field(NUM, _d(Tdma, "tx_offset_s", 1e3), "tdma: the frame starts this far into its slot, ms", _ge(0)),
        "mac.n_slots": Field(int, 0, "tdma slots per superframe (0 = one per agent, or the schedule's)", _ge(0)),
        "mac.schedule": Field(list, [], "tdma: the agents of each slot [[0], [1, 5], ...] ([] = round robin)", _schedule),
        "reception": Field(str, "outage", "how a frame is received (cosim/docs/radio.md): outage (the paper's Rayleigh outage, the MAC's interference_range and capture) or sinr (log-distance power against the noise floor, the interference of every overlapping frame summed, ns-3's preamble detection; needs mac.kind csma or tdma; radio.outage = rayleigh fades the power, none does not)", choices=RECEPTIONS),
        "propagation.tx_power_dbm": Field(NUM, _d(Propagation, "tx_power_dbm"), "reception = sinr and backend = ns3: transmit power, dBm", _within(-DB_RANGE, DB_RANGE, "dBm")),
        "propagation.ref_loss_db": Field(NUM, _d(Propagation, "ref_loss_db"), "reception = sinr and backend = ns3: path loss at the reference distance, dB", _within(-DB_RANGE, DB_RANGE, "dB")),
        "propagation.exponent": Field(NUM, _d(Propagation, "exponent"), "reception = sinr and backend = ns3: log-distance path-loss exponent", _gt(0)),
        "propagation.ref_distance_m": Field(NUM, _d(Propagation, "ref_distance_m"), "reception = sinr and backend = ns3: reference distance of the path loss, m", _gt(0)),
        "propagation.noise_figure_db": Field(NUM, _d(Propagation, "noise_figure_db"), "reception = sinr and backend = ns3: receiver noise figure, dB (added to k T B at 290 K)", _within(0, DB_RANGE, "dB")),
        "propagation.bandwidth_mhz": Field(NUM, 20.0, "reception = sinr: channel width of the thermal noise, MHz (backend = ns3: 20)", _gt(0)),
        "sinr.detect_db": Field(NUM, _d(Sinr, "detect_db"), "reception = sinr: SNR threshold of preamble detection, dB", _within(-DB_RANGE, DB_RANGE, "dB")),
        "sinr.rssi_min_dbm": Field(NUM, _d(Sinr, "rssi_min_dbm"), "reception = sinr: weakest preamble detected, dBm", _within(-DB_RANGE, DB_RANGE, "dBm")),
        "sinr.decode_db": Field(NUM, _d(Sinr, "decode_db"), "reception = sinr: worst SINR over a frame that decodes it, dB", _within(-DB_RANGE, DB_RANGE, "dB")),
        "sinr.frame_capture": Field(bool, False, "reception = sinr: a later frame sinr.frame_capture_db stronger, within 16 us of the detection, takes the receiver over (ns-3's SimpleFrameCaptureModel; off in ns-3 by default)"),
        "sinr.frame_capture_db": Field(NUM, 5.0, "reception = sinr: margin of frame capture, dB", _within(-DB_RANGE, DB_RANGE, "dB")),
        "shadowing.sigma_db": Field(NUM, 0.0, "log-normal shadowing per link, standard deviation, dB (0 = off)", _within(0, 100, "dB")),
        "shadowing.d_corr": Field(NUM, _d(Shadowing, "d_corr"), "shadowing decorrelation distance (Gudmundson), m", _gt(0)),
        "shadowing.seen": Field(bool, False, "also judge each link against the optimum its seeker can see: J averaged over the dither's swing and the places of the last 2 s (summary estimate_error_seen_*, time series r_star_seen; cosim/docs/outputs.md); some seconds of CPU per run"),
        "snr_step_db": Field(NUM, _d(SnrReport, "step_db"), "received SNR reported in steps of, dB (estimator.kind = snr)", _gt(0)),
        "snr_min_db": Field(NUM, _d(SnrReport, "min_db"), "smallest received SNR reported, dB", _within(-DB_RANGE, DB_RANGE, "dB")),
        "snr_max_db": Field(NUM, _d(SnrReport, "max_db"), "largest received SNR reported, dB", _within(-DB_RANGE, DB_RANGE, "dB")),
    },
    "estimator": {
        "kind": Field(str, _d(EstimatorParams, "kind"), "outage estimator: raw, ewma, window, beta, ewma_time, snr, or user code 'package.module:attribute' / an entry point (cosim/docs/agents.md)", _component(ESTIMATORS)),
        "params": Field(dict, {}, "keyword arguments of a user outage estimator's class (estimator.kind = user code)", _kwargs),
        "alpha": Field(NUM, _d(EstimatorParams, "alpha"), "EWMA gain per sample", _open01),
        "window": Field(int, _d(EstimatorParams, "window"), "sliding window length, samples", _ge(1)),
        "forgetting": Field(NUM, _d(EstimatorParams, "forgetting"), "Beta forgetting factor", _open01),
        "tau": Field(NUM, _d(EstimatorParams, "tau"), "forgetting time constant of ewma_time and snr, s", _gt(0)),
        "memory": Field(str, "configured", "the snr estimator's memory: configured (estimator.tau, every link) or measured (per link, 10 of the coherence times the agent measures from the link's received SNR, within max(50 ms, 10 beacon intervals) and 0.5 s: cosim/docs/model.md section 7)", choices=("configured", "measured")),
    },
    "defence": {
        "arena_m": Field(NUM, _d(Defence, "arena"), "receivers drop beacons reporting |x| or |y| beyond this, m", _gt(0)),
        "time_tolerance_ms": Field(NUM, _d(Defence, "tolerance", 1e3), "slack of the receivers' send-time check, ms", _ge(0)),
        "checksum": Field(bool, _d(Defence, "checksum"), "frames carry a check sequence (a corrupted frame is always caught); off: only plausibility checks"),
    },
    "neighbours": {
        "rule": Field(str, _d(NeighbourParams, "rule"), "neighbour rule", choices=RULES),
        "range": Field(NUM, 0.0, "range of the range rule, m (0 = channel.r_x)", _ge(0)),
        "k": Field(int, _d(NeighbourParams, "k"), "neighbours of the knn rule", _ge(1)),
        "timeout": Field(NUM, _d(NeighbourParams, "timeout"), "a sender not heard for this long is dropped, s", _gt(0)),
        "hold": Field(NUM, _d(NeighbourParams, "hold"), "a neighbour stays one while heard within this, s, its seeker standing still after the timeout (below the timeout: the timeout)", _ge(0)),
        "fade_hold": Field(NUM, _d(NeighbourParams, "fade_hold"), "a neighbour also stays one while heard within this many times the mean length of the silences (beacons missed in a row) it has had, its seeker standing still after the timeout (0 = off; Rayleigh fades: the longest of thousands is about 10 times the mean)", _ge(0)),
        "hold_max": Field(NUM, _d(NeighbourParams, "hold_max"), "the longest that fade_hold holds a silent neighbour, s", _gt(0)),
        "gabriel_keep": Field(NUM, _d(NeighbourParams, "gabriel_keep"), "hysteresis of the gabriel rule: a link alive dies only for a witness inside its circle shrunk to (1 - this) of its radius squared, a link is born only with none inside the circle itself (0 = off; in [0, 1))", lambda x: None if 0.0 <= x < 1.0 else "must be in [0, 1)"),
        "gabriel_birth": Field(NUM, _d(NeighbourParams, "gabriel_birth"), "hysteresis of the gabriel rule at a link's birth: a link is born only with no witness inside its circle grown to (1 + this) of its radius squared (a witness near the circle, whose link would flicker, keeps it unborn; 0 = off; with gabriel_keep a band either side of the circle)", _ge(0)),
        "links": Field(list, [], "explicit links [[i, j], ...] of the fixed rule", _pairs),
        "seek": Field(str, _d(NeighbourParams, "seek"), "the links the seeker runs on: all, or the gabriel or rng "
                                                      "graph of the rule's (the others commanded at their spacing)",
                      choices=SEEKS),
        "seek_age": Field(NUM, _d(NeighbourParams, "seek_age"), "a link is sought only once it has been a neighbour this long since it was born new (its resumed lives counted), s; younger, it is commanded at its spacing and pulls not, as a link outside seek (0 = off: sought from its birth)", _ge(0)),
        "seek_clock": Field(str, _d(NeighbourParams, "seek_clock"), "what seek_age counts: lived, the link's time as a neighbour since it was born new (a life resumed within esc.resume counted); life, its current life only (a link that flickers, born again and again, is not sought)", choices=("lived", "life")),
        "seek_young": Field(str, _d(NeighbourParams, "seek_young"), "a link younger than seek_age: rest, commanded at its spacing (it pulls not, r_hat resting there); hold, pulled to its r_hat (the spacing it was born at, or its estimate resumed) without dither, its seeker not run: the team keeps its cohesion", choices=("rest", "hold")),
    },
    "deploy": {
        "on_agent_loss": Field(str, "stop", "when an agent process dies: stop (partial outputs) or continue without it", choices=("stop", "continue")),
        "timeout_s": Field(NUM, 10.0, "a running process silent this long is lost; every wait of a "
                                      "deployment is a formula of it (see Deployment), s (wall)", _gt(0)),
        "startup_timeout_s": Field(NUM, 120.0, "longest wait for the agent processes to join and be ready, s (wall)", _gt(0)),
        "lookahead_ms": Field(NUM, 0.0, "synchronization window, ms (0 = the smallest packet delay, at least one tick)", _ge(0)),
        "status_interval_s": Field(NUM, 0.1, "simulated time between status and live-state messages, s", _gt(0)),
    },
}


def defaults() -> dict[str, dict[str, Any]]:
    """Every key at its default; a dotted key (``mac.kind``) in its sub-table (``cfg["radio"]["mac"]``)."""
    cfg: dict[str, dict[str, Any]] = {s: {} for s in SCHEMA}
    for s, keys in SCHEMA.items():
        for k, f in keys.items():
            put(cfg, s, k, _copy(f.default))
    return cfg


def subtables(sec: str) -> tuple[str, ...]:
    """The sub-tables of a section (``radio``: ``mac``, ``shadowing``)."""
    return tuple(dict.fromkeys(k.split(".")[0] for k in SCHEMA.get(sec, {}) if "." in k))


def canonical(sec: str, key: str, value: Any) -> str:
    """The schema's name of ``sec.key = value``: a sub-table given a plain value means its
    ``kind`` (``radio.mac = "csma"`` is ``radio.mac.kind = "csma"``)."""
    if key in subtables(sec) and not isinstance(value, dict) and f"{key}.kind" in SCHEMA[sec]:
        return f"{key}.kind"
    return key


def get(cfg: Any, sec: str, key: str) -> Any:
    """``cfg[sec][key]``, a dotted key read in its sub-table."""
    body = cfg[sec]
    *path, last = key.split(".")
    for p in path:
        body = body[p]
    return body[last]


def put(cfg: Any, sec: str, key: str, value: Any) -> None:
    """``cfg[sec][key] = value``, a dotted key written in its sub-table."""
    body = cfg[sec]
    *path, last = key.split(".")
    for p in path:
        body = body.setdefault(p, {})
    body[last] = value


def _copy(x: Any) -> Any:
    if isinstance(x, dict):
        return dict(x)
    return [list(p) if isinstance(p, list) else p for p in x] if isinstance(x, list) else x


def check_value(sec: str, key: str, value: Any, name: str | None = None) -> Any:
    """``value`` checked against the schema (numbers as float); ``name`` is what an
    error calls it (default ``sec.key``)."""
    name = name or f"{sec}.{key}"
    fields = SCHEMA.get(sec)
    if fields is None:
        raise ConfigError(f"unknown section {sec!r} (in key {name} = {value!r}); known: {sorted(SCHEMA)}")
    f = fields.get(key)
    if f is None:
        raise ConfigError(f"unknown key {name!r} (= {value!r}); section {sec!r} has: {sorted(fields)}")
    ok_type = isinstance(value, f.type) and not (isinstance(value, bool) and f.type is not bool)
    if not ok_type:
        want = "a number" if f.type == NUM else getattr(f.type, "__name__", str(f.type))
        raise ConfigError(f"{name} must be {want}, got {value!r}")
    if f.type == NUM:
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{name} must be finite, got {value!r}")
        if out_of_range(value):
            raise ConfigError(f"{name} = {value!r} is out of range: {RANGE}")
    if f.choices is not None and value not in f.choices:
        raise ConfigError(f"{name} must be one of {list(f.choices)}, got {value!r}")
    if f.check is not None:
        err = f.check(value)
        if err:
            raise ConfigError(f"{name} {err}, got {value!r}")
    return value
