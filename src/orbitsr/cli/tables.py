"""Terminal tables that keep names and numbers whole, at 80 columns and on a pipe.

Rich shrinks a table wider than the terminal by cutting cells (``carri…``,
``-0.9…``, ``9.51e-…``); here a table that would not fit first loses its
vertical rules (two columns fewer per column), and, if it is still too wide,
is split into several tables side by side in reading order: each repeats the
first (name) column and takes as many of the other columns as fit, with a
note saying it continues. Name columns are given the width of their longest
name so a name may move to the next line but is never cut.
"""

from __future__ import annotations

import copy
import dataclasses
import shutil
import textwrap
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # rich is imported when there is a table to draw, never for --help
    from rich.console import Console, Group
    from rich.table import Table


__all__ = ["fit", "name_width", "plain_table", "too_wide"]


def name_width(names: Iterable[str]) -> int:
    """The width that holds the longest of ``names`` (at least 1)."""
    return max((len(n) for n in names), default=1)


def too_wide(table: Table, console: Console) -> bool:
    """Whether ``table`` needs more columns than ``console`` has."""
    from rich.measure import Measurement

    # measured without the console's limit: Measurement.get clamps to it
    unlimited = console.options.update(max_width=1_000_000)
    return Measurement.get(console, unlimited, table).maximum > console.width


def _part(table: Table, columns: list[int], title: Any) -> Table:
    """A copy of ``table`` with only ``columns`` (indices) and ``title``."""
    part = copy.copy(table)
    part.columns = [
        dataclasses.replace(table.columns[k], _index=j, _cells=list(table.columns[k]._cells))
        for j, k in enumerate(columns)
    ]
    part.rows = list(table.rows)
    part.title = title
    return part


def fit(table: Table, console: Console) -> Table | Group:
    """``table`` as it is if it fits ``console``; else without vertical rules; else split.

    The split keeps column 0 (the row's name) in every part and never cuts a
    cell: a column that fits on no part with the name is given a part of its own.
    """
    from rich import box
    from rich.console import Group

    if not too_wide(table, console):
        return table
    table.box = box.SIMPLE_HEAD
    table.pad_edge = False
    if not too_wide(table, console) or len(table.columns) <= 2:
        return table
    parts: list[list[int]] = []
    current = [0]
    for k in range(1, len(table.columns)):
        trial = _part(table, [*current, k], None)
        if len(current) > 1 and too_wide(trial, console):
            parts.append(current)
            current = [0, k]
        else:
            current.append(k)
    parts.append(current)
    tables = []
    for n, cols in enumerate(parts):
        if n == 0:
            title = table.title
        else:
            title = f"(continued, {n + 1} of {len(parts)}: columns that did not fit beside)"
        tables.append(_part(table, cols, title))
    return Group(*tables)


def plain_table(title: str, headers: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    """A titled table in plain text, for the commands that must answer without rich.

    Every column but the last is as wide as its widest cell (names are never
    cut); the last wraps between words at the terminal's width (80 on a pipe),
    its continuation lines indented under it.
    """
    body = [list(r) for r in rows]
    widths = [max(len(h), *(len(r[k]) for r in body)) for k, h in enumerate(headers[:-1])]
    indent = sum(w + 2 for w in widths)
    room = max(20, shutil.get_terminal_size((80, 24)).columns - indent)

    def line(cells: Sequence[str]) -> list[str]:
        head = "".join(c.ljust(w + 2) for c, w in zip(cells[:-1], widths, strict=True))
        wrapped = textwrap.wrap(cells[-1], room) or [""]
        return [(head + wrapped[0]).rstrip()] + [" " * indent + w for w in wrapped[1:]]

    out = [title, *line(headers), *line(["-" * len(h) for h in headers])]
    for r in body:
        out += line(r)
    return "\n".join(out)
