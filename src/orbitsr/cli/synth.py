"""`orbitsr synth`: simulated runs with a known answer."""

from __future__ import annotations

import importlib.util
import tomllib
from pathlib import Path
from typing import Any

import click

from orbitsr.cli.app import (
    Positive,
    _console,
    main,
)
from orbitsr.cli.tables import plain_table
from orbitsr.units import QUANTITIES


class Length(click.ParamType):
    """A length such as ``2um``, ``0.002mm`` or ``2e-6`` (metres)."""

    name = "length"

    def convert(self, value: Any, param: Any, ctx: Any) -> float:
        if isinstance(value, float):
            return value
        text = str(value).strip()
        factors = QUANTITIES["length"].factors
        for unit in sorted(factors, key=len, reverse=True):
            if text.endswith(unit) and text[: -len(unit)].strip():
                number, factor = text[: -len(unit)], factors[unit]
                break
        else:
            number, factor = text, 1.0
        try:
            metres = float(number) * float(factor or 1.0)
        except ValueError:
            self.fail(f"'{value}' is not a length: write e.g. 2um, 0.002mm or 2e-6", param, ctx)
        if not (0.0 <= metres <= 1e-3):
            # a bare number read as metres suggests µm; one with a unit suggests nothing
            hint = f" Did you mean {value}um?" if factor == 1.0 and text == number else ""
            self.fail(
                f"{value} is {metres:g} m of probe noise: expected 0 to 1 mm.{hint}",
                param,
                ctx,
            )
        return metres


def builtin_cases() -> dict[str, str]:
    """The built-in cases and their descriptions, as ``orbitsr.sim.list_cases`` gives them.

    Read from the simulator's ``cases.toml`` without importing the simulator
    (numpy, the physics models), so ``synth --list`` answers at once; a case
    without a description inherits the one of the case it ``extends``.
    """
    spec = importlib.util.find_spec("orbitsr.sim")  # imports orbitsr, not orbitsr.sim
    if spec is None or not spec.submodule_search_locations:
        raise click.ClickException("the simulator orbitsr.sim is not installed")
    folder = Path(next(iter(spec.submodule_search_locations)))
    tables = tomllib.loads((folder / "cases.toml").read_text(encoding="utf-8"))
    out = {}
    for name in tables:
        current: str | None = name
        seen: set[str] = set()
        while current in tables and current not in seen and "description" not in tables[current]:
            seen.add(current)
            current = tables[current].get("extends")
        out[name] = tables[current].get("description", "") if current in tables else ""
    return out


@main.command()
@click.argument("case", required=False)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Run file to write; the truth goes beside it as NAME.truth.json.",
)
@click.option(
    "--seconds",
    type=Positive(),
    help="Duration (default: the case's).",
)
@click.option(
    "--seed",
    type=click.IntRange(min=0),
    help="Random seed of noise and dropouts (default: the case's).",
)
@click.option(
    "--noise", type=Length(), help="Probe noise σ per channel, e.g. 2um (default: the case's)."
)
@click.option("--force", is_flag=True, help="Overwrite OUTPUT if it exists.")
@click.option(
    "--case-file",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="A TOML file of your own cases (they may extend the built-in ones).",
)
@click.option("--list", "list_", is_flag=True, help="List the built-in cases and exit.")
@click.option(
    "--fidelity",
    type=click.Choice(["quasi-static", "dynamic"]),
    default="quasi-static",
    show_default=True,
    help=(
        "Which physics model simulates the case. quasi-static: the load paths solved "
        "at every sample, linear, a second for 10 min (its orbit is a sum of sinusoids "
        "by construction). dynamic: masses, time-varying meshes with backlash, bearing "
        "clearances, the sun's stop and the couplings' friction integrated in time, "
        "nonlinear, tens of seconds for 10 min. Both read the same case; the dynamic "
        "model also reads the case's [dynamic] table."
    ),
)
def synth(
    case: str | None,
    output: Path | None,
    seconds: float | None,
    seed: int | None,
    noise: float | None,
    force: bool,
    case_file: Path | None,
    list_: bool,
    fidelity: str,
) -> None:
    """Simulate CASE with a planetary-stage physics model and write a run file.

    By default the run comes from a quasi-static model of the stage's load
    paths; --fidelity dynamic integrates the nonlinear lumped-parameter model
    in time instead (see docs/simulator.md for both). Every error source of
    the case is switched on: the sun orbit, main-shaft loads and
    planet-bearing gauges, plus probe noise. The ground truth (each source's
    parameters and the sun motion it produces) is stored in the file's /truth
    group and in NAME.truth.json.

    \b
    Examples:
        orbitsr synth --list
        orbitsr synth grc-rated -o rated.h5 --seconds 600 --noise 2um
        orbitsr synth grc-rated -o rated-dyn.h5 --fidelity dynamic --seconds 60
        orbitsr synth grc-flexible-model -o model.h5 --seed 3
    """
    if list_:  # answers from cases.toml: no simulator, numpy or rich imported
        rows = [[name, text] for name, text in builtin_cases().items()]
        click.echo(plain_table("simulation cases", ["case", "what"], rows))
        return
    if case is None or output is None:
        raise click.UsageError("give a CASE and -o OUTPUT (or --list to see the cases)")
    from rich.console import Console
    from rich.markup import escape

    from orbitsr import sim

    con = Console(stderr=True)
    with con.status(f"simulating {escape(case)}", spinner="dots"):
        result = sim.synth(
            case,
            output,
            seconds=seconds,
            seed=seed,
            probe_noise_um=None if noise is None else noise * 1e6,
            overwrite=force,
            case_file=case_file,
            fidelity=fidelity,
        )
    _render_truth(result.run, result.truth, output)


def _render_truth(run: Any, truth: dict[str, Any], output: Path) -> None:
    from rich.markup import escape
    from rich.table import Table

    from orbitsr.sim.synth import truth_path

    con = _console()
    con.print(
        f"wrote [bold]{escape(str(output))}[/bold]: {run.n_samples} samples at "
        f"{run.sample_rate_hz:g} Hz ({run.duration_s:g} s), truth in "
        f"{escape(str(truth_path(output)))}"
    )
    table = Table(title="sun motion each source should produce", title_justify="left")
    for col in ("source", "component", "Hz", "forward µm", "backward µm"):
        table.add_column(col, justify="left" if col in ("source", "component") else "right")
    for c in truth["components"]:
        table.add_row(
            c["source"],
            c["component"],
            f"{c['frequency_hz']:.4f}",
            f"{c['forward_amplitude_m'] * 1e6:.2f}",
            f"{c['backward_amplitude_m'] * 1e6:.2f}",
        )
    con.print(table)
    kg = ", ".join(f"{p} {v:.3f}" for p, v in truth["kgamma_planet_mean"].items())
    con.print(f"planet load share Kγ (mean): {kg}")
