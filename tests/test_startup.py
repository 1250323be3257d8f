"""What the CLI imports before it answers: help, `engines` and `synth --list` load no
numerical library (how fast they start is bench/startup.py's, never a test's)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from click.testing import CliRunner

from orbitsr.cli import main

HEAVY = ("numpy", "h5py", "scipy", "sympy", "matplotlib", "rich", "pandas", "pysr")
COMMANDS = sorted(main.commands)

# Runs the CLI in a fresh interpreter, then reports its exit code and which of
# HEAVY it loaded on the last line of stderr.
PROBE = """
import json, sys
from orbitsr.cli import main
try:
    main(sys.argv[1:], prog_name="orbitsr")
except SystemExit as exc:
    code = exc.code
heavy = sorted(m for m in {heavy!r} if m in sys.modules)
sys.stderr.write("\\n" + json.dumps([code, heavy]) + "\\n")
"""


def _imports(*args: str) -> tuple[object, list[str], str]:
    res = subprocess.run(
        [sys.executable, "-c", PROBE.format(heavy=HEAVY), *args],
        capture_output=True,
        text=True,
        timeout=600,  # a hang guard only
    )
    code, heavy = json.loads(res.stderr.strip().splitlines()[-1])
    return code, heavy, res.stdout


def test_every_command_is_probed():
    assert set(COMMANDS) >= {"discover", "gap", "batch", "engines", "synth", "report", "laws"}


@pytest.mark.parametrize(
    "args",
    [("--help",), ("engines",), ("synth", "--list")] + [(c, "--help") for c in COMMANDS],
    ids=lambda a: " ".join(a),
)
def test_help_engines_and_case_list_load_no_numerical_library(args):
    code, heavy, out = _imports(*args)
    assert code in (0, None), out
    assert heavy == [], f"orbitsr {' '.join(args)} imported {heavy}"
    assert out.strip()  # and it did answer


def test_the_probe_sees_an_import_when_there_is_one(tmp_path):
    # a run file is read with h5py: the probe must report it (it is not blind)
    from orbitsr.io import write_run
    from tests.conftest import known_run

    path = write_run(known_run(seconds=5.0), tmp_path / "r.h5")
    code, heavy, _ = _imports("inspect", str(path))
    assert code in (0, None)
    assert {"h5py", "numpy"} <= set(heavy)


def test_the_case_list_is_the_simulators_own():
    from orbitsr import sim
    from orbitsr.cli.synth import builtin_cases

    assert builtin_cases() == sim.list_cases()
    listed = CliRunner().invoke(main, ["synth", "--list"])
    assert listed.exit_code == 0
    assert all(name in listed.output for name in sim.list_cases())


def test_the_engine_list_is_the_registrys_own():
    from orbitsr.engines import BUILTIN
    from orbitsr.search import ENGINES

    for name, info in BUILTIN.items():
        assert ENGINES[name].description == info.description
        assert ENGINES[name].availability() == info.availability()
    assert set(BUILTIN) <= set(ENGINES)
