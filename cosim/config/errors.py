"""The configuration's one error type."""

from __future__ import annotations


class ConfigError(ValueError):
    """Bad input (a configuration key, a flag, a path, an environment variable): the
    message names it and the value; the commands exit 2 on it with nothing run."""
