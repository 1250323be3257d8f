"""The ``orbitsr`` command line: parse, call the library, render.

Every command is a thin layer over the Python API; any
:class:`~orbitsr.exceptions.OrbitsrError` becomes one ``Error: ...`` line on
stderr and exit code 2 (``--debug`` shows the traceback instead).
"""

from __future__ import annotations

import logging
import math
import os
import signal
import sys
import threading
import traceback
from pathlib import Path
from typing import Any

import click
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from orbitsr import __version__
from orbitsr.describe import describe
from orbitsr.exceptions import OrbitsrError
from orbitsr.io import open_run, run_length, write_text_atomic
from orbitsr.io.jsonout import dump_json
from orbitsr.units import QUANTITIES

__all__ = ["main"]

EXIT_ERROR = 2
EXIT_PARTIAL = 1  # batch: some runs failed, the others were written
EXIT_INTERRUPTED = 130


def _interrupted(signum: int, frame: Any) -> None:
    """SIGTERM or Ctrl-C: remove half-written outputs, say so, exit 130.

    Exiting from the handler (not by raising) because a KeyboardInterrupt raised
    inside HDF5's C callbacks is swallowed and the write would go on.
    """
    from orbitsr.io.atomic import remove_partial_files

    remove_partial_files()
    sys.stderr.write("Interrupted\n")
    sys.stderr.flush()
    os._exit(EXIT_INTERRUPTED)


REPORT_OPTION = click.option(
    "--report",
    "report_dir",
    is_flag=False,
    flag_value="",
    default=None,
    metavar="[DIR]",
    help="Also write an HTML report to DIR/index.html (default DIR: reports/<run name>).",
)


# Parameters that name files a command reads, and files it writes.
INPUT_PARAMS = (
    "run",
    "runs",
    "baseline",
    "measured",
    "simulated",
    "heldout",
    "train_extra",
    "source",
    "against",
    "map_path",
    "case_file",
)
OUTPUT_PARAMS = ("json_path", "csv_path", "output")


def _paths(value: Any) -> list[Path]:
    if value is None:
        return []
    if isinstance(value, (tuple, list)):
        return [p for v in value for p in _paths(v)]
    return [Path(value)] if isinstance(value, (str, Path)) else []


def _same(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return a.resolve() == b.resolve()


class Positive(click.FloatRange):
    """A finite number > 0 (click's FloatRange lets nan and inf through)."""

    def __init__(self) -> None:
        super().__init__(min=0, min_open=True)

    def convert(self, value: Any, param: Any, ctx: Any) -> Any:
        number = super().convert(value, param, ctx)
        if not math.isfinite(number):
            self.fail(f"{value!r} is not a finite number: give a number > 0", param, ctx)
        return number


class _Guarded(click.Command):
    """Refuses, before anything runs, an output that would overwrite one of the inputs."""

    def invoke(self, ctx: click.Context) -> Any:
        inputs = [p for name in INPUT_PARAMS for p in _paths(ctx.params.get(name))]
        outputs = [p for name in OUTPUT_PARAMS for p in _paths(ctx.params.get(name))]
        if self.name == "synth":
            from orbitsr.sim.synth import truth_path

            outputs += [truth_path(p) for p in outputs]
        for out in outputs:
            for src in inputs:
                if _same(out, src):
                    raise click.UsageError(
                        f"{out} is also an input of this command ({src}): refusing to overwrite "
                        "it, even with --force. Write the output to another file"
                    )
        return super().invoke(ctx)


class _Group(click.Group):
    """Turns library errors into ``Error: ...`` and exit code 2."""

    command_class = _Guarded

    def invoke(self, ctx: click.Context) -> Any:
        main_thread = threading.current_thread() is threading.main_thread()
        signals = (signal.SIGTERM, signal.SIGINT) if main_thread else ()
        previous = {sig: signal.signal(sig, _interrupted) for sig in signals}
        try:
            return super().invoke(ctx)
        except (click.exceptions.Exit, click.exceptions.Abort, click.ClickException):
            raise
        except KeyboardInterrupt:
            click.echo("Interrupted", err=True)
            ctx.exit(EXIT_INTERRUPTED)
        except OrbitsrError as exc:
            self._fail(ctx, str(exc))
        except MemoryError:
            self._fail(ctx, "out of memory: read long runs in windows (orbitsr batch --window S)")
        except Exception as exc:
            self._fail(
                ctx,
                f"unexpected {type(exc).__name__}: {exc}. This is a bug in orbitsr or an input "
                "it does not recognise as invalid; run with --debug for the traceback and "
                "please report it",
            )
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)

    @staticmethod
    def _fail(ctx: click.Context, message: str) -> None:
        if ctx.find_root().params.get("debug"):
            traceback.print_exc()
        click.echo(f"Error: {' '.join(message.split())}", err=True)
        ctx.exit(EXIT_ERROR)


