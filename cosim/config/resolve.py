"""Resolving a configuration: schema defaults, the named scenario's defaults, the
tuning the J source selects, the radio delay preset, the file, then ``--set``
overrides (later winning); every value checked, then the whole (see
:mod:`cosim.config.checks`). The resolved table, written back as ``config.toml``
(:func:`dumps`), reproduces the run exactly."""

from __future__ import annotations

import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import tomli_w

from cosim.config import tuning
from cosim.config.checks import cross_checks, external
from cosim.config.errors import ConfigError
from cosim.config.schema import (
    MAC_PRESETS,
    SCHEMA,
    canonical,
    check_value,
    defaults,
    put,
    subtables,
)


def parse_set(item: str) -> tuple[str, str, Any]:
    """Parse ``section.key=value`` (the value is read as TOML, else as a string); a key of
    a sub-table is ``section.table.key`` (``radio.mac.kind=csma``)."""
    if "=" not in item:
        raise ConfigError(f"--set needs section.key=value, got {item!r}")
    lhs, rhs = item.split("=", 1)
    lhs = lhs.strip()
    if lhs == "seed":
        lhs = "run.seed"
    if lhs.count(".") not in (1, 2) or not all(lhs.split(".")):
        raise ConfigError(f"--set needs a key of the form section.key, got {lhs!r}")
    sec, key = lhs.split(".", 1)
    try:
        value = tomllib.loads(f"v = {rhs.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = rhs.strip()
    return sec, canonical(sec, key, value), value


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
                if key in subtables(sec) and isinstance(value, Mapping):  # [radio.mac]
                    for k2, v2 in value.items():
                        out[(sec, f"{key}.{k2}")] = v2
                else:
                    out[(sec, canonical(sec, key, value))] = value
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
        user[(sec, key)] = check_value(sec, key, value)
    for item in overrides:
        sec, key, value = parse_set(item)
        user[(sec, key)] = check_value(sec, key, value)
    if seed is not None:
        user[("run", "seed")] = check_value("run", "seed", seed, name="--seed")

    from cosim.config import budget

    cfg = defaults()
    for (sec, key), value in user.items():
        put(cfg, sec, key, value)
    budget.check(cfg)  # the size first: a scenario's defaults may be n long already (a chain's links)
    cfg = defaults()
    name = user.get(("scenario", "name"), cfg["scenario"]["name"])
    for (sec, key), value in scenarios.defaults_for(name, user).items():
        put(cfg, sec, key, check_value(sec, key, value))
    for (sec, key), value in tuning_defaults(cfg, user).items():
        put(cfg, sec, key, value)
    preset = user.get(("radio", "preset"), cfg["radio"]["preset"])
    for key, value in _preset_values(preset).items():
        cfg["radio"][key] = value
    for key, value in MAC_PRESETS.get(user.get(("radio", "mac.preset"), "none"), {}).items():
        put(cfg, "radio", f"mac.{key}", value)
    for (sec, key), value in user.items():
        put(cfg, sec, key, value)
    budget.check(cfg)  # again, merged: before the positions (and anything n x n) are made
    scenarios.fill_positions(cfg)
    cross_checks(cfg)
    from cosim import faults

    cfg["faults"] = faults.validate((file_table or {}).get("faults", []),  # type: ignore[assignment]
                                    len(cfg["scenario"]["positions"]), cfg["sim"]["duration"])
    external(cfg)  # ids of the scenario's agents, none with a fault
    return cfg


#: the measured tuning before issue 14 (``esc.tuning = "measured-2026"``)
MEASURED_TUNING = tuning.MEASURED_2026


def tuning_defaults(cfg: dict[str, dict[str, Any]], user: dict[tuple[str, str], Any]) -> dict[tuple[str, str], Any]:
    """The defaults that ``esc.tuning`` selects (below the user's own keys):
    :func:`cosim.config.tuning.defaults`."""
    return tuning.defaults(cfg, user)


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


def dumps(cfg: Mapping[str, Any]) -> str:
    """The resolved configuration as TOML (``resolve(tomllib.loads(dumps(c))) == c``)."""
    out: dict[str, Any] = {s: dict(body) for s, body in cfg.items() if s != "faults"}
    if cfg.get("faults"):
        out["faults"] = [dict(f) for f in cfg["faults"]]
    return tomli_w.dumps(out)


def load(path: str | Path | None, overrides: Iterable[str] = (), seed: int | None = None) -> dict[str, dict[str, Any]]:
    table = load_file(path) if path is not None else {}
    return resolve(table, overrides, seed)
