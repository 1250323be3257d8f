"""`orbitsr batch`: many runs (and windows of long runs), tabulated as trends."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from orbitsr import headline
from orbitsr.cli.app import (
    EXIT_PARTIAL,
    REPORT_OPTION,
    Positive,
    _console,
    _write_report,
    json_option,
    main,
)
from orbitsr.cli.tables import name_width, too_wide
from orbitsr.cluster import CONNECT_TIMEOUT_S, probe_scheduler
from orbitsr.exceptions import OrbitsrError

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table


@main.command()
@click.argument("runs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--window",
    "window_s",
    type=Positive(),
    help="Cut each run into windows of this many seconds.",
)
@click.option(
    "--step",
    "step_s",
    type=Positive(),
    help="Seconds between window starts (default: the window, no overlap).",
)
@click.option("--workers", type=click.IntRange(min=1), help="Local processes (default: cores).")
@click.option(
    "--scheduler",
    metavar="ADDRESS",
    help="Run on an existing Dask scheduler, e.g. tcp://10.0.0.5:8786.",
)
@click.option(
    "--connect-timeout",
    "connect_timeout_s",
    type=Positive(),
    default=CONNECT_TIMEOUT_S,
    show_default=True,
    help="Seconds to wait for the --scheduler to answer before giving up.",
)
@click.option(
    "--engine",
    default="embedded",
    show_default=True,
    help="Search backend for every run (`orbitsr engines` lists them).",
)
@json_option("Write every row (schema orbitsr.batch/1).")
@click.option(
    "--csv",
    "csv_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Write the trend table (one row per window and component).",
)
@REPORT_OPTION
def batch(
    runs: tuple[Path, ...],
    window_s: float | None,
    step_s: float | None,
    workers: int | None,
    scheduler: str | None,
    connect_timeout_s: float,
    engine: str,
    json_path: Path | None,
    csv_path: Path | None,
    report_dir: str | None,
) -> None:
    """Discover every run (and every window of a long run) and tabulate the trends.

    Each source's amplitude and phase against time, load, speed and test case.
    Local processes by default; --scheduler sends the same work to a Dask
    distributed cluster (pip install 'orbitsr[distributed]'). A run that fails
    does not stop the others: it is marked in the rows, the others are written,
    one "Error:" line per failure goes to stderr and the exit code is 1 (2 if
    every run failed, and then nothing is written). Long runs are read window
    by window, so memory stays bounded.

    \b
    Examples:
        orbitsr batch runs/*.h5 --csv trends.csv
        orbitsr batch field-24h.h5 --window 600 --workers 2 --json field.json
    """
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    if scheduler:  # one line at once, before the engines load or a run is read
        probe_scheduler(scheduler, connect_timeout_s)
    from orbitsr.batch import batch as run_batch
    from orbitsr.io import open_run, run_length, write_text_atomic
    from orbitsr.search import get_engine

    get_engine(engine)  # an unknown engine fails before any work or output
    columns = (
        TextColumn("discovering"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task("batch", total=None)

        def tick(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        result = run_batch(
            [str(r) for r in runs],
            window_s=window_s,
            step_s=step_s,
            workers=workers,
            scheduler=scheduler,
            connect_timeout_s=connect_timeout_s,
            engine=engine,
            progress=tick,
        )
    good = [r for r in result.rows if not r.get("error")]
    if not good:  # before any output is written: a failed command writes nothing
        raise OrbitsrError(f"every run failed; the first: {result.rows[0]['error']}")
    if json_path is not None:
        result.to_json(json_path)
    trends = result.trends()
    if csv_path is not None:
        write_text_atomic(csv_path, trends.to_csv(index=False))
    from rich.markup import escape

    con = _console()
    con.print(f"[bold]{escape(headline.batch(trends, result.rows))}[/bold]")
    con.print(_trend_table(result.rows, trends, con))
    con.print(f"{len(result.rows)} tasks in {result.seconds:.1f} s ({result.scheduler})")
    if report_dir is not None:
        first = good[0]
        n, rate = run_length(first["run"])
        window = (round(first["start_s"] * rate), min(n, round(first["end_s"] * rate)))
        _write_report(report_dir, open_run(first["run"], window=window), "batch", batch=result)
    if result.failures:
        # partial failure: the others are written and tabulated; each failure on stderr
        for r in result.failures:
            message = " ".join(f"{r['run']} window {r['window']}: {r['error']}".split())
            click.echo(f"Error: {message}", err=True)
        sys.exit(EXIT_PARTIAL)


def _trend_table(rows: list[dict[str, Any]], trends: Any, con: Console) -> Table:
    """One column per component where that fits; else one cell per window that wraps.

    At 80 columns eight component columns cut every name (``carri…``); the
    narrow layout lists ``name amplitude`` pairs and wraps between pairs, so
    names stay whole.
    """
    from rich import box
    from rich.markup import escape
    from rich.table import Table

    title = "component amplitude by window (µm, larger whirl)"
    comps = list(dict.fromkeys(trends["component"])) if len(trends) else []
    labels = [f"{Path(r['run']).name} #{r['window']} ({r['start_s']:g} s)" for r in rows]
    cells = []
    for r in rows:
        got = {}
        for c in comps:
            hit = None if r.get("error") else r["components"].get(c)
            if hit is not None:
                got[c] = f"{max(hit['amplitude_m'], hit['backward_amplitude_m']) * 1e6:.2f}"
        cells.append(got)
    wide = Table(title=title, title_justify="left")
    wide.add_column("run / window", min_width=name_width(Path(r["run"]).name for r in rows))
    for c in comps:
        wide.add_column(escape(c), justify="right", no_wrap=True, min_width=len(c))
    for label, r, got in zip(labels, rows, cells, strict=True):
        failed = "failed" if r.get("error") else ""
        wide.add_row(escape(label), *[got.get(c, failed and "-") for c in comps])
    if not too_wide(wide, con):
        return wide
    narrow = Table(title=title, title_justify="left", box=box.SIMPLE_HEAD, pad_edge=False)
    narrow.add_column("run / window", min_width=name_width(Path(r["run"]).name for r in rows))
    # wraps between "name amplitude" pairs, never inside a name
    narrow.add_column("component amplitude", min_width=name_width(comps) + 8, ratio=1)
    for label, r, got in zip(labels, rows, cells, strict=True):
        pairs = ", ".join(f"{c}\u00a0{v}" for c, v in got.items())
        narrow.add_row(escape(label), "failed" if r.get("error") else escape(pairs))
    return narrow
