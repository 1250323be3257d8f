"""`orbitsr compare`: each source's amplitude against a baseline run (Table 2)."""

from __future__ import annotations

from pathlib import Path

import click

from orbitsr import headline
from orbitsr.cli.app import (
    REPORT_OPTION,
    _console,
    _percent,
    _write_report,
    json_option,
    main,
)
from orbitsr.cli.tables import fit


@main.command()
@click.argument("baseline", type=click.Path(path_type=Path))
@click.argument("runs", nargs=-1, required=True, type=click.Path(path_type=Path))
@json_option("Also write the table (schema orbitsr.compare/1) to this file.")
@click.option(
    "--csv",
    "csv_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Also write the table as CSV (one row per run and component).",
)
@REPORT_OPTION
def compare(
    baseline: Path,
    runs: tuple[Path, ...],
    json_path: Path | None,
    csv_path: Path | None,
    report_dir: str | None,
) -> None:
    """Compare each source's amplitude in RUNS with BASELINE (the paper's Table 2).

    Every run is discovered; every kinematic component any of them holds is
    estimated in all of them (by order of the carrier, so runs at different
    speeds compare), with its % change from the baseline. Runs of another
    gearbox or sample rate are refused.

    \b
    Example:
        orbitsr compare rated.h5 m200kN.h5 p200kN.h5 --csv table2.csv
    """
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from orbitsr.comparison import compare as run_compare
    from orbitsr.io import open_run

    base = open_run(baseline)
    others = [open_run(r) for r in runs]
    with Console(stderr=True).status("discovering and comparing", spinner="dots"):
        result = run_compare(base, others)
    if json_path is not None:
        result.to_json(json_path)
    if csv_path is not None:
        result.to_csv(csv_path)
    doc = result.to_dict()
    con = _console()
    con.print(f"[bold]{escape(headline.comparison(doc))}[/bold]")
    table = Table(
        title=f"amplitude µm (% change from {escape(doc['baseline'])})", title_justify="left"
    )
    table.add_column("component", no_wrap=True)
    for r in doc["runs"]:
        table.add_column(escape(r["label"]), justify="right", no_wrap=True)
    for comp in result.components:
        cells = []
        for r in doc["runs"]:
            c = r["components"][comp]
            pct = "" if r["run"] == doc["baseline"] else f" ({_percent(c['pct_change'])})"
            cells.append(f"{c['amplitude_m'] * 1e6:.2f}{pct}")
        table.add_row(comp, *cells)
    con.print(fit(table, con))
    if report_dir is not None:
        _write_report(report_dir, base, "compare", comparison=result)