def _console() -> Console:
    return Console(highlight=False, soft_wrap=True)


def _write_json(path: Path, payload: dict[str, Any]) -> None:
    dump_json(payload, path)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "-V", "--version", prog_name="orbitsr")
@click.option("--debug", is_flag=True, help="Show full tracebacks and debug logging.")
def main(debug: bool) -> None:
    """Rediscover the equations of a floating sun gear's orbit from measurements.

    orbitsr reads run files (HDF5, see docs/run-format.md): the sun gear's Y/Z
    displacement, the main-shaft speed, loads and planet-bearing gauges of one
    planetary stage. Start with

        orbitsr discover datasets/grc-rated.h5

    to find the equation of the sun's orbit and compare it with the paper's
    Eqs. 4-5, or `orbitsr inspect` to see what a run holds and at which
    frequencies each kinematic source should appear. `orbitsr synth` writes
    simulated runs with a known answer.
    """
    if debug:
        logging.basicConfig(level=logging.DEBUG, format="%(name)s: %(message)s")


@main.command()
@click.argument("run", type=click.Path(path_type=Path))
@click.option(
    "--json",
    "json_path",
    type=click.Path(dir_okay=False, writable=True, path_type=Path),
    help="Also write the summary as JSON (schema orbitsr.inspect/1) to this file.",
)
def inspect(run: Path, json_path: Path | None) -> None:
    """Show what RUN holds: duration, channels, dropouts, speed and kinematics.

    The kinematic table lists, for the run's mean main-shaft speed and the
    gearbox's tooth counts, the frequency at which each source turns: the
    carrier (1p), the sun (absolute and relative to the carrier), the planets
    and the tooth mesh.

    \b
    Example:
        orbitsr inspect datasets/grc-rated.h5 --json inspect.json
    """
    info = describe(open_run(run))
    if json_path is not None:
        _write_json(json_path, info)
    _render_inspect(info)


