"""`orbitsr laws`: how each source's amplitude depends on the operating point, as equations."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from orbitsr.cli.app import REPORT_OPTION, Positive, _console, _write_report, json_option, main


@main.command()
@click.argument("runs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--vars",
    "variables",
    metavar="NAME[,NAME…]",
    help="Operating variables of the laws, comma-separated: non_torque_load_kN, torque_kNm, "
    "speed_rpm, bending_1p_kNm (default: every one that varies across RUNS).",
)
@click.option(
    "--component",
    "components",
    multiple=True,
    help="Only this component (repeatable), e.g. carrier_1p; default: every one that stands "
    "clear of the noise in some run.",
)
@click.option(
    "--window",
    "window_s",
    type=Positive(),
    metavar="S",
    help="Cut every run into windows of S seconds, each with its own operating point (mean "
    "torque and speed over the window): laws within a long run whose load varies.",
)
@click.option(
    "--max-complexity",
    type=click.IntRange(3, 11),
    default=9,
    show_default=True,
    help="Largest law, in nodes as PySR counts them.",
)
@click.option(
    "--engine",
    type=click.Choice(["embedded", "operon"]),
    default="embedded",
    show_default=True,
    help="Law search: embedded enumerates every law up to --max-complexity; operon lets "
    "Operon's genetic programming propose the forms (refitted and judged the same way).",
)
@json_option("Also write the laws (schema orbitsr.laws/1) to this file.")
@click.option("--all", "show_all", is_flag=True, help="Print every component's Pareto front.")
@REPORT_OPTION
def laws(
    runs: tuple[Path, ...],
    variables: str | None,
    components: tuple[str, ...],
    max_complexity: int,
    engine: str,
    window_s: float | None,
    json_path: Path | None,
    show_all: bool,
    report_dir: str | None,
) -> None:
    """Find how each source of the sun's orbit depends on load, torque and speed.

    RUNS are three or more runs of one gearbox at different operating points
    (the paper's Table 2 cases, say), or with --window one long run whose
    load varies, cut into windows. Each is decomposed into the same
    kinematic lines, every line's phasor with a standard error that holds
    under coloured noise. For every component two fronts are searched: the
    amplitude as every law up to --max-complexity nodes (+ × ÷, square, sqrt,
    abs, exp; constants fitted by weighted least squares), and the complex
    phasor as a linear law in the variables (a fixed runout plus a
    load-proportional bending add as phasors, so their amplitude is the square
    root of a quadratic). One law per component is selected by description
    length, and each front member has its leave-one-run-out prediction error,
    the error to expect at an untested load.

    \b
    Examples:
        orbitsr laws rated.h5 m200kN.h5 p200kN.h5 m100kN.h5 p100kN.h5
        orbitsr laws runs/*.h5 --vars non_torque_load_kN --json laws.json
        orbitsr laws runs/*.h5 --component carrier_1p --all
        orbitsr laws field-ramp.h5 --window 60 --vars torque_kNm
    """
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from orbitsr.io import open_run
    from orbitsr.law import laws as find_laws

    names = None if variables is None else [v.strip() for v in variables.split(",") if v.strip()]
    loaded = [open_run(r) for r in runs]
    _refuse_unusable(loaded, window_s)
    columns = (TextColumn("laws"), BarColumn(), TextColumn("{task.completed}/{task.total}"))
    with Progress(
        *columns, TimeElapsedColumn(), console=Console(stderr=True), transient=True
    ) as bar:
        task = bar.add_task("laws", total=None)
        result = find_laws(
            loaded,
            variables=names,
            engine=engine,
            max_complexity=max_complexity,
            components=list(components) or None,
            window_s=window_s,
            progress=lambda done, total: bar.update(task, completed=done, total=total),
        )
    if json_path is not None:
        result.to_json(json_path)
    _render(result.to_dict(), show_all)
    if report_dir is not None:
        _write_report(report_dir, loaded[0], laws=result)


def _render(doc: dict[str, Any], show_all: bool) -> None:
    from rich.markup import escape
    from rich.table import Table

    from orbitsr.law.names import amplitude_symbol, legend, range_text, symbol

    con = _console()
    names = list(doc["variables"])
    order = _by_operating_point(doc["runs"], names)
    for law in doc["laws"]:
        head = f"[bold]{escape(law['component'])}[/bold] ({law['whirl']} whirl, "
        head += f"{law['frequency_hz']:.4f} Hz)"
        if law["expression"] is None:
            con.print(head + ": no law" + "".join(f"\n  ! {escape(f)}" for f in law["flags"]))
            continue
        amp = amplitude_symbol(law)
        con.print(head)
        con.print(f"  [bold]{escape(amp)} = {escape(law['law_um'])} µm[/bold]")
        con.print(f"  {escape(_constants(law))}")
        sup = "; ".join(range_text(v, *law["support"][v]) for v in names)
        chk = "; ".join(range_text(v, *law["checked_range"][v]) for v in names)
        con.print(f"  supported on {escape(sup)}; checked for poles on {escape(chk)}")
        loo = law["loo_rmse_m"]
        con.print(
            f"  from the {law['quantity']} front; leave-one-run-out error "
            + ("n/a" if loo is None else f"{loo * 1e6:.3g} µm")
            + f"; scatter beyond the runs' SEs s² = {law['variance_factor']:.2f}"
        )
        for flag in law["flags"]:
            con.print(f"  [yellow]! {escape(flag)}[/yellow]")
        rows = [law["data"][i] for i in order]
        measured = ", ".join(
            "/".join(f"{r[v]:.4g}" for v in names)
            + f": {r['amplitude_m'] * 1e6:.2f}±{r['se_m'] * 1e6:.2f}"
            for r in rows
        )
        con.print(f"  measured µm at {escape('/'.join(symbol(v) for v in names))}: {measured}")
        if show_all:
            front = Table(
                title=f"Pareto fronts of {escape(law['component'])}", title_justify="left"
            )
            for col in ("front", "cx", "loss", "score", "MDL", "LOO µm", "law (µm)"):
                front.add_column(col, justify="left" if col in ("front", "law (µm)") else "right")
            for m in law["pareto"]:
                front.add_row(
                    m["quantity"].replace("_m", ""),
                    str(m["complexity"]),
                    f"{m['loss']:.3g}",
                    f"{m['score']:.3f}",
                    "" if m["bic"] is None else f"{m['bic']:.1f}",
                    "" if m["loo_rmse_m"] is None else f"{m['loo_rmse_m'] * 1e6:.3f}",
                    ("★ " if m["selected"] else "") + escape(m.get("law_um") or ""),
                )
            con.print(front)
    con.print(f"[dim]{escape(legend(names))}[/dim]")
    runs = Table(title="runs, by operating point", title_justify="left")
    runs.add_column("run", no_wrap=True)
    for n in names:
        runs.add_column(n, justify="right", no_wrap=True)
    for i in order:
        r = doc["runs"][i]
        runs.add_row(escape(Path(r["run"]).name), *(f"{r[n]:.4g}" for n in names))
    con.print(runs)
    for note in doc["notes"]:
        con.print(f"note: {escape(note)}")


def _by_operating_point(runs: list[dict[str, Any]], names: list[str]) -> list[int]:
    return sorted(range(len(runs)), key=lambda i: tuple(runs[i][n] for n in names))


def _constants(law: dict[str, Any]) -> str:
    """``form a + b·F²: a = 7.991 ± 0.021, b = 5.003e-4 ± 2.1e-6`` (the µm law's)."""
    from orbitsr.law.names import _number

    parts = []
    for p in law["parameters"]:
        name = p.get("letter", p["name"])
        um = 1e6 if p.get("unit") == "m" else 1.0
        parts.append(f"{name} = {_number(p['value'] * um)} ± {_number(p['se'] * um)}")
    return f"{law['form']}: " + ", ".join(parts) + " (constants of the law in µm)"


def _refuse_unusable(runs: list[Any], window_s: float | None) -> None:
    """A stopped shaft or a window longer than a run, refused before any search.

    A stopped run used to empty the whole table (no component stands clear of
    the noise at 0 rpm), and a window longer than every run was ignored.
    """
    from orbitsr.discovery import MIN_RPM
    from orbitsr.exceptions import LawError
    from orbitsr.kinematics import Kinematics

    for run in runs:
        rpm = Kinematics.from_run(run).carrier_rpm
        if not abs(rpm) >= MIN_RPM:
            raise LawError(
                f"{run.name}: the main shaft turns at {rpm:.3g} rpm; a law needs every run "
                f"turning (at least {MIN_RPM} rpm), since a stopped shaft has no orbit "
                "components: leave the run out"
            )
        if window_s is not None and window_s > run.duration_s:
            raise LawError(
                f"{run.name} lasts {run.duration_s:g} s: shorter than the --window of "
                f"{window_s:g} s; give a --window of at most {run.duration_s:g} s"
            )
