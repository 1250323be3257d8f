"""`orbitsr laws` and `orbitsr.laws` against careless and hostile input: every
refusal is one ``Error:`` line with exit code 2, every result a finite law."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import sympy as sp
from click.testing import CliRunner, Result

import orbitsr
from orbitsr.cli import main
from orbitsr.exceptions import LawError

sys.path.insert(0, str(Path(__file__).parent / "independent"))
import lawgen  # the orbitsr-free generator


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    folder = tmp_path_factory.mktemp("hostile")
    return lawgen.make_runs("linear", folder, n_runs=5, seconds=60, seed=0, heldout=False)


def _variant(runs: list[Path], folder: Path, index: int, edit: object) -> list[Path]:
    """A copy of ``runs`` with run ``index`` edited in place by ``edit(h5file)``."""
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for i, src in enumerate(runs):
        dst = folder / src.name
        shutil.copy(src, dst)
        if i == index:
            with h5py.File(dst, "r+") as f:
                edit(f)  # type: ignore[operator]
        out.append(dst)
    return out


def _laws(*args: object) -> Result:
    return CliRunner().invoke(main, ["laws", *map(str, args)])


def assert_refused(result: Result, *words: str) -> str:
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error: "), result.stderr
    assert "unexpected" not in lines[0] and "Warning" not in result.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def _strict_json(path: Path) -> dict:
    def no_constant(token: str) -> None:
        raise AssertionError(f"{token} in the JSON")

    return json.loads(path.read_text(), parse_constant=no_constant)


@pytest.mark.parametrize("value", ["", " , ", ","])
def test_vars_naming_nothing_is_refused(runs: list[Path], value: str) -> None:
    assert_refused(_laws(*runs, "--vars", value), "--vars names no operating variable")


def test_the_same_run_twice_is_refused(runs: list[Path], tmp_path: Path) -> None:
    assert_refused(
        _laws(runs[0], runs[0], runs[1], runs[2]), "given twice", "leave the repeat out"
    )
    copy = tmp_path / "copy.h5"
    shutil.copy(runs[1], copy)
    assert_refused(_laws(*runs[:3], copy), "same /sun samples", str(runs[1]))


def test_a_constant_variable_in_vars_is_refused(runs: list[Path]) -> None:
    assert_refused(_laws(*runs, "--vars", "torque_kNm"), "torque_kNm", "325 in every run")


def test_a_component_given_twice_is_one_law(runs: list[Path], tmp_path: Path) -> None:
    out = tmp_path / "laws.json"
    res = _laws(*runs, "--component", "carrier_1p", "--component", "carrier_1p", "--json", out)
    assert res.exit_code == 0, res.output
    assert [law["component"] for law in _strict_json(out)["laws"]] == ["carrier_1p"]


def test_an_absurd_load_is_refused_without_warnings(runs: list[Path], tmp_path: Path) -> None:
    bad = _variant(runs, tmp_path, 2, lambda f: f.attrs.__setitem__("non_torque_load_kN", 1e300))
    assert_refused(_laws(*bad), bad[2].name, "non_torque_load_kN", "1e+300", "units")


def test_a_variable_missing_in_one_run_is_named(runs: list[Path], tmp_path: Path) -> None:
    bad = _variant(runs, tmp_path, 1, lambda f: f.attrs.__delitem__("non_torque_load_kN"))
    assert_refused(_laws(*bad), "non_torque_load_kN: 4 of 5 runs")
    assert_refused(_laws(*bad, "--vars", "non_torque_load_kN"), "missing in 1 of 5", bad[1].name)


def test_a_run_with_an_all_zero_orbit_is_refused(runs: list[Path], tmp_path: Path) -> None:
    def zero(f: h5py.File) -> None:
        for c in ("y", "z"):
            f[f"sun/{c}"][...] = 0.0

    bad = _variant(runs, tmp_path, 3, zero)
    assert_refused(_laws(*bad), bad[3].name, "/sun/y is 0 m at every sample")


def test_three_runs_find_the_line(runs: list[Path], tmp_path: Path) -> None:
    """At the minimum of three runs the law a + b·F (one degree of freedom) is searched,
    not only one-constant laws: 10, 15, 20 µm at −200, −100, 0 kN are not a constant."""
    out = tmp_path / "three.json"
    res = _laws(*runs[:3], "--component", "main_shaft_2p", "--json", out)
    assert res.exit_code == 0, res.output
    (law,) = _strict_json(out)["laws"]
    expr = sp.sympify(law["expression"])
    f = sp.Symbol("non_torque_load_kN")
    assert expr.free_symbols == {f}
    assert abs(float(expr.subs(f, 100.0)) - 25e-6) < 1e-6  # the truth: 20 µm + 0.05 µm/kN·F


def test_windows_of_one_run_warn_nothing(runs: list[Path]) -> None:
    # windows of one run at one load (only the speed ripple varies): the polish of a
    # carrier_1p law once overflowed in its covariance (RuntimeWarning)
    res = _laws(runs[0], "--window", "10", "--component", "carrier_1p")
    assert res.exit_code == 0, (res.output, res.exception)
    assert "Warning" not in res.stderr


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"runs": None}, "runs must be a list"),
        ({"runs": "rated.h5"}, "runs must be a list"),
        ({"max_complexity": 9.5}, "max_complexity must be a whole number"),
        ({"max_complexity": float("nan")}, "max_complexity must be a whole number"),
        ({"window_s": "10"}, "window_s must be a positive number"),
        ({"variables": [1]}, "variables must be names"),
        ({"variables": []}, "names no operating variable"),
        ({"components": []}, "components names no component"),
    ],
)
def test_api_refuses_wrong_types(runs: list[Path], kwargs: dict, words: str) -> None:
    kwargs = {"runs": runs, **kwargs}
    with pytest.raises(LawError, match=words):
        orbitsr.laws(kwargs.pop("runs"), **kwargs)


def test_api_takes_a_comma_separated_string(runs: list[Path]) -> None:
    result = orbitsr.laws(runs, variables="non_torque_load_kN", components="carrier_1p")
    assert result.variables == ["non_torque_load_kN"]
    assert [law.component for law in result.laws] == ["carrier_1p"]
    assert np.isfinite(result.predict("carrier_1p", non_torque_load_kN=50.0))


def test_sigint_leaves_nothing(runs: list[Path], tmp_path: Path) -> None:
    out = tmp_path / "laws.json"
    argv = ["laws", *map(str, runs), "--window", "5", "--json", str(out)]
    proc = subprocess.Popen(
        [sys.executable, "-c", "from orbitsr.cli import main; main()", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "COLUMNS": "100"},
    )
    time.sleep(3.5)  # the search takes ~15 s
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "Interrupted"
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_housing_fixed_probes_are_refused_by_laws_and_gap() -> None:
    """Seen from the housing a backward carrier 1p is the constant offset and one line's
    two whirls are two terms: laws and gap refuse such runs with one clear line."""
    from orbitsr.diagnose import gap
    from orbitsr.exceptions import GapError

    gb = orbitsr.Gearbox(99, 39, 21, 3, 20.0)
    n, fs, wc = 6000, 100.0, 22.1 * 2 * np.pi / 60
    t = np.arange(n) / fs
    runs = []
    for k, load in enumerate((-100.0, 0.0, 100.0)):
        w = (40e-6 + 0.05e-6 * load) * np.exp(2j * wc * t) + 1e-7 * np.exp(1j * k * t)
        runs.append(
            orbitsr.Run(
                gb,
                fs,
                {"/sun/z": w.real, "/sun/y": w.imag, "/speed/main_shaft": np.full(n, wc)},
                non_torque_load_kN=load,
                sun_frame="fixed",
                name=f"fixed{k}.h5",
            )
        )
    with pytest.raises(
        LawError, match=r"fixed0.h5 has housing-fixed sun probes .*`orbitsr discover`"
    ):
        orbitsr.laws(runs)
    with pytest.raises(GapError, match=r"housing-fixed sun probes .*the gap diagnosis"):
        gap(runs[0], runs[1])
