"""Configuration: a TOML file whose defaults are the paper's scenario.

A configuration is a two-level table ``section.key = value`` (plus the top-level
``seed``). :data:`SCHEMA` lists every key with its type, default, unit and
range. Values are resolved in this order, later winning: schema defaults, the
named scenario's defaults (:mod:`cosim.config.scenarios`), the radio delay preset,
the file, then ``--set section.key=value`` overrides. :func:`resolve` checks
everything before anything runs and raises :class:`ConfigError` naming the
key and the value, and refuses a run too big for the memory available
(:mod:`cosim.config.budget`); :func:`warnings_for` lists what is allowed but probably
not meant. The resolved table, written back as ``config.toml``, reproduces the
run exactly.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tomli_w


class ConfigError(ValueError):
    """Bad input (a configuration key, a flag, a path, an environment variable): the
    message names it and the value; the commands exit 2 on it with nothing run."""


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


def _open01(x: float) -> str | None:
    return None if 0.0 < x < 1.0 else "must be in (0, 1)"


def _points(x: list[Any]) -> str | None:
    for p in x:
        if not (isinstance(p, list) and len(p) == 2 and all(_is_num(c) for c in p)):
            return "must be a list of [x, y] pairs of numbers (m)"
        if not all(math.isfinite(c) for c in p):
            return "must hold finite coordinates"
    return None


def _pairs(x: list[Any]) -> str | None:
    for p in x:
        if not (isinstance(p, list) and len(p) == 2 and all(isinstance(c, int) and not isinstance(c, bool) for c in p)):
            return "must be a list of [i, j] pairs of agent indices"
    return None


def _is_num(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


NUM = (int, float)
SEED_LIMIT = 2**63  #: seeds are in [0, 2**63) (the radio's counter-based draws, radios.Radio)
SCENARIOS = ("paper", "chain", "grid", "custom")
J_SOURCES = ("model", "oracle", "packets")
RULES = ("range", "knn", "gabriel", "fixed")
ESTIMATORS = ("raw", "ewma", "window", "beta")
PRESETS = ("none", "ideal", "wirelesshart", "wifi-adhoc")
DELAY_KINDS = ("constant", "uniform", "normal", "exponential")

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
        "positions": Field(list, [], "explicit initial positions [[x, y], ...], m", _points),
    },
    "sim": {
        "duration": Field(NUM, 30.0, "simulated horizon, s", _gt(0)),
        "dt": Field(NUM, 1e-3, "control tick, s", _gt(0)),
        "sample_interval": Field(NUM, 0.01, "time-series sampling interval, s", _gt(0)),
        "transport": Field(str, "inproc", "packet transport", choices=("inproc", "zenoh")),
    },
    "control": {
        "mu": Field(NUM, 50.0, "cooperative control gain mu, 1/s", _gt(0)),
        "extrapolate": Field(bool, False, "extrapolate neighbour positions by their reported velocity"),
    },
    "esc": {
        "j_source": Field(str, "model", "where J comes from", choices=J_SOURCES),
        "tuning": Field(str, "auto", "default gains: paper (printed), measured (for J at the true spacing), auto (paper for model, measured otherwise)", choices=("auto", "paper", "measured")),
        "omega0": Field(NUM, 400.0, "dither frequency, rad/s", _gt(0)),
        "a": Field(NUM, 0.5, "dither amplitude, m", _ge(0)),
        "k": Field(NUM, 55.0, "integrator gain k", _gt(0)),
        "omega_l": Field(NUM, 4.0, "low-pass corner of the gradient filter, rad/s", _gt(0)),
        "omega_h": Field(NUM, 25.0, "corner of the mean (eta) filter, rad/s", _gt(0)),
        "rhat_min": Field(NUM, 1.0, "lower bound of r_hat (anti-windup), m", _gt(0)),
        "rhat_max": Field(NUM, 450.0, "upper bound of r_hat (anti-windup), m", _gt(0)),
        "variant": Field(str, "classic", "extremum seeker (classic = eq. 11)", choices=("classic", "newton", "regress")),
        "phase": Field(NUM, 0.0, "demodulation lag phi, rad", _ge(0)),
        "phase_auto": Field(bool, False, "demodulation lag from the inner loop, atan(w / (2 mu / (1 + |N_i|))), less the washout lead atan(omega_h / w)"),
        "freq_spread": Field(NUM, 0.0, "per-link dither frequencies within omega0 (1 +- spread)", lambda x: None if 0 <= x < 1 else "must be in [0, 1)"),
        "k_newton": Field(NUM, 1.0, "Newton variant's rate, 1/s", _gt(0)),
        "h_min": Field(NUM, 1e-3, "smallest |Hessian| of the Newton step, J/m^2", _gt(0)),
        "rate_max": Field(NUM, 50.0, "largest |r_hat'|, m/s", _gt(0)),
        "track": Field(NUM, 0.0, "tracking anti-windup gain towards the measured spacing, 1/s (0 = off)", _ge(0)),
        "band": Field(NUM, 5.0, "tracking anti-windup dead band, m", _ge(0)),
        "k_decay": Field(NUM, 0.0, "gains fall as 1/(1 + age/k_decay), s (0 = constant)", _ge(0)),
        "birth_clamp": Field(bool, False, "a link born outside [channel.r_min, channel.r_x] starts with r_hat clamped into it, not at its spacing (SPEC 2.3): its seeker does not start in J's flat tails"),
        "decay_clock": Field(str, "life", "what the age of k_decay counts: the link's life, or only its time near the optimum (settled: the sign of its gradient estimate keeps changing)", choices=("life", "settled")),
    },
    "channel": {
        "delta": Field(NUM, 2.0, "outage rate threshold, bit/s/Hz", _ge(0)),
        "nu_p": Field(NUM, 3.0, "path-loss exponent of eq. 6", _gt(0)),
        "r0": Field(NUM, 1.0, "reference distance, m", _gt(0)),
        "snr0": Field(NUM, 1e7, "SNR at the reference distance (linear)", _gt(0)),
        "r_min": Field(NUM, 50.0, "minimum preferred spacing, m", _gt(0)),
        "r_x": Field(NUM, 150.0, "spacing of worst tolerable outage, m", _gt(0)),
        "nu_s": Field(NUM, 4.0, "shape exponent of eq. 8", _gt(0)),
        "j_scale": Field(NUM, 100.0, "scale factor on J (100 = J in percent, the reading that reproduces Fig. 5; 1 = the printed gains)", _gt(0)),
    },
    "radio": {
        "beacon_hz": Field(NUM, 1000.0, "beacon rate per agent, Hz", _gt(0)),
        "outage": Field(str, "rayleigh", "outage model", choices=("rayleigh", "correlated", "none")),
        "doppler_hz": Field(NUM, 8.0, "Doppler of the correlated fading, Hz", _ge(0)),
        "extra_loss": Field(NUM, 0.0, "independent extra loss probability", _prob),
        "burst_p_gb": Field(NUM, 0.0, "Gilbert-Elliott P(good->bad) per packet (0 = off)", _prob),
        "burst_p_bg": Field(NUM, 0.1, "Gilbert-Elliott P(bad->good) per packet", _prob),
        "burst_loss_good": Field(NUM, 0.0, "loss probability in the good state", _prob),
        "burst_loss_bad": Field(NUM, 1.0, "loss probability in the bad state", _prob),
        "preset": Field(str, "none", "named delay preset", choices=PRESETS),
        "delay_kind": Field(str, "constant", "jitter distribution", choices=DELAY_KINDS),
        "latency_ms": Field(NUM, 0.0, "fixed latency, ms", _ge(0)),
        "jitter_ms": Field(NUM, 0.0, "largest jitter, ms", _ge(0)),
        "jitter_mean_ms": Field(NUM, 0.0, "jitter mean (normal, exponential), ms", _ge(0)),
        "jitter_std_ms": Field(NUM, 0.0, "jitter std (normal), ms", _ge(0)),
        "fifo": Field(bool, True, "no overtaking on a link"),
        "cutoff": Field(NUM, 450.0, "radio range beyond which nothing is delivered, m", _gt(0)),
    },
    "estimator": {
        "kind": Field(str, "ewma", "outage estimator", choices=ESTIMATORS),
        "alpha": Field(NUM, 0.05, "EWMA gain per sample", _open01),
        "window": Field(int, 50, "sliding window length, samples", _ge(1)),
        "forgetting": Field(NUM, 0.95, "Beta forgetting factor", _open01),
    },
    "defence": {
        "arena_m": Field(NUM, 1e5, "receivers drop beacons reporting |x| or |y| beyond this, m", _gt(0)),
        "time_tolerance_ms": Field(NUM, 1.0, "slack of the receivers' send-time check, ms", _ge(0)),
        "checksum": Field(bool, True, "frames carry a check sequence (a corrupted frame is always caught); off: only plausibility checks"),
    },
    "neighbours": {
        "rule": Field(str, "range", "neighbour rule", choices=RULES),
        "range": Field(NUM, 0.0, "range of the range rule, m (0 = channel.r_x)", _ge(0)),
        "k": Field(int, 3, "neighbours of the knn rule", _ge(1)),
        "timeout": Field(NUM, 0.1, "a sender not heard for this long is dropped, s", _gt(0)),
        "links": Field(list, [], "explicit links [[i, j], ...] of the fixed rule", _pairs),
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
    return {s: {k: _copy(f.default) for k, f in keys.items()} for s, keys in SCHEMA.items()}


def _copy(x: Any) -> Any:
    return [list(p) if isinstance(p, list) else p for p in x] if isinstance(x, list) else x


def _check_value(sec: str, key: str, value: Any, name: str | None = None) -> Any:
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
    if f.choices is not None and value not in f.choices:
        raise ConfigError(f"{name} must be one of {list(f.choices)}, got {value!r}")
    if f.check is not None:
        err = f.check(value)
        if err:
            raise ConfigError(f"{name} {err}, got {value!r}")
    return value


def parse_set(item: str) -> tuple[str, str, Any]:
    """Parse ``section.key=value`` (the value is read as TOML, else as a string)."""
    if "=" not in item:
        raise ConfigError(f"--set needs section.key=value, got {item!r}")
    lhs, rhs = item.split("=", 1)
    lhs = lhs.strip()
    if lhs == "seed":
        lhs = "run.seed"
    if lhs.count(".") != 1:
        raise ConfigError(f"--set needs a key of the form section.key, got {lhs!r}")
    sec, key = lhs.split(".")
    try:
        value = tomllib.loads(f"v = {rhs.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = rhs.strip()
    return sec, key, value


def flatten(table: Mapping[str, Any]) -> dict[tuple[str, str], Any]:
    """``{section: {key: v}}`` (and top-level ``seed``) -> ``{(section, key): v}``."""
    out: dict[tuple[str, str], Any] = {}
    for sec, body in table.items():
        if sec == "seed":
            out[("run", "seed")] = body
        elif sec in ("sweep", "faults"):
            continue  # read by the runners that own them
        elif isinstance(body, Mapping):
            for key, value in body.items():
                out[(sec, key)] = value
        elif sec in SCHEMA:
            raise ConfigError(f"{sec} must be a table ([{sec}]) of keys, got {body!r}")
        else:
            raise ConfigError(f"unknown top-level key {sec!r} (= {body!r}); expected tables {sorted(SCHEMA)}")
    return out


def load_file(path: str | Path) -> dict[str, Any]:
    """The table of a TOML file; :class:`ConfigError` if it cannot be read or parsed."""
    p = Path(path)
    try:
        with p.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"configuration file not found: {str(p)!r}") from None
    except IsADirectoryError:
        raise ConfigError(f"configuration file {str(p)!r} is a directory, not a TOML file") from None
    except UnicodeDecodeError:
        raise ConfigError(f"configuration file {str(p)!r} is not text (UTF-8 TOML): a binary file?") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"configuration file {str(p)!r} is not valid TOML: {e}") from None
    except OSError as e:
        raise ConfigError(f"configuration file {str(p)!r} cannot be read: {e.strerror or e}") from None


def resolve(
    file_table: Mapping[str, Any] | None = None,
    overrides: Iterable[str] = (),
    seed: int | None = None,
) -> dict[str, dict[str, Any]]:
    """Resolve and validate a configuration; see the module docstring."""
    from cosim.config import scenarios

    user: dict[tuple[str, str], Any] = {}
    for (sec, key), value in flatten(file_table or {}).items():
        user[(sec, key)] = _check_value(sec, key, value)
    for item in overrides:
        sec, key, value = parse_set(item)
        user[(sec, key)] = _check_value(sec, key, value)
    if seed is not None:
        user[("run", "seed")] = _check_value("run", "seed", seed, name="--seed")

    from cosim.config import budget

    cfg = defaults()
    for (sec, key), value in user.items():
        cfg[sec][key] = value
    budget.check(cfg)  # the size first: a scenario's defaults may be n long already (a chain's links)
    cfg = defaults()
    name = user.get(("scenario", "name"), cfg["scenario"]["name"])
    for (sec, key), value in scenarios.defaults_for(name, user).items():
        cfg[sec][key] = _check_value(sec, key, value)
    for (sec, key), value in tuning_defaults(cfg, user).items():
        cfg[sec][key] = value
    preset = user.get(("radio", "preset"), cfg["radio"]["preset"])
    for key, value in _preset_values(preset).items():
        cfg["radio"][key] = value
    for (sec, key), value in user.items():
        cfg[sec][key] = value
    budget.check(cfg)  # again, merged: before the positions (and anything n x n) are made
    scenarios.fill_positions(cfg)
    _cross_checks(cfg)
    from cosim.config import faults

    cfg["faults"] = faults.validate((file_table or {}).get("faults", []),  # type: ignore[assignment]
                                    len(cfg["scenario"]["positions"]), cfg["sim"]["duration"])
    return cfg


#: default gains for J measured at the true spacing (J source oracle or packets). The
#: paper's dither (400 rad/s) is ~20x faster than the formation loop, so it barely
#: reaches the spacing: dither at 10 rad/s with 2 m (3 m for packets), demodulate with the inner loop's
#: lag, give each link its own frequency, tie r_hat to the measured spacing (track),
#: and, for noisy J from packets, let the gain fall over a link's life.
#: See experiments/measured_esc/.
MEASURED_TUNING: dict[str, dict[str, Any]] = {
    "oracle": {"omega0": 10.0, "a": 2.0, "phase_auto": True, "freq_spread": 0.3,
               "track": 0.5, "band": 0.0, "k": 55.0, "k_decay": 0.0},
    "packets": {"omega0": 10.0, "a": 3.0, "phase_auto": True, "freq_spread": 0.3,
                "track": 0.5, "band": 0.0, "k": 10.0, "k_decay": 5.0},
}


def tuning_defaults(cfg: dict[str, dict[str, Any]], user: dict[tuple[str, str], Any]) -> dict[tuple[str, str], Any]:
    """The esc defaults that ``esc.tuning`` selects (below the user's own keys)."""
    src = user.get(("esc", "j_source"), cfg["esc"]["j_source"])
    tuning = user.get(("esc", "tuning"), cfg["esc"]["tuning"])
    if tuning == "paper" or (tuning == "auto" and src == "model"):
        return {}
    values = MEASURED_TUNING["oracle" if src == "model" else src]
    return {("esc", k): v for k, v in values.items()}


def _preset_values(name: str) -> dict[str, Any]:
    if name in ("none",):
        return {}
    from radios.delay import preset

    d = preset(name)
    return {
        "delay_kind": d.kind,
        "latency_ms": d.latency * 1e3,
        "jitter_ms": d.jitter * 1e3,
        "jitter_mean_ms": d.jitter_mean * 1e3,
        "jitter_std_ms": d.jitter_std * 1e3,
    }


def _cross_checks(cfg: dict[str, dict[str, Any]]) -> None:
    sim, esc, radio = cfg["sim"], cfg["esc"], cfg["radio"]
    pos = cfg["scenario"]["positions"]
    if len(pos) < 2:
        raise ConfigError(f"scenario.positions must hold at least two agents, got {len(pos)}")
    seen: dict[tuple[float, float], int] = {}
    for i, p in enumerate(pos):
        key = (float(p[0]), float(p[1]))
        if key in seen:
            raise ConfigError(
                f"scenario.positions has duplicate positions: agents {seen[key]} and {i} at {list(key)}"
            )
        seen[key] = i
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
    if radio["delay_kind"] == "normal" and radio["jitter_ms"] > 0 and radio["jitter_std_ms"] <= 0:
        raise ConfigError(f"radio.jitter_std_ms must be > 0 for a normal jitter, got {radio['jitter_std_ms']!r}")
    if radio["delay_kind"] == "exponential" and radio["jitter_ms"] > 0 and radio["jitter_mean_ms"] <= 0:
        raise ConfigError(f"radio.jitter_mean_ms must be > 0 for an exponential jitter, got {radio['jitter_mean_ms']!r}")


def whole_ticks(seconds: float, dt: float, what: str) -> int:
    """``seconds`` as a whole number (>= 1) of ticks of ``dt`` s, or :class:`ConfigError`
    saying that ``what`` (the key and its value) is not one."""
    ticks = seconds / dt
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
    from cosim.config import faults

    out = faults.warnings_for(cfg.get("faults", []), cfg["sim"]["duration"])
    arena = cfg["defence"]["arena_m"]
    outside = [i for i, p in enumerate(cfg["scenario"]["positions"]) if max(abs(p[0]), abs(p[1])) > arena]
    if outside:
        first = cfg["scenario"]["positions"][outside[0]]
        out.append(f"{len(outside)} agent(s) start outside defence.arena_m = {arena!r} m (agent {outside[0]} "
                   f"at {list(first)}"
                   + (f"; all: {outside}" if 1 < len(outside) <= 20 else "")
                   + "): every receiver drops their beacons as out of range")
    ch = cfg["channel"]
    if ch["r_min"] >= ch["r_x"]:
        from radios import ChannelParams

        out.append(f"channel.r_min = {ch['r_min']!r} m >= channel.r_x = {ch['r_x']!r} m: J's maximum then "
                   f"falls below r_min (r* = {ChannelParams(**ch).r_star:.4g} m)")
    return out


def dumps(cfg: Mapping[str, Any]) -> str:
    """The resolved configuration as TOML (``resolve(tomllib.loads(dumps(c))) == c``)."""
    out: dict[str, Any] = {s: dict(body) for s, body in cfg.items() if s != "faults"}
    if cfg.get("faults"):
        out["faults"] = [dict(f) for f in cfg["faults"]]
    return tomli_w.dumps(out)


def load(path: str | Path | None, overrides: Iterable[str] = (), seed: int | None = None) -> dict[str, dict[str, Any]]:
    table = load_file(path) if path is not None else {}
    return resolve(table, overrides, seed)
