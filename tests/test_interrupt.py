"""Ctrl-C and SIGTERM: at any moment of any command, exit 130, ``Interrupted``, no
traceback, no partial output; an Operon search included, in the CLI and in the library.

How fast the process ends after the signal is measured by bench/interrupt.py;
the timeouts here only catch a hang (a search that ignores the signal).
"""

from __future__ import annotations

import importlib.util
import itertools
import logging
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from orbitsr.cli import main

requires_operon = pytest.mark.skipif(
    importlib.util.find_spec("pyoperon") is None,
    reason="requires pyoperon (wheels for Linux x86_64, CPython 3.11-3.13 only)",
)
HANG = 300  # seconds: a hang guard, far above any real exit
# the console script, as users run it (python -m adds runpy's start-up before ours)
_SCRIPT = Path(sys.executable).with_name("orbitsr")
ORBITSR = [str(_SCRIPT)] if _SCRIPT.is_file() else [sys.executable, "-m", "orbitsr.cli"]


def _before_orbitsr(err: str) -> bool:
    """A KeyboardInterrupt in the interpreter's own start-up, before orbitsr's first line.

    No Python code can catch an interrupt that lands while the interpreter itself
    starts (site, encodings, runpy); orbitsr/__init__.py installs the exit-130
    handler in its first lines, so a traceback without an orbitsr frame is that.
    """
    return "KeyboardInterrupt" in err and "orbitsr" not in err.replace(str(_SCRIPT), "")


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    from orbitsr.io import write_run
    from orbitsr.sim import load_case, simulate
    from tests.test_convert import MAP_HEAD, _rig

    folder = tmp_path_factory.mktemp("interrupt")
    a = write_run(simulate(load_case("grc-rated"), seconds=300.0).run, folder / "a.h5")
    b = write_run(simulate(load_case("grc-m200kN"), seconds=300.0).run, folder / "b.h5")
    rig = _rig(folder, n=20000)
    map_path = folder / "rig.map.toml"
    map_path.write_text(MAP_HEAD.format(run="", n_planets="3", scale=""))
    return {"a": a, "b": b, "rig": rig, "map": map_path}


def _command(name: str, runs: dict[str, Path], out: Path) -> list[str]:
    a, b = str(runs["a"]), str(runs["b"])
    return {
        "batch": [
            "batch",
            a,
            b,
            "--window",
            "30",
            "--workers",
            "1",
            "--json",
            str(out / "b.json"),
        ],
        "compare": ["compare", a, b, "--csv", str(out / "c.csv")],
        "convert": [
            "convert",
            str(runs["rig"]),
            "--map",
            str(runs["map"]),
            "-o",
            str(out / "c.h5"),
        ],
        "discover": ["discover", a, "--json", str(out / "d.json")],
        "engines": ["engines"],
        "gap": ["gap", a, b, "--json", str(out / "g.json")],
        "inspect": ["inspect", a, "--json", str(out / "i.json")],
        "laws": ["laws", a, b, "--json", str(out / "l.json")],
        "loadshare": ["loadshare", a, "--json", str(out / "s.json")],
        "report": ["report", a, "-o", str(out / "report")],
        "synth": ["synth", "grc-rated", "-o", str(out / "s.h5"), "--seconds", "20000"],
    }[name]


