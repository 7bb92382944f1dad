"""How the commands end: one-line error messages on stderr and the exit codes.

Every error a command reports is one line (``label: message``), never wrapped
whatever the width of the terminal or pipe, so that scripts and logs can grep it.
"""

from __future__ import annotations

OK = 0  #: done
FAILED = 1  #: some sweep runs failed, or the outputs could not be written where asked (see stderr)
BAD_INPUT = 2  #: bad configuration, arguments or output folder: nothing was run or written
INTERRUPTED = 130  #: Ctrl-C (SIGINT): what was done is written, marked ``complete: false``
TERMINATED = 143  #: SIGTERM (128 + 15): as for Ctrl-C


def one_line(text: object) -> str:
    """``text`` with every run of whitespace (newlines included) folded to one space."""
    return " ".join(str(text).split())


def error(label: str, message: object) -> None:
    """Print ``label: message`` as one line on stderr (bold red label on a terminal)."""
    from rich.console import Console
    from rich.text import Text

    Console(stderr=True, soft_wrap=True, highlight=False).print(
        Text.assemble((f"{label}:", "bold red"), " ", one_line(message)))


def fail(label: str, message: object, code: int = BAD_INPUT) -> int:
    """:func:`error`, then return ``code`` (default :data:`BAD_INPUT`) for the command to exit with."""
    error(label, message)
    return code
