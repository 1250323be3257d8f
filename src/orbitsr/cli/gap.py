"""`orbitsr gap`: where a simulation departs from a measurement, which cause, how sure."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import click

from orbitsr.cli.app import REPORT_OPTION, _console, _write_report, json_option, main

PAIR = click.Path(path_type=Path)


@main.command()
@click.argument("measured", type=PAIR, required=False)
@click.argument("simulated", type=PAIR, required=False)
@click.option(
    "--pair",
    "pairs",
    nargs=2,
    multiple=True,
    type=PAIR,
    metavar="MEASURED SIMULATED",
    help="One operating point of a campaign, measured and simulated (repeat it: every "
    "point is left out in turn and predicted from the others).",
)
@click.option(
    "--campaign",
    nargs=2,
    type=click.Path(path_type=Path, file_okay=False),
    metavar="MEASURED_DIR SIMULATED_DIR",
    help="A campaign as two folders of run files, matched by file name, else by "
    "operating point (speed, torque, non-torque load).",
)
@click.option(
    "--heldout",
    nargs=2,
    multiple=True,
    type=PAIR,
    metavar="MEASURED2 SIMULATED2",
    help="The special case: fit on MEASURED SIMULATED (and --train), judge on these "
    "pairs only. Repeatable.",
)
@click.option(
    "--train",
    "train_extra",
    nargs=2,
    multiple=True,
    type=PAIR,
    metavar="MEASURED SIMULATED",
    help="With --heldout: a further training pair (repeatable).",
)
@click.option(
    "--threshold",
    type=click.FloatRange(0.5, 1.0, min_open=False, max_open=True),
    default=0.9,
    show_default=True,
    help="Recommend a missing effect at this probability or above; below it its lines "
    "read 'no catalogued cause'.",
)
@click.option(
    "--jobs",
    type=click.IntRange(min=1),
    default=None,
    help="Processes for the nested selections of the test figure (the causes, their "
    "probabilities and the test gap are the same with any). Default: every core this "
    "process may use.",
)
@json_option("Also write the diagnosis (schema orbitsr.gap/3) to this file.")
@click.option("--all", "show_all", is_flag=True, help="Show every line and cause, not the top.")
@REPORT_OPTION
def gap(
    measured: Path | None,
    simulated: Path | None,
    pairs: tuple[tuple[Path, Path], ...],
    campaign: tuple[Path, Path] | None,
    heldout: tuple[tuple[Path, Path], ...],
    train_extra: tuple[tuple[Path, Path], ...],
    threshold: float,
    jobs: int | None,
    json_path: Path | None,
    show_all: bool,
    report_dir: str | None,
) -> None:
    """Which unmodelled effect makes SIMULATED depart from MEASURED, how sure, how far
    the gap shrinks once it is added.

    Give a campaign: the same operating points (loads, torques, speeds) measured and
    simulated, as repeated --pair or as --campaign folders. Every run is decomposed
    into the same kinematic lines, each with a standard error that holds under
    coloured noise. Causes of four kinds are weighed: a missing effect (carrier
    runout, gravity, structural flexibility, main-shaft bending, gear coupling, sun
    spline, planet runout, mesh variation, planet position error, row asymmetry),
    an effect the model has but mis-sized, an angle offset, and spurious model lines.
    Each model is fitted on all points but one and judged on the one left out; its
    cross-validated likelihood gives every cause a probability. The gap after is a
    test figure: each point is predicted by a model it neither fitted nor selected.

    \b
    The answer comes first: each recommended cause with its size and SE in µm, mrad,
    µm/kN or %, and its probability; lines no catalogued cause explains, with the law
    of what remains across the points; the run that would separate causes still open;
    then the gap budget per line beside the naive baseline.

    \b
    Examples:
        orbitsr gap --campaign measured/ simulated/ --json gap.json --report
        orbitsr gap --pair m-200.h5 s-200.h5 --pair m0.h5 s0.h5 --pair m200.h5 s200.h5
        orbitsr gap rated.h5 model.h5 --heldout p200kN.h5 model-p200kN.h5
    """
    from rich.console import Console

    from orbitsr.diagnose import gap as run_gap
    from orbitsr.diagnose import match_campaign
    from orbitsr.io import open_run

    given = [(measured, simulated)] if measured is not None and simulated is not None else []
    if measured is not None and simulated is None:
        raise click.UsageError(
            f"MEASURED {measured} has no SIMULATED partner: give both, or use --pair M S"
        )
    listed = [(open_run(a), open_run(b)) for a, b in [*given, *pairs]]
    if campaign is not None:
        listed += match_campaign(campaign[0], campaign[1], open_run)
    if not listed:
        raise click.UsageError(
            "nothing to diagnose: give MEASURED SIMULATED, repeated --pair M S, or "
            "--campaign MEASURED_DIR SIMULATED_DIR"
        )
    if (heldout or train_extra) and (len(listed) > 1):
        raise click.UsageError(
            "--heldout/--train go with one MEASURED SIMULATED pair; a campaign (--pair, "
            "--campaign) holds every point out in turn by itself"
        )
    held = [(open_run(a), open_run(b)) for a, b in heldout]
    extra = [(open_run(a), open_run(b)) for a, b in train_extra]
    if held or extra:
        from orbitsr.repeats import refuse_repeated_pairs

        refuse_repeated_pairs(listed[0], held, extra)  # no training pair held out
    status = Console(stderr=True).status("diagnosing the gap", spinner="dots")

    def progress(stage: str, done: int, total: int) -> None:
        status.update(f"{stage}: {done}/{total}")

    n_jobs = jobs or _usable_cores()
    with status:
        if len(listed) > 1:
            result = run_gap(pairs=listed, threshold=threshold, progress=progress, n_jobs=n_jobs)
        else:
            result = run_gap(
                *listed[0],
                heldout=held,
                train=extra,
                threshold=threshold,
                progress=progress,
                n_jobs=n_jobs,
            )
    if json_path is not None:
        result.to_json(json_path)
    render_gap(result.to_dict(), show_all)
    if report_dir is not None:
        _write_report(report_dir, listed[0][0], gap=result)


def _usable_cores() -> int:
    import os

    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _um(x: float | None) -> str:
    """µm with three significant digits at most, never longer than 6 characters."""
    if x is None:
        return "—"
    v = x * 1e6
    if abs(v) < 1e-6:  # below a picometre: the round-off of a difference of two gaps
        return "0"
    if abs(v) >= 100:
        return f"{v:.0f}"
    if abs(v) >= 10:
        return f"{v:.1f}"
    if abs(v) >= 1:
        return f"{v:.2f}"
    return f"{v:.3f}" if abs(v) >= 0.001 else f"{v:.1e}"


def _pm(x: float | None, se: float | None) -> str:
    """``1.07 ± 0.01 µm``: the value to the SE's decimals."""
    if x is None:
        return "—"
    if se is None or not se > 0:
        return f"{_um(x)} µm"
    digits = max(0, min(4, 1 - math.floor(math.log10(se * 1e6))))
    return f"{x * 1e6:.{digits}f} ± {se * 1e6:.{digits}f} µm"