def _interrupt(args: list[str], after_s: float, sig: int = signal.SIGINT):
    """Start ``orbitsr ARGS``, send ``sig`` after ``after_s``; (exit code, stderr, ran on)."""
    proc = subprocess.Popen(
        [*ORBITSR, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(after_s)
    running = proc.poll() is None
    if running:
        proc.send_signal(sig)
    _, err = proc.communicate(timeout=HANG)
    return proc.returncode, err, running


def test_every_command_is_covered():
    assert set(main.commands) == {
        "batch",
        "compare",
        "convert",
        "discover",
        "engines",
        "gap",
        "inspect",
        "laws",
        "loadshare",
        "report",
        "synth",
    }


@pytest.mark.parametrize("module", ["orbitsr.io.atomic", "multiprocessing"])
def test_an_interrupt_while_a_module_is_half_imported_exits_130(monkeypatch, capsys, module):
    """The handler's clean-up finds a module in ``sys.modules`` whose functions are not
    defined yet (the signal landed inside its import: CI saw an AttributeError, exit 2)."""
    import types

    from orbitsr.cli import interrupt

    monkeypatch.setitem(sys.modules, module, types.ModuleType(module))
    codes: list[int] = []

    def _exit(code: int) -> None:
        codes.append(code)
        raise SystemExit(code)

    monkeypatch.setattr(interrupt.os, "_exit", _exit)
    with pytest.raises(SystemExit):
        interrupt.interrupted(signal.SIGINT, None)
    assert codes == [130]
    assert capsys.readouterr().err == "Interrupted\n"


@pytest.mark.slow
@pytest.mark.parametrize("after_s", [0.1, 0.3, 1.0])
@pytest.mark.parametrize("command", sorted(main.commands))
def test_ctrl_c_at_any_moment_is_exit_130_without_a_traceback(tmp_path, runs, command, after_s):
    out = tmp_path / "out"
    out.mkdir()
    code, err, running = _interrupt(_command(command, runs, out), after_s)
    if _before_orbitsr(err):
        pytest.skip(f"SIGINT at {after_s} s landed in Python's own start-up (a loaded machine)")
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    # nothing half-written: no output at all, or only whole files written before
    assert not list(out.rglob(".*.part")), list(out.rglob("*"))
    if running and code != 0:
        assert code == 130, err
        assert err.strip().splitlines()[-1] == "Interrupted", err
    else:  # a quick command that had answered already (or was exiting: a signal in
        # the interpreter's teardown is ignored, never a death by SIGINT, exit -2)
        assert code == 0, err
        assert "Interrupted" not in err


@requires_operon
@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_operon_search_is_interrupted_mid_search(tmp_path, runs, sig):
    out = tmp_path / "d.json"
    args = ["discover", str(runs["a"]), "--engine", "operon", "--json", str(out)]
    code, err, running = _interrupt(args, 5.0, sig)
    assert running, "the search ended before the signal (at 5 s)"
    assert code == 130, err
    assert err.strip().splitlines()[-1] == "Interrupted"
    assert "Traceback" not in err
    assert not out.exists() and not list(tmp_path.glob(".*.part"))


@pytest.fixture(scope="module")
def short_run():
    from orbitsr.sim import load_case, simulate

    return simulate(load_case("grc-rated"), seconds=60.0, probe_noise_um=0.0).run


_NOTEBOOK_INTERRUPT = """
import _thread, signal, threading, time
# a notebook's kernel has Python's Ctrl-C handler; a process started in the background
# (CI's) inherits SIGINT ignored, and interrupt_main then does nothing at all
signal.signal(signal.SIGINT, signal.default_int_handler)
from orbitsr.discovery import discover
from orbitsr.search import OperonSearch
from orbitsr.sim import load_case, simulate

run = simulate(load_case("grc-rated"), seconds=60.0, probe_noise_um=0.0).run
timer = threading.Timer(1.0, _thread.interrupt_main)
timer.start()
try:
    discover(run, engine=OperonSearch(generations=100_000, population_size=200))
    print("NOT INTERRUPTED")
except KeyboardInterrupt:
    workers = [t for t in threading.enumerate() if t.name.startswith("operon-")]
    for t in workers:  # the search stops at its next generation, not after 100 000
        t.join(300)
    print("STOPPED" if not any(t.is_alive() for t in workers) else "STILL RUNNING")
"""


@requires_operon
def test_an_operon_search_in_the_library_raises_keyboardinterrupt_and_stops():
    """What Ctrl-C does to a notebook: KeyboardInterrupt in the main thread, mid-search.

    In a fresh interpreter: in the test session, earlier tests' Operon runs and signal
    handling make the search's timing (and so where the interrupt lands) depend on order.
    It was flaky (an xfail) until 2026-12-20: CI starts the suite in the background, so
    SIGINT arrived ignored, Python then installs no Ctrl-C handler and
    ``_thread.interrupt_main`` does nothing (the script printed NOT INTERRUPTED). The
    script now installs the handler a notebook's kernel has.
    """
    out = subprocess.run(
        [sys.executable, "-c", _NOTEBOOK_INTERRUPT],
        capture_output=True,
        text=True,
        timeout=HANG,
    )
    # (the interpreter's exit after it may abort in pyoperon's C++ teardown, "terminate
    # called without an active exception": what is tested is the interrupt and the stop)
    lines = out.stdout.strip().splitlines()
    assert lines and lines[-1] == "STOPPED", out.stdout + out.stderr[-2000:]


@requires_operon
def test_operon_reports_every_generation_with_its_best_r2(short_run, caplog, monkeypatch):
    import numpy as np

    from orbitsr.discovery import discover
    from orbitsr.search import OperonSearch, operon_run

    fitted = {}
    real_fit = operon_run.fit

    def keep(reg, x, y, *, label, generations=None):
        fitted[label] = (real_fit(reg, x, y, label=label, generations=generations), y)
        return fitted[label][0]

    monkeypatch.setattr(operon_run, "fit", keep)
    with caplog.at_level(logging.INFO, logger="orbitsr.search.operon_run"):
        discover(short_run, engine=OperonSearch(generations=4, population_size=100), seed=1)
    progress = [r.progress for r in caplog.records if hasattr(r, "progress")]
    for channel in "zy":
        mine = [p for p in progress if p["channel"] == channel]
        assert [p["generation"] for p in mine] == [0, 1, 2, 3, 4]
        best = [p["best_r2"] for p in mine]
        assert all(b >= a for a, b in itertools.pairwise(best))  # the front only improves
        # the last line's R² is the final front's best, 1 - MSE / var(y)
        reg, y = fitted[channel]
        front = max(1.0 - s["mean_squared_error"] / np.var(y) for s in reg.pareto_front_)
        assert best[-1] == pytest.approx(front, rel=1e-3, abs=1e-6)


@requires_operon
def test_operon_has_a_bounded_default_budget_stated_in_help():
    from orbitsr.engines import BUILTIN
    from orbitsr.search import OperonSearch
    from orbitsr.search.base import SearchProblem

    budget = BUILTIN["operon"].default_budget_s
    assert budget is not None and budget > 0
    problem = SearchProblem(data=None, kin=None, terms=())  # type: ignore[arg-type]
    opts = OperonSearch().regressor_options(problem, sigma=1e-6)
    assert opts["max_time"] == int(budget / 2)  # two channels share it
    given = SearchProblem(data=None, kin=None, terms=(), time_budget_s=10.0)  # type: ignore[arg-type]
    assert OperonSearch().regressor_options(given, sigma=1e-6)["max_time"] == 5
    text = CliRunner().invoke(main, ["discover", "--help"]).output
    assert f"operon {budget:g} s" in " ".join(text.split())


@requires_operon
def test_operon_warnings_are_our_lines_not_pyoperons(tmp_path, short_run):
    from orbitsr.io import write_run

    path = write_run(short_run, tmp_path / "r.h5")
    result = CliRunner().invoke(
        main, ["discover", str(path), "--engine", "operon", "--budget", "2"]
    )
    assert result.exit_code == 0, result.stderr
    assert "UserWarning" not in result.stderr
    assert "Model contains no variables" not in result.stderr
    assert "operon engine" in result.output
