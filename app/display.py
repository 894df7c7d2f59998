"""Showing the behaviour tree while it runs: a rich live view on a terminal, a plain log otherwise."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Mapping
from typing import Any, TextIO

import py_trees
from py_trees.common import Status
from rich.console import Console, Group
from rich.live import Live
from rich.panel import Panel
from rich.table import Table
from rich.text import Text
from rich.tree import Tree

from gws.behaviors.safety import timeout_fired

_STYLE = {
    Status.SUCCESS: ("✔", "green"),
    Status.FAILURE: ("✘", "red"),
    Status.RUNNING: ("●", "yellow"),
    Status.INVALID: ("-", "dim"),
}


def _kind(node: py_trees.behaviour.Behaviour) -> str:
    if isinstance(node, py_trees.composites.Sequence):
        return "[→]"
    if isinstance(node, py_trees.composites.Selector):
        return "[?]"
    if isinstance(node, py_trees.composites.Parallel):
        return "[⇉]"
    if isinstance(node, py_trees.decorators.Decorator):
        return "[^]"
    return ""


def feedback(node: py_trees.behaviour.Behaviour) -> str:
    """What a node's line says: its feedback message, except for a py_trees ``Timeout`` that has not fired,
    whose own messages ("time still ticking ...", "child finished before timeout triggered") say nothing
    of the stage: there the stage's own feedback (its child's) is shown."""
    if isinstance(node, py_trees.decorators.Timeout) and not timeout_fired(node):
        return node.decorated.feedback_message
    return node.feedback_message


def node_label(node: py_trees.behaviour.Behaviour, with_status: bool = True) -> Text:
    mark, style = _STYLE[node.status] if with_status else ("", "")
    text = Text()
    if with_status:
        text.append(f"{mark} ", style=style)
    kind = _kind(node)
    if kind:
        text.append(f"{kind} ", style="cyan")
    text.append(node.name, style="bold" if node.status is Status.RUNNING and with_status else "")
    message = feedback(node) if with_status else ""
    if message:
        text.append(f"  {message}", style="dim")
    return text


def rich_tree(root: py_trees.behaviour.Behaviour, with_status: bool = True) -> Tree:
    """The tree as a rich Tree: one line per node with its kind, status and feedback."""

    def add(parent: Tree, node: py_trees.behaviour.Behaviour) -> None:
        branch = parent.add(node_label(node, with_status))
        for child in node.children:
            add(branch, child)

    top = Tree(node_label(root, with_status))
    for child in root.children:
        add(top, child)
    return top


def format_value(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, tuple | list) and value and all(isinstance(v, float) for v in value):
        return "(" + ", ".join(f"{v:.3f}" for v in value) + ")"
    return str(value)


def values_table(values: Mapping[str, Any]) -> Table:
    table = Table(show_header=False, box=None, pad_edge=False)
    table.add_column(style="cyan")
    table.add_column()
    for k, v in values.items():
        table.add_row(k, format_value(v))
    return table


class NullView:
    """A :class:`TreeView` that draws and logs nothing (``run_episode(quiet=True)``)."""

    def __enter__(self) -> NullView:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def update(self, force: bool = False) -> None:
        return None


class TreeView:
    """Draws the tree after each tick.

    On a terminal: a rich ``Live`` panel with the tree and the blackboard values that matter, refreshed at
    most ``fps`` times per wall-clock second. Otherwise: one plain log line per status change of a node."""

    def __init__(self, root: py_trees.behaviour.Behaviour, values: Callable[[], Mapping[str, Any]],
                 *, live: bool | None = None, stream: TextIO | None = None, fps: float = 10.0,
                 clock: Callable[[], float] | None = None) -> None:
        self.root, self.values = root, values
        self.stream = stream or sys.stdout
        self.live = self.stream.isatty() if live is None else live
        self.period = 1.0 / fps
        self.clock = clock
        self._last = 0.0
        self._status: dict[int, Status] = {}
        self._console = Console(file=self.stream)
        self._live: Live | None = None

    def __enter__(self) -> TreeView:
        if self.live:
            self._live = Live(self._render(), console=self._console, auto_refresh=False, transient=False)
            self._live.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._live is not None:
            self._live.update(self._render(), refresh=True)
            self._live.__exit__(None, None, None)
            self._live = None

    def _render(self) -> Group:
        return Group(Panel(rich_tree(self.root), title="gws behaviour tree", border_style="blue"),
                     Panel(values_table(self.values()), title="blackboard", border_style="blue"))

    def update(self, force: bool = False) -> None:
        if self._live is not None:
            now = time.monotonic()
            if force or now - self._last >= self.period:
                self._last = now
                self._live.update(self._render(), refresh=True)
            return
        for node in self.root.iterate():
            old = self._status.get(id(node), Status.INVALID)
            if node.status is not old:
                self._status[id(node)] = node.status
                if node.children and node.status is Status.RUNNING:
                    continue  # composites going RUNNING add nothing to the log
                stamp = f"[t={self.clock():7.2f}s] " if self.clock else ""
                message = feedback(node)
                msg = f" ({message})" if message else ""
                print(f"{stamp}{node.name}: {old.value} -> {node.status.value}{msg}", file=self.stream)