def _render_inspect(info: dict[str, Any]) -> None:
    con = _console()
    gb = info["gearbox"]
    con.print(f"[bold]{info['run']}[/bold]  ({info['source'] or 'source not stated'})")
    if info["test_case"]:
        con.print(f"test case: {info['test_case']}")
    if info["non_torque_load_kN"] is not None:
        con.print(f"non-torque load: {info['non_torque_load_kN']:g} kN")
    con.print(
        f"{info['n_samples']} samples at {info['sample_rate_hz']:g} Hz = "
        f"{info['duration_s']:.6g} s; sun probes in the {info['sun_frame']} frame"
    )
    con.print(
        f"gearbox: ring {gb['ring_teeth']}, planet {gb['planet_teeth']}, sun {gb['sun_teeth']}, "
        f"{gb['n_planets']} planets ({', '.join(gb['planet_names'])}), "
        f"pressure angle {gb['pressure_angle_deg']:g}°"
    )
    sp = info["speed"]
    kind = "constant" if sp["constant"] else f"{sp['min_rpm']:.4g} to {sp['max_rpm']:.4g} rpm"
    con.print(f"main-shaft speed: mean {sp['mean_rpm']:.4g} rpm ({kind})")

    channels = Table(title="channels", title_justify="left")
    channels.add_column("path", no_wrap=True)
    channels.add_column("meaning", ratio=1)
    channels.add_column("units", no_wrap=True)
    channels.add_column("shape", no_wrap=True)
    channels.add_column("dropouts", justify="right", no_wrap=True)
    for ch in info["channels"]:
        channels.add_row(
            ch["path"],
            ch["meaning"],
            ch["units"],
            "×".join(map(str, ch["shape"])) or "scalar",
            str(ch["dropouts"]),
        )
    con.print(channels)

    kin = Table(title="kinematic frequencies at the mean speed", title_justify="left")
    kin.add_column("source")
    kin.add_column("Hz", justify="right")
    labels = {
        "carrier_hz": "carrier / main shaft, 1p",
        "carrier_2p_hz": "main shaft, 2p",
        "sun_hz": "sun shaft, absolute",
        "sun_2p_hz": "sun shaft, 2p",
        "sun_rel_carrier_hz": "sun relative to the carrier",
        "planet_rel_carrier_hz": "planet spin relative to the carrier",
        "planet_hz": "planet spin, absolute",
        "mesh_hz": "tooth mesh",
    }
    for key, label in labels.items():
        kin.add_row(label, f"{info['kinematics'][key]:.4f}")
    con.print(kin)


@main.command()
@click.argument("run", type=click.Path(path_type=Path))
@click.option(
    "--engine",
    default="embedded",
    show_default=True,
    help="Search backend; `orbitsr engines` lists them.",
)
@click.option(
    "--json",
    "json_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Also write the result (schema orbitsr.discover/1) to this file.",
)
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
    help="Wall-time budget in seconds for engines that take one (pysr, operon).",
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
    from orbitsr.discover import discover as run_discovery

    n, rate = run_length(run)
    if n / rate > max_seconds:
        raise OrbitsrError(
            f"{run} lasts {n / rate:g} s, more than --max-seconds {max_seconds:g}: discover it "
            f"in windows with `orbitsr batch {run} --window 600`, or raise --max-seconds"
        )
    loaded = open_run(run)
    with Console(stderr=True).status(f"discovering {run} with {engine}", spinner="dots"):
        result = run_discovery(
            loaded, engine=engine, max_terms=max_terms, seed=seed, time_budget_s=budget
        )
    doc = result.to_dict()
    if json_path is not None:
        result.to_json(json_path)
    _render_discovery(doc)
    if report_dir is not None:
        _write_report(report_dir, loaded, discovery=result, seed=seed)


def _write_report(report_dir: str, run: Any, **parts: Any) -> None:
    from orbitsr.report import write_report

    folder = Path(report_dir) if report_dir else Path("reports") / Path(run.name).stem
    with Console(stderr=True).status("writing the report", spinner="dots"):
        path = write_report(folder, run, command=" ".join(["orbitsr", *sys.argv[1:]]), **parts)
    _console().print(f"report: [bold]{path}[/bold]")


