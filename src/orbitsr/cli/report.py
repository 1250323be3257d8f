"""`orbitsr report`: the full self-contained HTML report of a run."""

from __future__ import annotations

from pathlib import Path

import click

from orbitsr.cli.app import (
    _write_report,
    main,
)


@main.command()
@click.argument("run", type=click.Path(path_type=Path))
@click.option(
    "-o",
    "--output",
    "report_dir",
    default="",
    metavar="DIR",
    help="Folder of report.html and of index.html, which links every report in it "
    "(default: reports/<run name>).",
)
@click.option("--engine", default="embedded", show_default=True, help="Search backend.")
@click.option(
    "--seed",
    type=click.IntRange(min=0),
    default=0,
    show_default=True,
    help="Seed of stochastic engines (the embedded engine is deterministic).",
)
@click.option(
    "--against",
    multiple=True,
    type=click.Path(path_type=Path),
    help="Runs to compare with RUN as the baseline (Table 2); repeat for several.",
)
def report(run: Path, report_dir: str, engine: str, seed: int, against: tuple[Path, ...]) -> None:
    """Write the full HTML report of RUN: discovery, load share, test cases.

    One self-contained file, DIR/report.html (figures and styles inlined, no
    network request), that opens from a USB stick; DIR/index.html links it and
    every other report in DIR (discover.html, gap.html, ...). Load share is
    included when RUN has bearing gauges, the test-case comparison when
    --against runs are given.

    \b
    Example:
        orbitsr report datasets/grc-rated.h5 -o reports/rated
    """
    from rich.console import Console

    from orbitsr.comparison import compare as run_compare
    from orbitsr.discovery import discover as run_discovery
    from orbitsr.io import open_run
    from orbitsr.loadshare import load_share

    loaded = open_run(run)
    others = [open_run(r) for r in against]
    from rich.markup import escape

    with Console(stderr=True).status(f"discovering {escape(str(run))}", spinner="dots"):
        found = run_discovery(loaded, engine=engine, seed=seed)
        shares = load_share(loaded) if "/planet_bearing/tangential" in loaded else None
        table = run_compare(loaded, others) if others else None
    # named explicitly: without gauges or --against only discovery= is given, and
    # the derived name would be discover.html, the file of `orbitsr discover`
    _write_report(
        report_dir,
        loaded,
        "report",
        discovery=found,
        loadshare=shares,
        comparison=table,
        seed=seed,
    )
