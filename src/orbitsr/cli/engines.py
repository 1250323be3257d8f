"""`orbitsr engines`: which search backends can run here."""

from __future__ import annotations

import click

from orbitsr.cli.app import main
from orbitsr.cli.tables import plain_table


@main.command()
def engines() -> None:
    """List the search engines, whether each can run here, and how to fix it if not.

    Never starts a download: PySR's usability is decided without importing it
    (its import would fetch Julia). Answers without loading any engine.
    """
    from orbitsr.engines import BUILTIN

    rows = []
    for name, info in BUILTIN.items():
        avail = info.availability()
        rows.append([name, "yes" if avail.usable else "no", info.description])
        if not avail.usable:
            rows.append(["", "", f"why not: {avail.reason}; fix: {avail.fix}"])
    click.echo(plain_table("search engines", ["engine", "usable", "what"], rows))
