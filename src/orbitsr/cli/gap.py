"""`orbitsr gap`: where a simulation departs from a measurement, and why."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from orbitsr.cli.app import (
    REPORT_OPTION,
    _console,
    _um,
    _write_report,
    json_option,
    main,
)
from orbitsr.io import open_run
from orbitsr.repeats import refuse_repeated_pairs


@main.command()
@click.argument("measured", type=click.Path(path_type=Path))
@click.argument("simulated", type=click.Path(path_type=Path))
@click.option(
    "--heldout",
    nargs=2,
    multiple=True,
    type=click.Path(path_type=Path),
    metavar="MEASURED2 SIMULATED2",
    help="A pair at another operating point (load, speed) on which the causes fitted on "
    "the training pair are judged. Repeat it for several.",
)
@click.option(
    "--train",
    "train_extra",
    nargs=2,
    multiple=True,
    type=click.Path(path_type=Path),
    metavar="MEASURED SIMULATED",
    help="A further training pair, fitted together with the first (repeatable).",
)
@json_option("Also write the diagnosis (schema orbitsr.gap/2) to this file.")
@click.option("--all", "show_all", is_flag=True, help="Show every line and cause, not the top.")
@REPORT_OPTION
def gap(
    measured: Path,
    simulated: Path,
    heldout: tuple[tuple[Path, Path], ...],
    train_extra: tuple[tuple[Path, Path], ...],
    json_path: Path | None,
    show_all: bool,
    report_dir: str | None,
) -> None:
    """Where SIMULATED departs from MEASURED, which cause, how far the gap shrinks.

    Both runs (and every --heldout pair) are decomposed into the same kinematic
    lines, each with a standard error that holds under coloured noise. Causes
    of four kinds are fitted on the training pair and judged on the held-out
    pairs: an angle offset (the model's shaft angle or start time), a
    parameter error (an effect the model has, mis-sized), a missing effect
    (carrier runout, gravity, structural flexibility, main-shaft bending, gear
    coupling, sun spline, planet runout, mesh variation, planet position
    error, row asymmetry, each with its scaling with the operating point) and
    spurious model lines (an under-damped model's 4p/6p). The held-out orbit
    gap is given in µm before and after the recommended causes, beside the
    noise floor and the naive phasor-difference baseline.

    The simulated run must start at the same shaft position as the measured
    one, as a model driven by the measured loads does. Without --heldout both
    runs are split in time, and causes that scale with the operating point
    cannot be told apart: give a pair at another load or speed.

    \b
    Examples:
        orbitsr gap rated.h5 model.h5 --heldout p200kN.h5 model-p200kN.h5
        orbitsr gap m.h5 s.h5 --heldout m2.h5 s2.h5 --heldout m3.h5 s3.h5 --json gap.json
    """
    from orbitsr.diagnose import gap as run_gap

    pair = (open_run(measured), open_run(simulated))
    held = [(open_run(a), open_run(b)) for a, b in heldout]
    extra = [(open_run(a), open_run(b)) for a, b in train_extra]
    refuse_repeated_pairs(pair, held, extra)  # issue 29 item 12: no training pair held out
    with Console(stderr=True).status("diagnosing the gap", spinner="dots"):
        result = run_gap(*pair, heldout=held, train=extra)
    if json_path is not None:
        result.to_json(json_path)
    _render_gap(result.to_dict(), show_all)
    if report_dir is not None:
        _write_report(report_dir, pair[0], gap=result)


def _render_gap(doc: dict[str, Any], show_all: bool) -> None:
    con = _console()
    runs = Table(title="runs", title_justify="left")
    for col in ("role", "side", "run", "rpm", "load kN", "torque kN·m"):
        runs.add_column(
            col, justify="right" if col in ("rpm", "load kN", "torque kN·m") else "left"
        )
    for r in doc["runs"]:
        op = r["operating_point"]
        runs.add_row(
            r["role"],
            r["side"],
            escape(Path(r["name"]).name),
            f"{op['speed_rpm']:.2f}",
            "—" if op["non_torque_load_kN"] is None else f"{op['non_torque_load_kN']:+g}",
            "—" if op["torque_kNm"] is None else f"{op['torque_kNm']:.0f}",
        )
    con.print(runs)
    short = {
        "missing_in_simulation": "missing",
        "spurious_in_simulation": "spurious",
        "mismatched": "mismatch",
    }
    for pair in dict.fromkeys(w["pair"] for w in doc["where"]):
        rows = [
            w
            for w in doc["where"]
            if w["pair"] == pair and w["channel"] == "orbit" and w["status"] != "agrees"
        ]
        rows.sort(key=lambda w: -w["difference_m"])
        where = Table(
            title=f"where the model departs: {escape(pair)} (F/B whirl; z = Δ/SE)",
            title_justify="left",
        )
        for col in ("component", "", "meas µm", "sim µm", "Δ µm", "z", "phase", "status"):
            left = col in ("component", "", "status")
            where.add_column(col, justify="left" if left else "right", no_wrap=True)
        for w in rows if show_all else rows[:8]:
            phase = w["phase_error_rad"]
            where.add_row(
                escape(w["component"]),
                w["whirl"][0].upper(),
                f"{w['measured_m'] * 1e6:.2f}",
                f"{w['simulated_m'] * 1e6:.2f}",
                f"{w['difference_m'] * 1e6:.2f}",
                f"{w['z']:.0f}",
                "absent" if phase is None else f"{phase:+.2f}",
                short.get(w["status"], w["status"]),
            )
        con.print(where)
    causes = Table(title="which cause (best first; ★ recommended)", title_justify="left")
    for col in ("cause", "kind", "evidence", "after µm"):
        left = col in ("cause", "kind")
        causes.add_column(col, justify="left" if left else "right", no_wrap=True)
    shown = [c for c in doc["causes"] if show_all or (c["physical"] and c["evidence"] > 0)]
    for c in shown:
        causes.add_row(
            ("★ " if c["recommended"] else "  ") + c["effect"],
            c["kind"],
            f"{c['evidence']:.0f}",
            f"{c['heldout_after_m'] * 1e6:.2f}",
        )
    con.print(causes)
    for c in shown:
        notes = [c["variant"]]
        if c["indistinguishable_from"]:
            notes.append("indistinguishable from " + ", ".join(c["indistinguishable_from"]))
        notes += c["flags"] + c["separated_by"]
        con.print(f"  {escape(c['effect'])}: {escape('; '.join(notes))}")
    g, b = doc["gap"], doc["baseline"]
    con.print(f"recommended: [bold]{', '.join(doc['recommended']) or 'nothing'}[/bold]")
    grows = g["heldout_after_m"] > g["heldout_before_m"]
    con.print(
        f"held-out orbit gap: {_um(g['heldout_before_m'])} -> {_um(g['heldout_after_m'])} µm "
        f"(noise floor {_um(g['noise_floor_m'])} µm; training {_um(g['train_before_m'])} -> "
        f"{_um(g['train_after_m'])} µm); "
        + (
            "the gap GROWS: the recommended causes do not carry over"
            if grows
            else f"shrink {g['heldout_shrink']:.1%} of the absolute gap"
        )
    )
    con.print(
        f"naive baseline (training phasor differences added to the held-out model): "
        f"{_um(b['heldout_before_m'])} -> {_um(b['heldout_after_m'])} µm"
    )
    for row in doc["open_search"]:
        if not row["in_library"]:
            near = row.get("nearest", {}).get("component", "?")
            con.print(
                f"open search: {escape(row['component'])} at {row['frequency_hz']:.4f} Hz, "
                f"{_um(row['amplitude_m'])} µm, outside the library (nearest {escape(near)})"
            )
    for note in doc["notes"]:
        con.print(f"note: {escape(note)}")
