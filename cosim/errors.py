"""The package's errors and how its commands and processes end: the bad-input error
(:class:`ConfigError`), one-line messages on stderr and the exit codes. Below every
other part of cosim (``tests/test_imports.py``): the zenoh session, the configuration,
the agent process (:mod:`cosim.deploy.serve`) and the commands share them.

Every error a command reports is one line (``label: message``), never wrapped
whatever the width of the terminal or pipe, so that scripts and logs can grep it;
so are warnings (``label: warning: message``) and notes.

The exit codes, the same for every command:

| code | name | meaning |
| --- | --- | --- |
| 0 | ``OK`` | done |
| 1 | ``FAILED`` | the run ended incomplete for a reason inside the run (a deployment lost an agent process and stopped, a watched run went silent), some sweep runs failed, or the outputs could not be written where asked |
| 2 | ``BAD_INPUT`` | bad input (configuration, flags, paths, environment variables): nothing was run or written |
| 3 | ``MIDDLEWARE`` | a deployment or middleware failure (a zenoh session cannot open, a process did not join or failed, a sweep's scheduler cannot be reached) |
| 130 | ``INTERRUPTED`` | Ctrl-C (SIGINT): what was done is written, marked ``complete: false`` |
| 143 | ``TERMINATED`` | SIGTERM (128 + 15): as for Ctrl-C |
"""

from __future__ import annotations


class ConfigError(ValueError):
    """Bad input (a configuration key, a flag, a path, an environment variable): the
    message names it and the value; the commands exit 2 on it with nothing run."""


OK = 0  #: done
FAILED = 1  #: ended incomplete for a reason inside the run, sweep runs failed, or the outputs could not be written
BAD_INPUT = 2  #: bad configuration, arguments, paths or environment: nothing was run or written
MIDDLEWARE = 3  #: a deployment or middleware failure: a zenoh session cannot open, a process did not join
INTERRUPTED = 130  #: Ctrl-C (SIGINT): what was done is written, marked ``complete: false``
TERMINATED = 143  #: SIGTERM (128 + 15): as for Ctrl-C


def one_line(text: object) -> str:
    """``text`` with every run of whitespace (newlines included) folded to one space."""
    return " ".join(str(text).split())


def _say(label: str, style: str, message: object) -> None:
    from rich.console import Console
    from rich.text import Text

    # soft_wrap: rich never breaks the line (it would where stderr is not a terminal)
    Console(stderr=True, soft_wrap=True, highlight=False).print(
        Text.assemble((f"{label}:", style), " ", one_line(message)))


def error(label: str, message: object) -> None:
    """Print ``label: message`` as one line on stderr (bold red label on a terminal)."""
    _say(label, "bold red", message)


def fail(label: str, message: object, code: int = BAD_INPUT) -> int:
    """:func:`error`, then return ``code`` (default :data:`BAD_INPUT`) for the command to exit with."""
    error(label, message)
    return code


def warning(label: str, message: object) -> None:
    """Print ``label: warning: message`` as one line on stderr (the run goes on)."""
    _say(f"{label}: warning", "bold yellow", message)


def note(label: str, message: object) -> None:
    """Print ``label: note: message`` as one line on stderr (e.g. the estimate of a large run)."""
    _say(f"{label}: note", "bold", message)
