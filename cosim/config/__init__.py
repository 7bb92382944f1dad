"""Configuration: a TOML file whose defaults are the paper's scenario.

A configuration is a two-level table ``section.key = value`` (plus the top-level
``seed``); the radio's MAC and shadowing are sub-tables of it, ``[radio.mac]`` and
``[radio.shadowing]`` (keys ``radio.mac.kind`` and so on). :data:`SCHEMA` lists every key with its type, default, unit and
range. Values are resolved in this order, later winning: schema defaults, the
named scenario's defaults (:mod:`cosim.config.scenarios`), the radio delay preset,
the file, then ``--set section.key=value`` overrides. :func:`resolve` checks
everything before anything runs and raises :class:`ConfigError` naming the
key and the value, and refuses a run too big for the memory available
(:mod:`cosim.config.budget`); :func:`warnings_for` lists what is allowed but probably
not meant. The resolved table, written back as ``config.toml``, reproduces the
run exactly. :func:`spec` makes of it a typed, frozen :class:`RunSpec`
(:mod:`cosim.config.runspec`), what the layers below read.
"""

from cosim.config.checks import beacon_ticks, sample_ticks, warnings_for, whole_ticks
from cosim.config.errors import ConfigError
from cosim.config.resolve import (
    MEASURED_TUNING,
    dumps,
    flatten,
    load,
    load_file,
    parse_set,
    resolve,
    tuning_defaults,
)
from cosim.config.runspec import RunSpec, TimeGrid, spec
from cosim.config.schema import (
    DELAY_KINDS,
    ESTIMATORS,
    J_SOURCES,
    NUM,
    PRESETS,
    RULES,
    SCENARIOS,
    SCHEMA,
    SEED_LIMIT,
    Field,
    check_value,
    defaults,
)

__all__ = [
    "DELAY_KINDS",
    "ESTIMATORS",
    "J_SOURCES",
    "MEASURED_TUNING",
    "NUM",
    "PRESETS",
    "RULES",
    "SCENARIOS",
    "SCHEMA",
    "SEED_LIMIT",
    "ConfigError",
    "Field",
    "RunSpec",
    "TimeGrid",
    "beacon_ticks",
    "check_value",
    "defaults",
    "dumps",
    "flatten",
    "load",
    "load_file",
    "parse_set",
    "resolve",
    "sample_ticks",
    "spec",
    "tuning_defaults",
    "warnings_for",
    "whole_ticks",
]
