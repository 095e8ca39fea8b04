"""Printing for every command: rich on a terminal (plain text when piped), JSON on stdout."""

from __future__ import annotations

import functools
import json
import sys
from typing import Any

from rich.console import Console


@functools.cache
def console() -> Console:
    """The stdout console of tables and text (no colour when stdout is not a terminal)."""
    return Console(highlight=False)


@functools.cache
def error_console() -> Console:
    """The stderr console of warnings and progress."""
    return Console(stderr=True, highlight=False)


def print_json(data: Any) -> None:
    """``data`` as one JSON document on stdout (indented, keys in the order given, UTF-8)."""
    sys.stdout.write(json.dumps(data, indent=2, ensure_ascii=False) + "\n")
    sys.stdout.flush()


def print_text(text: str) -> None:
    """``text`` on stdout as it is (no markup, no wrapping): for machine-read output such as Mermaid."""
    sys.stdout.write(text if text.endswith("\n") else f"{text}\n")
    sys.stdout.flush()