def _render_discovery(doc: dict[str, Any]) -> None:
    con = _console()
    front = Table(title="Pareto front (complexity vs loss)", title_justify="left")
    for col in ("complexity", "loss m²", "R²", "score", "terms"):
        front.add_column(col, justify="left" if col == "terms" else "right")
    best = doc["selection"]["pysr_best"]["complexity"]
    paper = (doc["analytic"]["simplest_above_0_97"] or {}).get("complexity")
    for e in doc["pareto"]:
        marks = ("  [pysr best]" if e["complexity"] == best else "") + (
            "  [paper: R² ≥ 0.97]" if e["complexity"] == paper else ""
        )
        front.add_row(
            str(e["complexity"]),
            f"{e['loss']:.3e}",
            f"{e['r2']:.4f}",
            f"{e['score']:.3f}",
            ", ".join(e["components"]) + marks,
        )
    con.print(front)
    terms = Table(title="selected terms (present by the significance test)", title_justify="left")
    terms.add_column("component", no_wrap=True)
    for col in ("Hz", "forward µm", "± µm", "phase rad", "backward µm", "ΔR²"):
        terms.add_column(col, justify="right")
    for t in doc["terms"]:
        name = t["component"]
        if "nearest" in t:
            near = t["nearest"]
            name += f" (nearest {near['component']}, {near['difference_hz']:+.3f} Hz)"
        terms.add_row(
            name,
            f"{t['frequency_hz']:.4f}",
            f"{t['amplitude_m'] * 1e6:.3f}",
            f"{t['amplitude_se_m'] * 1e6:.3f}",
            f"{t['phase_rad']:+.3f}",
            f"{t['backward_amplitude_m'] * 1e6:.3f}",
            f"{t['r2_drop']:.2e}",
        )
    con.print(terms)
    con.print(f"[bold]z[/bold] = {doc['equation']['z']}")
    con.print(f"[bold]y[/bold] = {doc['equation']['y']}")
    con.print(
        f"R² = {doc['r2']:.4f} (z {doc['r2_z']:.4f}, y {doc['r2_y']:.4f}); "
        f"residual σ = {doc['noise_m'] * 1e6:.3f} µm per channel"
    )
    a = doc["analytic"]
    p = a["parameters"]
    parts = []
    for amp, ph in (("E_C", "theta_C"), ("E_M", "theta_M"), ("E_S", "theta_S")):
        if p.get(amp) is not None:
            parts.append(f"{amp} = {p[amp] * 1e6:.3f} µm, {ph} = {p[ph]:+.3f} rad")
    con.print("Eqs. 4-5: " + ("; ".join(parts) or "none of the paper's terms found"))
    con.print(
        f"  matched {', '.join(a['matched']) or '-'}; missing {', '.join(a['missing']) or '-'}; "
        f"R² of Eqs. 4-5 alone {a['r2']:.4f}; sympy check "
        + ("passed" if a["sympy_equal"] else "FAILED")
    )
    if a["whirl"]:
        con.print("  whirl: " + ", ".join(f"{k} {v}" for k, v in a["whirl"].items()))
    for note in doc["notes"]:
        con.print(f"note: {note}")
    con.print(f"[dim]{doc['engine']} engine, {doc['seconds']:.2f} s[/dim]")


@main.command()
@click.argument("run", type=click.Path(path_type=Path))
@click.option(
    "--json",
    "json_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Also write the result (schema orbitsr.loadshare/1) to this file.",
)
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
    from orbitsr.loadshare import load_share

    loaded = open_run(run)
    result = load_share(loaded)
    doc = result.to_dict()
    if json_path is not None:
        result.to_json(json_path)
    con = _console()
    table = Table(title=f"load share Kγ of {doc['run']}", title_justify="left")
    for col in ("planet", "bearing", "mean", "max", "min", "1p amplitude", "1p phase rad"):
        table.add_column(col, justify="left" if col in ("planet", "bearing") else "right")
    for p in doc["planets"]:
        for r in doc["rows"]:
            k = doc["kgamma"][p][r]
            table.add_row(
                p,
                r,
                f"{k['mean']:.4f}",
                f"{k['max']:.4f}",
                f"{k['min']:.4f}",
                f"{k['cyclic_1p']['amplitude']:.4f}",
                f"{k['cyclic_1p']['phase_rad']:+.3f}",
            )
        k = doc["kgamma_planet"][p]
        table.add_row(
            p,
            "[bold]planet (ISO)[/bold]",
            f"{k['mean']:.4f}",
            f"{k['max']:.4f}",
            f"{k['min']:.4f}",
            f"{k['cyclic_1p']['amplitude']:.4f}",
            f"{k['cyclic_1p']['phase_rad']:+.3f}",
        )
    con.print(table)
    if doc["upwind_over_downwind"] is not None:
        con.print(f"upwind rows carry {doc['upwind_over_downwind']:.3f}× the downwind rows")
    con.print(f"worst planet: {doc['worst_planet']}")
    if report_dir is not None:
        _write_report(report_dir, loaded, loadshare=result)


