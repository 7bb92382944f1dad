"""How the commands end (:mod:`cosim.errors`, which the agent processes share): one-line
error messages on stderr and the exit codes."""

from __future__ import annotations

from cosim.errors import (
    BAD_INPUT,
    FAILED,
    INTERRUPTED,
    MIDDLEWARE,
    OK,
    TERMINATED,
    error,
    fail,
    note,
    one_line,
    warning,
)

__all__ = ["BAD_INPUT", "FAILED", "INTERRUPTED", "MIDDLEWARE", "OK", "TERMINATED", "error", "fail", "note",
           "one_line", "warning"]
