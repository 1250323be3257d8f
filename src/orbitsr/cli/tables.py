"""Terminal tables that keep component names whole, at 80 columns and on a pipe.

Rich shrinks a table wider than the terminal by cutting cells (``carri…``);
here a table that would not fit first loses its vertical rules (two columns
fewer per column), and name columns are given the width of their longest
name so a name may move to the next line but is never cut.
"""

from __future__ import annotations

import shutil
import textwrap
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rich.console import Console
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


def fit(table: Table, console: Console) -> Table:
    """``table``, drawn without vertical rules if it is wider than ``console``."""
    from rich import box

    if too_wide(table, console):
        table.box = box.SIMPLE_HEAD
        table.pad_edge = False
    return table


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
