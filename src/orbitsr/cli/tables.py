"""Terminal tables that keep component names whole, at 80 columns and on a pipe.

Rich shrinks a table wider than the terminal by cutting cells (``carri…``);
here a table that would not fit first loses its vertical rules (two columns
fewer per column), and name columns are given the width of their longest
name so a name may move to the next line but is never cut.
"""

from __future__ import annotations

from collections.abc import Iterable

from rich import box
from rich.console import Console
from rich.measure import Measurement
from rich.table import Table

__all__ = ["fit", "name_width", "too_wide"]


def name_width(names: Iterable[str]) -> int:
    """The width that holds the longest of ``names`` (at least 1)."""
    return max((len(n) for n in names), default=1)


def too_wide(table: Table, console: Console) -> bool:
    """Whether ``table`` needs more columns than ``console`` has."""
    # measured without the console's limit: Measurement.get clamps to it
    unlimited = console.options.update(max_width=1_000_000)
    return Measurement.get(console, unlimited, table).maximum > console.width


def fit(table: Table, console: Console) -> Table:
    """``table``, drawn without vertical rules if it is wider than ``console``."""
    if too_wide(table, console):
        table.box = box.SIMPLE_HEAD
        table.pad_edge = False
    return table