def render_gap(doc: dict[str, Any], show_all: bool = False) -> None:
    """The gap diagnosis on the terminal, the answer first."""
    from rich import box
    from rich.markup import escape
    from rich.table import Table

    con = _console()
    a, d = doc["answer"], doc["design"]
    con.print(
        f"[bold]Gap diagnosis[/bold] ({d['kind']}, {d['points']} points; the gap after is a "
        f"{a['figure']} figure)"
    )
    if a["missing_effects"]:
        for m in a["missing_effects"]:
            size = "; ".join(f"{escape(k)} {escape(v)}" for k, v in m["size"].items())
            con.print(
                f"  [bold]add {escape(m['effect'])}[/bold] (p {m['probability']:.2f}, "
                f"{escape(m['variant'])}): {size}"
            )
    else:
        con.print(
            f"  no missing effect reaches p ≥ {a['threshold']:.2f} "
            f"(p that the model lacks none: {a['p_none']:.2f})"
        )
    for n in a["nuisances"]:
        size = "; ".join(f"{escape(k)} {escape(v)}" for k, v in n["size"].items())
        con.print(
            f"  correct {escape(n['effect'])} ({escape(n['kind'])}, p {n['probability']:.2f}, "
            f"{escape(n['variant'])}): {size}"
        )
    if a["below_threshold"]:
        con.print(
            "  below the threshold: "
            + ", ".join(
                f"{escape(b['effect'])} {b['probability']:.2f}" for b in a["below_threshold"]
            )
        )
    for u in doc["unexplained"]:
        law = u.get("law")
        text = f" ≈ {escape(law['expression_um'])} µm" if law else ""
        if u["status"] == "undecided":
            alts = "; ".join(
                f"{escape(c['effect'])} ({escape(c['kind'].replace('_', ' '))}, "
                f"p {c['probability']:.2f}) would leave {_um(c['remaining_m'])} µm"
                for c in u["accounted_for_by"]
            )
            con.print(
                f"  undecided: {escape(u['line'])} leaves {_um(u['remaining_m'])} µm of "
                f"{_um(u['before_m'])} µm; {alts}"
            )
        else:
            con.print(
                f"  no catalogued cause: {escape(u['line'])} leaves {_um(u['remaining_m'])} µm "
                f"of {_um(u['before_m'])} µm{text}"
            )
    for r in doc["next_runs"]:
        either = r.get("either_probability")
        one = f" (one of the two: p {either:.2f})" if either is not None else ""
        con.print(
            f"  open: {escape(r['causes'][0])} {r['probabilities'][0]:.2f} / "
            f"{escape(r['causes'][1])} {r['probabilities'][1]:.2f}{one}: {escape(r['run'])}"
        )
    con.print(
        f"  orbit gap {_pm(a['before_m'], a['before_se_m'])} -> "
        f"[bold]{_pm(a['after_m'], a['after_se_m'])}[/bold] (noise floor "
        f"{_um(a['noise_floor_m'])} µm); naive baseline "
        f"{_pm(a['baseline_after_m'], a['baseline_after_se_m'])}"
        + (" [bold]— the baseline does better[/bold]" if a["baseline_wins"] else "")
        + ("; SEs from the judged point's noise alone" if a.get("se_from") == "noise" else "")
    )
    best = a.get("best_scored")
    if best is not None:
        change = "; ".join(
            f"{word} " + ", ".join(escape(k) for k in best[key])
            for word, key in (("adds", "adds"), ("drops", "drops"))
            if best[key]
        )
        con.print(
            f"  the best-scored model (the recommended one {change}) leaves "
            f"{_um(best['after_m'])} µm (a validation figure: the points that chose it judge it)"
        )
    bud = doc["budget"]
    table = Table(
        title=f"gap budget per line, µm ({bud['figure']} figure, RMS over points): before = "
        "nuisances + causes + undecided + model form + noise floor (undec.: what the causes "
        "below the threshold explain, weighted by their p); base. = the naive baseline's after",
        title_justify="left",
        box=box.SIMPLE_HEAD,
        padding=(0, 1),
    )
    for col in ("line", "before", "nuis.", "causes", "undec.", "form", "floor", "base."):
        table.add_column(col, justify="left" if col == "line" else "right", no_wrap=True)
    rows = bud["lines"] if show_all else bud["lines"][:8]
    for r in [*rows, {"line": "total", **bud["total"]}]:
        table.add_row(
            escape(r["line"]),
            _um(r["before_m"]),
            _um(r["explained_by_nuisances_m"]),
            _um(r["explained_by_causes_m"]),
            _um(r["explained_below_threshold_m"]),
            _um(r["model_form_residual_m"]),
            _um(r["noise_floor_m"]),
            _um(r["baseline_after_m"]),
        )
    con.print(table)
    causes = Table(
        title="causes weighed (most probable first; ★ recommended)",
        title_justify="left",
        box=box.SIMPLE_HEAD,
        padding=(0, 1),
    )
    for col in ("cause", "kind", "p", "validation µm"):
        causes.add_column(col, justify="right" if col in ("p", "validation µm") else "left")
    shown = doc["causes"] if show_all else [c for c in doc["causes"] if c["probability"] >= 0.01]
    for c in shown[: None if show_all else 10]:
        causes.add_row(
            ("★ " if c["recommended"] else "  ") + escape(c["effect"]),
            escape(c["kind"].replace("_", " ")),
            f"{c['probability']:.2f}",
            _um(c["validation_after_m"]),
        )
    con.print(causes)
    for row in doc["open_search"]:
        if not row["in_library"]:
            near = row.get("nearest", {}).get("component", "?")
            con.print(
                f"open search: {escape(row['component'])} at {row['frequency_hz']:.4f} Hz "
                f"({row['locked_to']}-locked), {_um(row['amplitude_m'])} µm, outside the "
                f"library (nearest {escape(near)})"
            )
    for note in doc["notes"]:
        con.print(f"note: {escape(note)}")
