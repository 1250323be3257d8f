"""The engine registry, the PySR converter (no Julia needed), and a real Operon run."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import sympy as sp
from click.testing import CliRunner

from orbitsr.cli import main
from orbitsr.discovery import discover
from orbitsr.exceptions import OrbitsrError
from orbitsr.io import write_run
from orbitsr.search import ENGINES, engines, get_engine
from orbitsr.search.base import SearchBackend, SearchOutcome, SearchProblem
from orbitsr.search.project import feature_matrix, from_equations_table, outcome_from_channels
from orbitsr.search.pysr_engine import PySRSearch, find_julia
from orbitsr.sim import load_case, simulate

requires_julia = pytest.mark.skipif(
    find_julia() is None or importlib.util.find_spec("pysr") is None,
    reason="requires PySR and a Julia installation (none here; PySR cannot download one)",
)
requires_operon = pytest.mark.skipif(
    importlib.util.find_spec("pyoperon") is None,
    reason="requires pyoperon (wheels for Linux x86_64, CPython 3.11-3.13 only)",
)


@pytest.fixture(scope="module")
def clean_run():
    return simulate(load_case("grc-rated"), seconds=60.0, probe_noise_um=0.0).run


def test_registry_lists_every_backend_with_its_availability():
    avail = engines()
    assert set(avail) >= {"embedded", "pysr", "operon"}
    assert avail["embedded"].usable
    if not avail["pysr"].usable:
        assert avail["pysr"].reason and avail["pysr"].fix
        assert "pip install 'orbitsr[pysr]'" in avail["pysr"].fix or "Julia" in avail["pysr"].fix


def test_engines_command_never_imports_pysr():
    """``import pysr`` would fetch Julia; ``orbitsr engines`` must decide without it.

    How long the command takes is measured by ``bench/startup.py``, not here; the
    timeout only catches a hang (a Julia download), far above any real run.
    """
    code = (
        "import sys; from click.testing import CliRunner; from orbitsr.cli import main;"
        "r = CliRunner().invoke(main, ['engines']);"
        "print(r.exit_code, 'pysr' in sys.modules, 'juliacall' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert out.stdout.split() == ["0", "False", "False"], out.stderr


def test_engines_command_shows_the_fix(tmp_path):
    result = CliRunner().invoke(main, ["engines"])
    assert result.exit_code == 0
    assert "embedded" in result.output and "operon" in result.output
    if not PySRSearch.availability().usable:
        assert "orbitsr[pysr]" in result.output or "Julia" in result.output


def test_unknown_engine_suggests_the_nearest_and_lists_usable():
    usable = ", ".join(n for n, a in engines().items() if a.usable)
    with pytest.raises(OrbitsrError) as info:
        get_engine("pyrs")
    assert (
        str(info.value) == f"unknown engine 'pyrs'. Did you mean 'pysr'? Available here: {usable}"
    )


@pytest.mark.skipif(PySRSearch.availability().usable, reason="PySR is usable on this machine")
def test_unusable_pysr_says_why_and_how_to_fix():
    with pytest.raises(OrbitsrError, match="engine 'pysr' cannot run here"):
        get_engine("pysr")


def test_pysr_without_julia_is_unusable_without_importing_it(monkeypatch):
    import orbitsr.engines as engine  # where the availability is decided

    real = importlib.util.find_spec
    monkeypatch.setattr(
        engine.importlib.util, "find_spec", lambda name: object() if name == "pysr" else real(name)
    )
    monkeypatch.setattr(engine, "find_julia", lambda: None)
    avail = PySRSearch.availability()
    assert not avail.usable
    assert "Julia" in avail.reason and "PATH" in avail.fix
    assert "pysr" not in sys.modules


def test_pysr_options_follow_the_issue(clean_run):
    from orbitsr import Kinematics
    from orbitsr.search.linear import Data

    kin = Kinematics.from_run(clean_run)
    data = Data(clean_run.sun_z + 1j * clean_run.sun_y, kin.carrier_angle, clean_run.time)
    opts = PySRSearch(niterations=7, maxsize=25).regressor_options(
        SearchProblem(data=data, kin=kin, terms=(), seed=3, time_budget_s=30.0)
    )
    assert opts["binary_operators"] == ["+", "-", "*"]
    assert set(opts["unary_operators"]) == {"cos", "sin"}
    assert opts["nested_constraints"]["cos"] == {"cos": 0, "sin": 0}
    assert opts["maxsize"] == 25 and opts["niterations"] == 7
    assert opts["timeout_in_seconds"] == 30.0
    assert opts["random_state"] == 3 and opts["deterministic"] and opts["parallelism"] == "serial"


class TableBackend(SearchBackend):
    """Replays hand-built PySR ``equations_`` tables through the converter."""

    name = "table"

    def __init__(self, z_table: pd.DataFrame, y_table: pd.DataFrame) -> None:
        self.tables = (z_table, y_table)

    def search(self, problem: SearchProblem) -> SearchOutcome:
        names, x = feature_matrix(problem.kin, problem.data)
        z, y = (from_equations_table(t, names, x) for t in self.tables)
        return outcome_from_channels(problem, z, y, "pysr")


def _table(rows):
    th_c, th_s = sp.symbols("theta_C theta_S")
    out = []
    for complexity, loss, expr in rows:
        e = sp.sympify(expr, locals={"theta_C": th_c, "theta_S": th_s})
        out.append(
            {
                "complexity": complexity,
                "loss": loss,
                "equation": expr,
                "score": 0.0,
                "sympy_format": e,
            }
        )
    return pd.DataFrame(out)


def test_pysr_equations_table_converts_to_a_front_and_selects_best(clean_run):
    # what PySR writes for this orbit: a constant, then 1p, then 1p + 2p; 2p as sin*sin
    z = _table(
        [
            (1, 1.6e-9, "7.4e-5"),
            (6, 2.3e-10, "7.4e-5 + 5.35e-5*cos(theta_C + 1.32)"),
            (
                14,
                4.0e-11,
                "7.4e-5 + 5.35e-5*cos(theta_C + 1.32) + 3.6e-5*sin(theta_C)*sin(theta_C - 1.55)",
            ),
        ]
    )
    y = _table(
        [
            (1, 1.6e-9, "-1.3e-5"),
            (6, 2.3e-10, "-1.3e-5 + 5.35e-5*sin(-theta_C + 1.82)"),
            (14, 4.0e-11, "-1.3e-5 + 5.35e-5*sin(-theta_C + 1.82) + 1.8e-5*sin(2*theta_C - 1.55)"),
        ]
    )
    result = discover(clean_run, engine=TableBackend(z, y))
    df = result.equations_
    assert list(df["complexity"]) == [1, 6, 14]  # PySR's own complexity kept
    assert df["loss"].iloc[2] == pytest.approx(4.0e-11)
    assert df["components"].iloc[1] == ["carrier_1p"]
    # sin(x) sin(x - c) = (cos(c) - cos(2x - c)) / 2: the projection labels it 2p
    assert "main_shaft_2p" in df["components"].iloc[2]
    assert isinstance(df["sympy_format"].iloc[2], sp.Expr)
    assert [t.component for t in result.selected.terms] == ["carrier_1p", "main_shaft_2p"]
    assert result.engine == "table"


def test_converter_refuses_a_table_without_pysr_columns(clean_run):
    with pytest.raises(OrbitsrError, match="lacks column"):
        from_equations_table(pd.DataFrame({"equation": ["x"]}), ["theta_C"], np.zeros((3, 1)))


def test_converter_refuses_unknown_variables():
    table = pd.DataFrame([{"complexity": 3, "loss": 1.0, "equation": "cos(x9)"}])
    with pytest.raises(OrbitsrError, match="x9"):
        from_equations_table(table, ["theta_C"], np.zeros((3, 1)))


class FailingBackend(SearchBackend):
    name = "failing"

    def search(self, problem: SearchProblem) -> SearchOutcome:
        raise OrbitsrError("engine 'failing' failed: timed out after 0.1 s")


def test_a_failing_engine_is_one_error_line_and_no_json(tmp_path, monkeypatch, clean_run):
    monkeypatch.setitem(ENGINES, "failing", FailingBackend)
    path = write_run(clean_run, tmp_path / "r.h5")
    out = tmp_path / "d.json"
    result = CliRunner().invoke(
        main, ["discover", str(path), "--engine", "failing", "--json", str(out)]
    )
    assert result.exit_code == 2
    assert result.stderr.strip() == "Error: engine 'failing' failed: timed out after 0.1 s"
    assert not out.exists()


@requires_operon
def test_operon_finds_the_carrier_1p_and_its_front_parses(clean_run):
    from orbitsr.search import OperonSearch

    result = discover(clean_run, engine=OperonSearch(generations=15, population_size=200), seed=1)
    df = result.equations_
    assert any("carrier_1p" in comps for comps in df["components"])
    assert "carrier_1p" in [t.component for t in result.selected.terms]
    for expr in df["sympy_format"]:
        assert isinstance(expr, sp.Expr)
        assert expr.free_symbols <= {
            sp.Symbol(s.symbol) for s in result.kinematics.sources.values()
        }
    doc = json.loads(result.to_json())
    assert doc["engine"] == "operon"


@requires_operon
def test_operon_is_deterministic_for_a_seed(clean_run):
    from orbitsr.search import OperonSearch

    a = discover(clean_run, engine=OperonSearch(generations=5, population_size=100), seed=4)
    b = discover(clean_run, engine=OperonSearch(generations=5, population_size=100), seed=4)
    assert list(a.equations_["equation"]) == list(b.equations_["equation"])


@requires_julia
def test_pysr_end_to_end(clean_run):
    result = discover(clean_run, engine=PySRSearch(niterations=20), seed=0)
    assert "carrier_1p" in [t.component for t in result.selected.terms]
