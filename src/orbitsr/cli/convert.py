"""`orbitsr convert`: CSV/TSV, MATLAB and TDMS files to run files."""

from __future__ import annotations

from pathlib import Path

import click

from orbitsr.cli.app import (
    Positive,
    _console,
    main,
)
from orbitsr.exceptions import OrbitsrError


@main.command()
@click.argument("source", type=click.Path(path_type=Path))
@click.option(
    "-o", "--output", type=click.Path(dir_okay=False, path_type=Path), help="Run file to write."
)
@click.option(
    "--map",
    "map_path",
    type=click.Path(path_type=Path),
    help="TOML map from run-file paths to the source's channels (see --suggest).",
)
@click.option("--suggest", is_flag=True, help="Print a starting map from the channel names.")
@click.option(
    "--resample",
    "resample_hz",
    type=Positive(),
    metavar="HZ",
    help="Interpolate a non-uniform time column onto a uniform HZ grid.",
)
@click.option("--force", is_flag=True, help="Overwrite OUTPUT if it exists.")
def convert(
    source: Path,
    output: Path | None,
    map_path: Path | None,
    suggest: bool,
    resample_hz: float | None,
    force: bool,
) -> None:
    """Convert SOURCE (CSV/TSV, MATLAB .mat v5 or v7.3, TDMS) to a run file.

    Start with --suggest, which prints a map guessed from the channel names
    (sun_y, SunProxY, LSS_rpm, ...); edit it, then convert with --map. A time
    column that is not uniform is refused with its measured jitter unless
    --resample HZ is given; gaps in it become NaN dropouts.

    \b
    Examples:
        orbitsr convert rig.csv --suggest > rig.map.toml
        orbitsr convert rig.csv --map rig.map.toml -o rig.h5
        orbitsr discover rig.h5
    """
    from rich.markup import escape

    from orbitsr.convert import convert as run_convert
    from orbitsr.convert import load_map
    from orbitsr.io import write_run
    from orbitsr.suggest import suggest_map

    if suggest:
        click.echo(suggest_map(source), nl=False)
        return
    if map_path is None or output is None:
        raise click.UsageError("give --map MAP and -o OUTPUT (or --suggest to start a map)")
    if output.exists() and not force:
        raise OrbitsrError(f"{output} exists; pass --force to overwrite it")
    run, notes = run_convert(source, load_map(map_path), resample_hz=resample_hz, name=str(output))
    write_run(run, output, exclusive=not force)
    con = _console()
    con.print(
        f"wrote [bold]{escape(str(output))}[/bold]: {run.n_samples} samples at "
        f"{run.sample_rate_hz:g} Hz, "
        f"channels {', '.join(run.data)}"
    )
    for note in notes:
        con.print(f"note: {escape(note)}")
