"""The ``orbitsr`` group and what every command shares: errors, guards, options, rendering.

Every command is a thin layer over the Python API; any
:class:`~orbitsr.exceptions.OrbitsrError` becomes one ``Error: ...`` line on
stderr and exit code 2 (``--debug`` shows the traceback instead).
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import signal
import sys
import threading
import traceback
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from orbitsr import __version__
from orbitsr.cli import errors
from orbitsr.cli.interrupt import EXIT_INTERRUPTED
from orbitsr.cli.interrupt import interrupted as _interrupted
from orbitsr.exceptions import OrbitsrError

if TYPE_CHECKING:
    from rich.console import Console

__all__ = ["EXIT_ERROR", "EXIT_INTERRUPTED", "EXIT_PARTIAL", "main"]

EXIT_ERROR = 2
EXIT_PARTIAL = 1  # batch: some runs failed, the others were written


REPORT_OPTION = click.option(
    "--report",
    "report_dir",
    is_flag=False,
    flag_value="",
    default=None,
    metavar="[DIR]",
    help="Also write an HTML report to DIR/<command>.html (e.g. discover.html) and "
    "rewrite DIR/index.html, which links every report in DIR (default DIR: "
    "reports/<run name>).",
)


def json_option(help: str) -> Callable[[Any], Any]:
    """The ``--json FILE`` option every command has (``help`` names its schema)."""
    return click.option(
        "--json",
        "json_path",
        type=click.Path(dir_okay=False, path_type=Path),
        help=help,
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


def _report_files(ctx: click.Context, inputs: list[Path]) -> list[Path]:
    """The files ``--report DIR`` (or ``report -o DIR``) would write or rename."""
    folder = ctx.params.get("report_dir")
    if folder is None or not inputs:
        return []
    from orbitsr.report import REPORT_FILES

    where = Path(folder) if folder else Path("reports") / inputs[0].stem
    return [where / name for name in REPORT_FILES]


def _special_output(out: Path) -> None:
    """Refuse an output that exists and is a device, a FIFO or a socket."""
    from orbitsr.io.guard import input_problem

    if os.path.lexists(out) and not out.is_dir():
        problem = input_problem(out, "a file")
        if problem:
            raise OrbitsrError(
                f"{out} {problem.split(':')[0]}: orbitsr writes an output as a new regular "
                "file and would replace it; give the name of a file to write"
            )


class _Guarded(click.Command):
    """Refuses, before anything runs, an output that is an input, another output or special."""

    def invoke(self, ctx: click.Context) -> Any:
        inputs = [p for name in INPUT_PARAMS for p in _paths(ctx.params.get(name))]
        outputs = [p for name in OUTPUT_PARAMS for p in _paths(ctx.params.get(name))]
        if self.name == "synth" and outputs:  # not for --list, which must not load the simulator
            from orbitsr.sim.synth import truth_path

            outputs += [truth_path(p) for p in outputs]
        for out in outputs:
            for src in inputs:
                if _same(out, src):
                    raise click.UsageError(
                        f"{out} is also an input of this command ({src}): refusing to overwrite "
                        "it, even with --force. Write the output to another file"
                    )
        for out in _report_files(ctx, inputs):
            for src in inputs:
                if _same(out, src):
                    raise click.UsageError(
                        f"the report would write {out}, which is an input of this command "
                        f"({src}): refusing to overwrite it. Write the report to another "
                        "folder, or rename the input"
                    )
        for k, out in enumerate(outputs):
            _special_output(out)
            for other in outputs[:k]:
                if _same(out, other):
                    raise click.UsageError(
                        f"{out} is given as two outputs ({other}): one would replace the "
                        "other. Give each output its own file"
                    )
        return super().invoke(ctx)


class _Group(click.Group):
    """Turns library errors into ``Error: ...`` and exit code 2."""

    command_class = _Guarded

    def invoke(self, ctx: click.Context) -> Any:
        main_thread = threading.current_thread() is threading.main_thread()
        signals = (signal.SIGTERM, signal.SIGINT) if main_thread else ()
        previous = {sig: signal.signal(sig, _interrupted) for sig in signals}
        if main_thread and hasattr(signal, "SIGXFSZ"):  # a file-size limit: EFBIG, not death
            previous[signal.SIGXFSZ] = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        quiet = warnings.catch_warnings()
        quiet.__enter__()
        if not ctx.params.get("debug"):  # numpy's RuntimeWarnings are not the user's business
            warnings.simplefilter("ignore", RuntimeWarning)
        try:
            return super().invoke(ctx)
        except (click.exceptions.Exit, click.exceptions.Abort, click.ClickException):
            raise
        except KeyboardInterrupt:
            click.echo("Interrupted", err=True)
            ctx.exit(EXIT_INTERRUPTED)
        except OrbitsrError as exc:
            self._fail(ctx, str(exc))
        except OSError as exc:  # the file system's faults: one plain line (cli/errors.py)
            self._fail(ctx, errors.os_error_message(exc))
        except MemoryError:
            self._fail(ctx, errors.memory_error_message(ctx.invoked_subcommand))
        except Exception as exc:
            self._fail(
                ctx,
                f"unexpected {type(exc).__name__}: {exc}. This is a bug in orbitsr or an input "
                "it does not recognise as invalid; run with --debug for the traceback and "
                "please report it",
            )
        finally:
            quiet.__exit__(None, None, None)
            for sig, handler in previous.items():
                signal.signal(sig, handler)

    @staticmethod
    def _fail(ctx: click.Context, message: str) -> None:
        if ctx.find_root().params.get("debug"):
            traceback.print_exc()
        click.echo(f"Error: {' '.join(message.split())}", err=True)
        ctx.exit(EXIT_ERROR)


def _console() -> Console:
    from rich.console import Console  # rich is imported when there is output to draw

    # stdout that a closed pipe (`| head -1`) cannot stop: the command still writes its files
    from orbitsr.cli.output import stdout

    return Console(file=stdout, highlight=False, soft_wrap=True)  # type: ignore[arg-type]


def _write_json(path: Path, payload: dict[str, Any]) -> None:
    from orbitsr.io.jsonout import dump_json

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


def _write_report(report_dir: str, run: Any, name: str | None = None, **parts: Any) -> None:
    """Write DIR/<name>.html and DIR/index.html; ``name`` defaults to the part given.

    One file per command (gap=... writes gap.html), so a discover report and a
    gap report of one run live side by side.
    """
    from rich.console import Console
    from rich.markup import escape

    from orbitsr.report import write_report

    folder = Path(report_dir) if report_dir else Path("reports") / Path(run.name).stem
    command = " ".join(["orbitsr", *sys.argv[1:]])
    with Console(stderr=True).status("writing the report", spinner="dots"):
        path = write_report(folder, run, command=command, name=name, **parts)
    _console().print(
        f"report: [bold]{escape(str(path))}[/bold] "
        f"(all reports: {escape(str(path.parent / 'index.html'))})"
    )


class _EngineLines(logging.Handler):
    """The library's progress records into a status line, its warnings into stderr lines.

    Only records that carry ``progress`` (e.g. Operon's generations) and
    warnings pass; the library's other INFO records stay silent.
    """

    def __init__(self, status: Any, prefix: str) -> None:
        super().__init__(logging.INFO)
        self.status, self.prefix = status, prefix

    def emit(self, record: logging.LogRecord) -> None:
        if record.levelno >= logging.WARNING:
            click.echo(f"warning: {record.getMessage()}", err=True)
        elif getattr(record, "progress", None) is not None:
            self.status.update(f"{self.prefix}: {record.getMessage()}")


@contextlib.contextmanager
def engine_status(text: str) -> Iterator[None]:
    """A spinner on stderr saying ``text``, then the engine's progress (generation,
    best R², elapsed) and, as ``warning: ...`` lines, what the engine warns about."""
    from rich.console import Console

    package = logging.getLogger("orbitsr")
    with Console(stderr=True).status(text, spinner="dots") as status:
        handler = _EngineLines(status, text)
        level = package.level
        package.addHandler(handler)
        if package.getEffectiveLevel() > logging.INFO:
            package.setLevel(logging.INFO)
        try:
            yield
        finally:
            package.removeHandler(handler)
            package.setLevel(level)


def _percent(change: float | None) -> str:
    """+12 %, 0 % (never "-0 %": rounded first), or "n/a" where the baseline lacks the line."""
    if change is None or not math.isfinite(change):
        return "n/a"
    return f"{round(change) + 0:+d} %" if round(change) else "0 %"


def _um(x: float) -> str:
    return f"{x * 1e6:.3f}"
