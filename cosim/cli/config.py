"""``cosim config [CONFIG] [--set ...]``: print the resolved configuration, or every key."""

from __future__ import annotations

import argparse

from cosim import config
from cosim.cli.run import add_config_arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_config_arguments(p)
    p.add_argument("--keys", action="store_true", help="list every key with its default and meaning")
    p.add_argument("--write-readme", metavar="README", help="refresh the key table of a markdown file (cosim/docs/configuration.md) in place")


START, END = "<!-- keys:start -->", "<!-- keys:end -->"


def keys_markdown() -> str:
    """The configuration reference as a markdown table (also in the README)."""
    lines = ["| key | default | meaning |", "| --- | --- | --- |"]
    for sec, fields in config.SCHEMA.items():
        for key, f in fields.items():
            default = f.default if not isinstance(f.default, str) else f'"{f.default}"'
            extra = f" (one of {', '.join(f.choices)})" if f.choices else ""
            lines.append(f"| `{sec}.{key}` | `{default}` | {f.help}{extra} |")
    return "\n".join(lines)


def write_readme(path: str) -> None:
    """Replace the key table between the markers of ``path`` (a README) with
    :func:`keys_markdown`; :class:`~cosim.config.ConfigError` if it cannot."""
    from pathlib import Path

    from cosim.outputs.io import write_text

    flag = f"--write-readme {path!r}"
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise config.ConfigError(f"{flag}: no such file") from None
    except IsADirectoryError:
        raise config.ConfigError(f"{flag}: a directory, not a README") from None
    except UnicodeDecodeError:
        raise config.ConfigError(f"{flag}: not a UTF-8 text file") from None
    except OSError as e:
        raise config.ConfigError(f"{flag}: cannot be read: {e.strerror or e}") from None
    a, b = text.find(START), text.find(END)
    if a < 0 or b < a:
        raise config.ConfigError(f"{flag} has no {START} ... {END} markers (in that order) around the key "
                                 f"table: add them where the table goes")
    write_text(path, text[:a + len(START)] + "\n" + keys_markdown() + "\n" + text[b:])


def run(args: argparse.Namespace) -> int:
    import sys

    from cosim.cli.run import announce, load_config

    if args.write_readme:
        write_readme(args.write_readme)
        return 0
    if args.keys:
        sys.stdout.write(keys_markdown() + "\n")
        return 0
    cfg = load_config(args)
    announce(args, cfg)
    sys.stdout.write(config.dumps(cfg))
    return 0
