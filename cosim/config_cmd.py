"""``cosim config [CONFIG] [--set ...]``: print the resolved configuration, or every key."""

from __future__ import annotations

import argparse

from cosim import config
from cosim.run_cmd import add_config_arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_config_arguments(p)
    p.add_argument("--keys", action="store_true", help="list every key with its default and meaning")
    p.add_argument("--write-readme", metavar="README", help="refresh the key table of a README in place")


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


def run(args: argparse.Namespace) -> int:
    import sys

    from rich.console import Console

    if args.write_readme:
        from pathlib import Path

        from cosim.io import write_text

        text = Path(args.write_readme).read_text()
        a, b = text.index(START) + len(START), text.index(END)
        write_text(args.write_readme, text[:a] + "\n" + keys_markdown() + "\n" + text[b:])
        return 0
    if args.keys:
        sys.stdout.write(keys_markdown() + "\n")
        return 0
    try:
        cfg = config.load(args.config, args.sets, args.seed)
    except config.ConfigError as e:
        Console(stderr=True).print(f"[bold red]configuration error:[/] {e}")
        return 2
    sys.stdout.write(config.dumps(cfg))
    return 0
