"""`orbitsr discover`: the equation of the sun's orbit, checked against Eqs. 4-5."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import click

from orbitsr.cli.app import (
    REPORT_OPTION,
    Positive,
    _console,
    _write_report,
    engine_status,
    json_option,
    main,
)
from orbitsr.cli.tables import fit, name_width
from orbitsr.display import ABSENT, PAPER_TERMS, angle, length, whirl_label
from orbitsr.engines import BUILTIN
from orbitsr.exceptions import OrbitsrError


@main.command()
@click.argument("run", type=click.Path(path_type=Path))
@click.option(
    "--engine",
    default="embedded",
    show_default=True,
    help="Search backend; `orbitsr engines` lists them.",
)
@json_option("Also write the result (schema orbitsr.discover/1) to this file.")
@click.option(
    "--max-terms",
    type=click.IntRange(min=1),
    default=10,
    show_default=True,
    help="Most terms (besides the constant) on the Pareto front.",
)
@click.option(
    "--seed",
    type=click.IntRange(min=0),
    default=0,
    show_default=True,
    help="Seed of stochastic engines.",
)
@click.option(
    "--budget",
    type=Positive(),
    help="Wall-time budget in seconds for engines that take one (pysr, operon). Default: "
    f"operon {BUILTIN['operon'].default_budget_s:g} s, pysr unbounded.",
)
@click.option(
    "--max-seconds",
    type=Positive(),
    default=4 * 3600.0,
    show_default=True,
    help="Refuse longer runs (discover them in windows with orbitsr batch).",
)
@REPORT_OPTION
def discover(
    run: Path,
    engine: str,
    json_path: Path | None,
    max_terms: int,
    seed: int,
    budget: float | None,
    max_seconds: float,
    report_dir: str | None,
) -> None:
    """Find the equation of the sun's orbit in RUN and check it against the paper.

    The sun's Y/Z displacement is modelled as a sum of whirl terms, one per
    kinematic line (carrier 1p and its harmonics, sun 2p, planet runout, tooth
    mesh and its sidebands), each with a forward and a backward whirl. The
    engine decides which terms are present, lists the Pareto front
    (complexity against loss, complexity counted as PySR counts nodes), and
    reports lines no kinematic source explains as `unexplained`. The selected
    model is then compared with Eqs. 4-5 (E_C, E_M, E_S and their phases).

    \b
    Examples:
        orbitsr discover datasets/grc-rated.h5
        orbitsr discover rated.h5 --json rated.discover.json --max-terms 6
    """

    from orbitsr.discovery import discover as run_discovery
    from orbitsr.io import open_run, run_length

    n, rate = run_length(run)
    if n / rate > max_seconds:
        raise OrbitsrError(
            f"{run} lasts {n / rate:g} s, more than --max-seconds {max_seconds:g}: discover it "
            f"in windows with `orbitsr batch {run} --window 600`, or raise --max-seconds"
        )
    from rich.markup import escape

    loaded = open_run(run)
    with engine_status(f"discovering {escape(str(run))} with {escape(engine)}"):
        result = run_discovery(
            loaded, engine=engine, max_terms=max_terms, seed=seed, time_budget_s=budget
        )
    if json_path is not None:
        result.to_json(json_path)
    _render_discovery(result)
    if report_dir is not None:
        _write_report(report_dir, loaded, "discover", discovery=result, seed=seed)


def _render_discovery(result: Any) -> None:
    """The answer first (run, equation, R², Eqs. 4-5), then the Pareto front and the terms."""
    from rich.markup import escape
    from rich.table import Table

    from orbitsr.diagnose.decompose import line_key

    doc = result.to_dict()
    con = _console()
    a, p, se = doc["analytic"], doc["analytic"]["parameters"], doc["analytic"]["standard_errors"]
    alpha = result.kinematics.gearbox.pressure_angle_deg

    con.print(f"[bold]{escape(doc['run'])}[/bold]: the sun's orbit ({doc['engine']} engine)")
    con.print(f"[bold]z[/bold] = {escape(doc['equation']['z'])}")
    con.print(f"[bold]y[/bold] = {escape(doc['equation']['y'])}")
    con.print(
        f"[bold]R² = {doc['r2']:.4f}[/bold] (z {doc['r2_z']:.4f}, y {doc['r2_y']:.4f}); "
        f"residual σ = {doc['noise_m'] * 1e6:.3f} µm per channel"
    )

    paper = Table(title="against the paper's Eqs. 4-5, fitted on the data", title_justify="left")
    for col in ("term", "amplitude E", "phase θ", "whirl"):
        paper.add_column(col, justify="right" if col[0] in "ap" else "left", no_wrap=True)
    for amp, ph, comp in PAPER_TERMS:
        paper.add_row(
            f"{comp} ({amp})",
            length(p.get(amp), se.get(amp)),
            angle(p.get(ph), se.get(ph)),
            whirl_label(a, comp),
        )
    con.print(fit(paper, con))
    if a["missing"]:
        con.print(
            f"{ABSENT}: not in the discovered model; Eqs. 4-5 fitted with it all the same "
            "(a forward circle)"
        )
    if p.get("E_C") is not None:
        one_p = p["E_C"] * math.cos(math.radians(alpha))
        con.print(
            f"E_C is the carrier_1p amplitude / cos α (Eqs. 4-5 write the 1p term E_C cos α; "
            f"α = {alpha:g}°, the pressure angle): {one_p * 1e6:.3f} µm / cos {alpha:g}° = "
            f"{p['E_C'] * 1e6:.3f} µm"
        )
    con.print(
        f"matched {', '.join(a['matched']) or '-'}; missing {', '.join(a['missing']) or '-'}"
        + ("" if a["r2"] is None else f"; R² of Eqs. 4-5 alone {a['r2']:.4f}")
    )
    check = a.get("sympy_check")
    if check is not None:
        worst = (check["worst_term"] or "-").replace(":", " ")
        con.print(
            "sympy identity (the discovered expression = Eqs. 4-5 with these constants + the "
            f"neglected terms, every coefficient within {check['tolerance_z']:g} SE): "
            + ("holds" if check["equal"] else "FAILS")
            + f" (furthest: {worst}, {check['worst_z']:.1f} SE)"
        )
    neglected = a.get("neglected_terms") or {}
    if neglected.get("dof"):
        con.print(
            f"the neglected terms together: Wald χ² = {neglected['statistic']:.4g} on "
            f"{neglected['dof']} dof (HAC), p = {neglected['p_value']:.2g}"
        )

    fronts = [[line_key(t) for t in e.model.terms] for e in result.front]
    every = [n for names in fronts for n in names]
    front = Table(title="Pareto front (complexity vs loss)", title_justify="left")
    for col in ("complexity", "loss m²", "R²", "score"):
        front.add_column(col, justify="right", no_wrap=True)
    # wraps between names, never inside one
    front.add_column("terms", min_width=name_width(every), overflow="fold")
    best = doc["selection"]["pysr_best"]["complexity"]
    simplest = (a["simplest_above_0_97"] or {}).get("complexity")
    for e, names in zip(doc["pareto"], fronts, strict=True):
        marks = ("  [pysr best]" if e["complexity"] == best else "") + (
            "  [paper: R² ≥ 0.97]" if e["complexity"] == simplest else ""
        )
        front.add_row(
            str(e["complexity"]),
            f"{e['loss']:.3e}",
            f"{e['r2']:.4f}",
            f"{e['score']:.3f}",
            escape(", ".join(names) + marks),
        )
    con.print(fit(front, con))

    names = [line_key(t) for t in result.selected.terms]
    terms = Table(title="selected terms (present by the significance test)", title_justify="left")
    terms.add_column("component", no_wrap=True, min_width=name_width(names))
    for col in ("Hz", "fwd µm", "± µm", "phase", "bwd µm", "ΔR²"):
        terms.add_column(col, justify="right", no_wrap=True)
    nearest = []
    for name, t in zip(names, doc["terms"], strict=True):
        if "nearest" in t:
            near = t["nearest"]
            nearest.append(
                f"{name} at {t['frequency_hz']:.4f} Hz: nearest source {near['component']} "
                f"({near['difference_hz']:+.3f} Hz), locked to {t['locked_to']}"
            )
        terms.add_row(
            name,
            f"{t['frequency_hz']:.4f}",
            f"{t['amplitude_m'] * 1e6:.3f}",
            f"{t['amplitude_se_m'] * 1e6:.3f}",
            f"{t['phase_rad']:+.3f}",
            f"{t['backward_amplitude_m'] * 1e6:.3f}",
            f"{t['r2_drop']:.2e}",
        )
    con.print(fit(terms, con))
    con.print("fwd, bwd: forward and backward whirl amplitude; phase of the forward whirl, rad")
    for line in nearest:
        con.print(f"  {escape(line)}")
    for note in doc["notes"]:
        con.print(f"note: {escape(note)}")
    con.print(f"[dim]{doc['engine']} engine, {doc['provenance']['seconds']:.2f} s[/dim]")
