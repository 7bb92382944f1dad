"""Exit codes of every ``cosim`` command, and the one way the CLI prints an error.

| code | name | meaning |
| --- | --- | --- |
| 0 | ``OK`` | done |
| 1 | ``INCOMPLETE`` | the run ended incomplete for a reason inside the run (a deployment lost an agent process and stopped, sweep runs failed, a watched run went silent) |
| 2 | ``BAD_INPUT`` | bad input (configuration, flags, paths, environment variables): nothing was run or written |
| 3 | ``FAILURE`` | a deployment or middleware failure (a zenoh session cannot open, a process did not join) |
| 130 | ``INTERRUPTED`` | interrupted by Ctrl-C (the outputs are written, ``complete: false``) |
| 143 | ``TERMINATED`` | terminated by SIGTERM (the same) |

Errors and warnings are one line each on stderr (:func:`error`, :func:`warning`),
whatever the width of the terminal or whether stderr is one: a message is never
hard-wrapped, so a log or a test reads it whole.
"""

from __future__ import annotations

from enum import IntEnum


class ExitCode(IntEnum):
    """The exit codes of every command (see the module docstring)."""

    OK = 0
    INCOMPLETE = 1
    BAD_INPUT = 2
    FAILURE = 3
    INTERRUPTED = 130
    TERMINATED = 143


def one_line(text: str) -> str:
    """``text`` with every run of whitespace (newlines included) made one space."""
    return " ".join(str(text).split())


def _say(prog: str, kind: str, style: str, message: str) -> None:
    from rich.console import Console
    from rich.markup import escape

    # soft_wrap: rich never inserts line breaks (it would when stderr is not a terminal)
    console = Console(stderr=True, soft_wrap=True, highlight=False)
    console.print(f"[{style}]{escape(prog)}: {kind}:[/] {escape(one_line(message))}")


def error(prog: str, message: str) -> None:
    """Print ``prog: error: message`` as one line on stderr (``prog`` e.g. ``cosim run``)."""
    _say(prog, "error", "bold red", message)


def warning(prog: str, message: str) -> None:
    """Print ``prog: warning: message`` as one line on stderr."""
    _say(prog, "warning", "bold yellow", message)


def note(prog: str, message: str) -> None:
    """Print ``prog: note: message`` as one line on stderr (e.g. the estimate of a large run)."""
    _say(prog, "note", "bold", message)


def fail(prog: str, message: str, code: ExitCode) -> int:
    """:func:`error`, then ``code`` (for ``return fail(...)`` in a command)."""
    error(prog, message)
    return int(code)

