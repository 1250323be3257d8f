"""`orbitsr loadshare`: planet load share Kγ from the planet-bearing gauges."""

from __future__ import annotations

from pathlib import Path

import click

from orbitsr import headline
from orbitsr.cli.app import (
    REPORT_OPTION,
    _console,
    _write_report,
    json_option,
    main,
)
from orbitsr.cli.tables import fit


@main.command()
@click.argument("run", type=click.Path(path_type=Path))
@json_option("Also write the result (schema orbitsr.loadshare/1) to this file.")
@REPORT_OPTION
def loadshare(run: Path, json_path: Path | None, report_dir: str | None) -> None:
    """Planet load share Kγ of RUN from its planet-bearing gauges.

    Kγ per bearing as the paper's Eq. 6 defines it (a bearing's gauges over
    the mean of the same row across planets) and ISO 6336-style per planet
    (planet total over the mean planet total); mean, max, min and the 1p
    cycle of each, the upwind/downwind load ratio and the worst planet.

    \b
    Example:
        orbitsr loadshare datasets/grc-rated.h5 --json ls.json
    """
    from rich.markup import escape
    from rich.table import Table

    from orbitsr.io import open_run
    from orbitsr.loadshare import load_share

    loaded = open_run(run)
    result = load_share(loaded)
    doc = result.to_dict()
    if json_path is not None:
        result.to_json(json_path)
    con = _console()
    con.print(f"[bold]{escape(headline.loadshare(doc))}[/bold]")
    table = Table(title=f"load share Kγ of {escape(doc['run'])}", title_justify="left")
    for col in ("planet", "bearing", "mean", "max", "min", "1p amplitude", "1p phase rad"):
        table.add_column(col, justify="left" if col in ("planet", "bearing") else "right")
    for p in doc["planets"]:
        for r in doc["rows"]:
            k = doc["kgamma"][p][r]
            table.add_row(
                escape(p),
                escape(r),
                f"{k['mean']:.4f}",
                f"{k['max']:.4f}",
                f"{k['min']:.4f}",
                f"{k['cyclic_1p']['amplitude']:.4f}",
                f"{k['cyclic_1p']['phase_rad']:+.3f}",
            )
        k = doc["kgamma_planet"][p]
        table.add_row(
            escape(p),
            "[bold]planet (ISO)[/bold]",
            f"{k['mean']:.4f}",
            f"{k['max']:.4f}",
            f"{k['min']:.4f}",
            f"{k['cyclic_1p']['amplitude']:.4f}",
            f"{k['cyclic_1p']['phase_rad']:+.3f}",
        )
    con.print(fit(table, con))
    if doc["upwind_over_downwind"] is not None:
        con.print(f"upwind rows carry {doc['upwind_over_downwind']:.3f}× the downwind rows")
    con.print(f"worst planet: {escape(str(doc['worst_planet']))}")
    if report_dir is not None:
        _write_report(report_dir, loaded, "loadshare", loadshare=result)
