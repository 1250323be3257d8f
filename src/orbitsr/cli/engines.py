"""`orbitsr engines`: which search backends can run here."""

from __future__ import annotations

from rich.markup import escape
from rich.table import Table

from orbitsr.cli.app import (
    _console,
    main,
)


@main.command()
def engines() -> None:
    """List the search engines, whether each can run here, and how to fix it if not.

    Never starts a download: PySR's usability is decided without importing it
    (its import would fetch Julia).
    """
    from orbitsr.search import ENGINES

    table = Table(title="search engines", title_justify="left")
    for col in ("engine", "usable", "what", "why not / fix"):
        table.add_column(col, no_wrap=col in ("engine", "usable"))
    for name, cls in ENGINES.items():
        avail = cls.availability()
        table.add_row(
            name,
            "yes" if avail.usable else "no",
            cls.description,
            "" if avail.usable else escape(f"{avail.reason}; {avail.fix}"),
        )
    _console().print(table)
