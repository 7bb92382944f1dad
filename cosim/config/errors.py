"""The configuration's one error type, :class:`cosim.errors.ConfigError` (defined below
every layer, so that the zenoh session can raise it too)."""

from __future__ import annotations

from cosim.errors import ConfigError

__all__ = ["ConfigError"]