@main.command()
@click.argument("baseline", type=click.Path(path_type=Path))
@click.argument("runs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--json",
    "json_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Also write the table (schema orbitsr.compare/1) to this file.",
)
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
    from orbitsr.compare import compare as run_compare

    base = open_run(baseline)
    others = [open_run(r) for r in runs]
    with Console(stderr=True).status("discovering and comparing", spinner="dots"):
        result = run_compare(base, others)
    if json_path is not None:
        result.to_json(json_path)
    if csv_path is not None:
        result.to_csv(csv_path)
    doc = result.to_dict()
    table = Table(title=f"amplitude µm (% change from {doc['baseline']})", title_justify="left")
    table.add_column("component", no_wrap=True)
    for r in doc["runs"]:
        table.add_column(escape(r["label"]), justify="right")
    for comp in result.components:
        cells = []
        for r in doc["runs"]:
            c = r["components"][comp]
            pct = "" if r["run"] == doc["baseline"] else f" ({_percent(c['pct_change'])})"
            cells.append(f"{c['amplitude_m'] * 1e6:.2f}{pct}")
        table.add_row(comp, *cells)
    _console().print(table)
    if report_dir is not None:
        _write_report(report_dir, base, comparison=result)


@main.command()
@click.argument("run", type=click.Path(path_type=Path))
@click.option(
    "-o",
    "--output",
    "report_dir",
    default="",
    metavar="DIR",
    help="Folder of index.html (default: reports/<run name>).",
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

    One self-contained file (figures and styles inlined, no network request)
    that opens from a USB stick. Load share is included when RUN has bearing
    gauges, the test-case comparison when --against runs are given.

    \b
    Example:
        orbitsr report datasets/grc-rated.h5 -o reports/rated
    """
    from orbitsr.compare import compare as run_compare
    from orbitsr.discover import discover as run_discovery
    from orbitsr.loadshare import load_share

    loaded = open_run(run)
    others = [open_run(r) for r in against]
    with Console(stderr=True).status(f"discovering {run}", spinner="dots"):
        found = run_discovery(loaded, engine=engine, seed=seed)
        shares = load_share(loaded) if "/planet_bearing/tangential" in loaded else None
        table = run_compare(loaded, others) if others else None
    _write_report(
        report_dir, loaded, discovery=found, loadshare=shares, comparison=table, seed=seed
    )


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
@click.option(
    "--json",
    "json_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Also write the diagnosis (schema orbitsr.gap/2) to this file.",
)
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
    with Console(stderr=True).status("diagnosing the gap", spinner="dots"):
        result = run_gap(*pair, heldout=held, train=extra)
    if json_path is not None:
        result.to_json(json_path)
    _render_gap(result.to_dict(), show_all)
    if report_dir is not None:
        _write_report(report_dir, pair[0], gap=result)


def _percent(change: float | None) -> str:
    """+12 %, 0 % (never "-0 %": rounded first), or "n/a" where the baseline lacks the line."""
    if change is None or not math.isfinite(change):
        return "n/a"
    return f"{round(change) + 0:+d} %" if round(change) else "0 %"


def _um(x: float) -> str:
    return f"{x * 1e6:.3f}"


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
    from orbitsr.convert import convert as run_convert
    from orbitsr.convert import load_map, suggest_map
    from orbitsr.io import write_run

    if suggest:
        click.echo(suggest_map(source), nl=False)
        return
    if map_path is None or output is None:
        raise click.UsageError("give --map MAP and -o OUTPUT (or --suggest to start a map)")
    if output.exists() and not force:
        raise OrbitsrError(f"{output} exists; pass --force to overwrite it")
    run, notes = run_convert(source, load_map(map_path), resample_hz=resample_hz, name=str(output))
    write_run(run, output)
    con = _console()
    con.print(
        f"wrote [bold]{output}[/bold]: {run.n_samples} samples at {run.sample_rate_hz:g} Hz, "
        f"channels {', '.join(run.data)}"
    )
    for note in notes:
        con.print(f"note: {note}")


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
    "--engine",
    default="embedded",
    show_default=True,
    help="Search backend for every run (`orbitsr engines` lists them).",
)
@click.option(
    "--json",
    "json_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Write every row (schema orbitsr.batch/1).",
)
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
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from orbitsr.batch import batch as run_batch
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
    con = _console()
    table = Table(title="component amplitude by window (µm, larger whirl)", title_justify="left")
    table.add_column("run / window")
    comps = list(dict.fromkeys(trends["component"])) if len(trends) else []
    for c in comps[:8]:
        table.add_column(escape(c), justify="right")
    for r in result.rows:
        label = f"{Path(r['run']).name} #{r['window']} ({r['start_s']:g} s)"
        if r.get("error"):
            table.add_row(label, *["-"] * len(comps[:8]))
            continue
        cells = []
        for c in comps[:8]:
            got = r["components"].get(c)
            amp = None if got is None else max(got["amplitude_m"], got["backward_amplitude_m"])
            cells.append("" if amp is None else f"{amp * 1e6:.2f}")
        table.add_row(label, *cells)
    con.print(table)
    con.print(f"{len(result.rows)} tasks in {result.seconds:.1f} s ({result.scheduler})")
    if report_dir is not None:
        first = good[0]
        n, rate = run_length(first["run"])
        window = (round(first["start_s"] * rate), min(n, round(first["end_s"] * rate)))
        _write_report(report_dir, open_run(first["run"], window=window), batch=result)
    if result.failures:
        # partial failure: the others are written and tabulated; each failure on stderr
        for r in result.failures:
            message = " ".join(f"{r['run']} window {r['window']}: {r['error']}".split())
            click.echo(f"Error: {message}", err=True)
        sys.exit(EXIT_PARTIAL)


@main.command()
def engines() -> None:
    """List the search engines, whether each can run here, and how to fix it if not.

    Never starts a download: PySR's usability is decided without importing it
    (its import would fetch Julia).
    """
    from orbitsr.search import ENGINES

    table = Table(title="search engines", title_justify="left")
    for col in ("engine", "usable", "what", "why not / fix"):
        table.add_column(col, no_wrap=col in ("engine", "usable"))
    for name, cls in ENGINES.items():
        avail = cls.availability()
        table.add_row(
            name,
            "yes" if avail.usable else "no",
            cls.description,
            "" if avail.usable else escape(f"{avail.reason}; {avail.fix}"),
        )
    _console().print(table)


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
            self.fail(
                f"{value} is {metres:g} m of probe noise: expected 0 to 1 mm. "
                f"Did you mean {value}um?",
                param,
                ctx,
            )
        return metres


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
    from orbitsr import sim

    if list_:
        table = Table(title="simulation cases", title_justify="left")
        table.add_column("case", no_wrap=True)
        table.add_column("what")
        for name, text in sim.list_cases().items():
            table.add_row(name, text)
        _console().print(table)
        return
    if case is None or output is None:
        raise click.UsageError("give a CASE and -o OUTPUT (or --list to see the cases)")
    con = Console(stderr=True)
    with con.status(f"simulating {case}", spinner="dots"):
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
    from orbitsr.sim.synth import truth_path

    con = _console()
    con.print(
        f"wrote [bold]{output}[/bold]: {run.n_samples} samples at {run.sample_rate_hz:g} Hz "
        f"({run.duration_s:g} s), truth in {truth_path(output)}"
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


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
