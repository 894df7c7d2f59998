"""The commands' rich consoles: wrapped for a person on a terminal, one line per message everywhere else.

Off a terminal (a pipe, a log file, CI) rich would still wrap at 80 columns, so one error became three or four
lines that grep and log parsers cut apart; there every message stays on one line however long it is."""

from __future__ import annotations

from rich.console import Console


def make_console(*, stderr: bool = False) -> Console:
    """A console on stdout that wraps only on a terminal, or on stderr (errors: one line each, always)."""
    console = Console(stderr=stderr)
    console.soft_wrap = stderr or not console.is_terminal
    return console
