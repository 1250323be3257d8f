"""Laws across runs: known laws recovered in form and constants, on data orbitsr
did not make (tests/independent/lawgen.py) and on both stage models."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from click.testing import CliRunner

import orbitsr
from orbitsr import sim
from orbitsr.cli import main
from orbitsr.exceptions import LawError
from orbitsr.law.fit import fit_form
from orbitsr.law.forms import enumerate_forms

sys.path.insert(0, str(Path(__file__).parent / "independent"))
import lawgen  # the orbitsr-free generator

F, T = sp.symbols("non_torque_load_kN torque_kNm", real=True)
HELD_TOL_M = 0.6e-6  # 2 µm AR(1) noise, 120 s runs: amplitude SE ≈ 0.05 µm; the law is
# extrapolated 50 % beyond the fitted range, where a constant's SE grows ~3x: 0.6 µm is
# ~4 LOO errors of the fitted laws


@pytest.fixture(scope="module")
def cases(tmp_path_factory: pytest.TempPathFactory) -> dict[str, list[Path]]:
    out = {}
    for name in ("constant", "linear", "phasor_sum", "quadratic", "saturating", "two_variables"):
        folder = tmp_path_factory.mktemp(name)
        out[name] = lawgen.make_runs(name, folder, n_runs=8, seconds=120, seed=1)
    return out


def _fit(files: list[Path], component: str) -> tuple[orbitsr.law.Laws, orbitsr.law.Law]:
    fitted = [f for f in files if "heldout" not in f.name]
    result = orbitsr.laws(fitted, components=[component])
    return result, result.law(component)


def _heldout(files: list[Path]) -> tuple[dict[str, float], float]:
    truth = json.loads(files[-1].with_suffix(".truth.json").read_text())
    assert "heldout" in files[-1].name
    return truth["operating_point"], truth["law"]["amplitude_m"]


def _check_heldout(result: orbitsr.law.Laws, component: str, files: list[Path]) -> None:
    op, true_amp = _heldout(files)
    pred = result.predict(component, **{v: op[v] for v in result.variables})
    assert abs(pred - true_amp) < HELD_TOL_M, (pred, true_amp)


def test_constant_law_is_a_constant(cases: dict[str, list[Path]]) -> None:
    case = lawgen.LAWS["constant"]
    result, law = _fit(cases["constant"], case.target)
    expr = law.selected.expression
    assert expr.free_symbols == set()
    assert float(expr) == pytest.approx(4.5e-5, abs=0.15e-6)
    _check_heldout(result, case.target, cases["constant"])


def test_linear_law_is_linear_with_its_constants(cases: dict[str, list[Path]]) -> None:
    case = lawgen.LAWS["linear"]
    result, law = _fit(cases["linear"], case.target)
    poly = sp.Poly(law.selected.expression, F)
    assert poly.degree() == 1
    slope, intercept = (float(c) for c in poly.all_coeffs())
    assert intercept == pytest.approx(2e-5, abs=0.15e-6)
    assert slope == pytest.approx(5e-8, rel=0.03)
    _check_heldout(result, case.target, cases["linear"])


def test_phasor_sum_is_the_square_root_of_a_quadratic(cases: dict[str, list[Path]]) -> None:
    case = lawgen.LAWS["phasor_sum"]
    result, law = _fit(cases["phasor_sum"], case.target)
    sel = law.selected
    assert sel.quantity == "phasor"
    inner = sel.expression**2
    c2, c1, c0 = (float(c) for c in sp.Poly(sp.expand(inner), F).all_coeffs())
    # |A + B F|², A = 40 µm∠0.6, B = 0.12 µm/kN∠2.6
    assert c0 == pytest.approx(1.6e-9, rel=0.01)
    assert c1 == pytest.approx(-3.99500963085e-12, rel=0.03)
    assert c2 == pytest.approx(1.44e-14, rel=0.03)
    _check_heldout(result, case.target, cases["phasor_sum"])


def test_quadratic_law_has_no_linear_term(cases: dict[str, list[Path]]) -> None:
    case = lawgen.LAWS["quadratic"]
    result, law = _fit(cases["quadratic"], case.target)
    poly = sp.Poly(sp.expand(law.selected.expression), F)
    assert poly.degree() == 2
    coeffs = dict(zip(poly.monoms(), (float(c) for c in poly.coeffs()), strict=True))
    assert coeffs.get((1,), 0.0) * 200 == pytest.approx(0.0, abs=0.2e-6)  # < 0.2 µm at ±200 kN
    assert coeffs[(2,)] == pytest.approx(5e-10, rel=0.05)
    assert coeffs[(0,)] == pytest.approx(8e-6, abs=0.2e-6)
    _check_heldout(result, case.target, cases["quadratic"])


def test_saturating_law_is_rational_with_its_constants(cases: dict[str, list[Path]]) -> None:
    case = lawgen.LAWS["saturating"]
    result, law = _fit(cases["saturating"], case.target)
    num, den = sp.fraction(sp.together(law.selected.expression))
    assert sp.Poly(num, T).degree() == 1 and sp.Poly(den, T).degree() == 1
    # a·T/(T + b): the pole at −b and the asymptote a
    pole = float(sp.solve(den, T)[0])
    asymptote = float(sp.limit(law.selected.expression, T, sp.oo))
    assert pole == pytest.approx(-150, rel=0.15)
    assert asymptote == pytest.approx(3e-5, rel=0.05)
    _check_heldout(result, case.target, cases["saturating"])


def test_two_variable_law_is_a_plane(cases: dict[str, list[Path]]) -> None:
    case = lawgen.LAWS["two_variables"]
    result, law = _fit(cases["two_variables"], case.target)
    assert set(result.variables) == {"non_torque_load_kN", "torque_kNm"}
    poly = sp.Poly(sp.expand(law.selected.expression), F, T)
    assert poly.total_degree() == 1
    assert float(poly.coeff_monomial(T)) == pytest.approx(8e-8, rel=0.05)
    assert float(poly.coeff_monomial(F)) == pytest.approx(3e-8, rel=0.05)
    _check_heldout(result, case.target, cases["two_variables"])


def test_front_members_carry_leave_one_out_errors(cases: dict[str, list[Path]]) -> None:
    result, law = _fit(cases["linear"], lawgen.LAWS["linear"].target)
    df = law.equations("amplitude_m")
    assert list(df["complexity"]) == sorted(df["complexity"])
    assert (np.diff(df["loss"]) < 0).all()  # a front: each member lowers the loss
    sel = law.selected
    # the selected law's LOO error is at the noise level; the constant's is the spread
    const = df[df["complexity"] == 1].iloc[0]
    assert sel.loo_rmse_m < 0.2e-6 < const["loo_rmse_m"]
    assert result.latex(law.component).startswith(("5", "2", "0"))


def test_enumeration_holds_each_family_once() -> None:
    forms = enumerate_forms(1, 7, 4)
    shapes = [str(f.sympy(["x"])) for f in forms]
    # sympy (x real) reads (x/√x)² as x; they differ for x < 0, where √x is undefined:
    # the only shapes printed twice are such pairs
    for shape in {s for s in shapes if shapes.count(s) > 1}:
        trees = [repr(f.tree) for f, s in zip(forms, shapes, strict=True) if s == shape]
        assert sum("sqrt" in tr or "abs" in tr for tr in trees) >= len(trees) - 1, shape
    assert {"c0", "c0*x", "c0 + c1*x", "c0 + c1/(c2 + x)", "c0 + c1*x**2"} <= set(shapes)
    # exp only of a scaled argument; no c·(c·x), no x/c
    assert "c0*exp(x)" not in shapes and "c0*c1*x" not in shapes and "x/c0" not in shapes


def test_inner_constant_is_found_globally() -> None:
    # a pole far from any start Levenberg-Marquardt would take: T/(T + 1500)
    t = np.linspace(100, 400, 9)
    y = 30 * t / (t + 1500)
    form = next(f for f in enumerate_forms(1, 7, 3) if str(f.sympy(["x"])) == "c0*x/(c1 + x)")
    fitted = fit_form(form, t[:, None], y, np.ones_like(t))
    assert fitted is not None and fitted.theta == pytest.approx(1500, rel=1e-3)


def _table2_runs(fidelity: str, loads: list[float], seconds: float) -> list[orbitsr.Run]:
    base = sim.load_case("grc-rated")
    runs = []
    for i, load in enumerate(loads):
        op = dataclasses.replace(base.operating, non_torque_load_kN=load)
        case = dataclasses.replace(base, operating=op)
        runs.append(sim.simulate(case, fidelity=fidelity, seconds=seconds, seed=i).run)
    return runs


def test_quasi_static_table2_laws_predict_an_untested_load() -> None:
    loads = [-200.0, -100.0, 0.0, 100.0, 200.0]
    # the model's rotor moment varies too (its magnitude, not monotone in the load): the
    # laws are sought in the load, the variable Table 2 varies
    runs = _table2_runs("quasi-static", loads, 120.0)
    result = orbitsr.laws(runs, variables=["non_torque_load_kN"])
    held = _table2_runs("quasi-static", [150.0], 120.0)
    truth = orbitsr.law.law_table([*runs, *held], variables=["non_torque_load_kN"])
    assert result.variables == ["non_torque_load_kN"]
    checked = 0
    for law in result.laws:
        if law.selected is None:
            continue
        measured = truth.component(law.component).amplitude_m[-1]
        pred = result.predict(law.component, non_torque_load_kN=150.0)
        assert abs(pred - measured) < max(4 * law.selected.loo_rmse_m, 0.3e-6), law.component
        checked += 1
    assert checked >= 6
    # the paper's 2p grows with the load either way (Table 2): a law that is not a constant
    two_p = result.law("main_shaft_2p").selected.expression
    assert F in two_p.free_symbols


@pytest.mark.slow
def test_dynamic_model_laws_predict_an_untested_load() -> None:
    loads = [-200.0, -100.0, 0.0, 100.0, 200.0]
    runs = _table2_runs("dynamic", [*loads, 150.0], 60.0)
    var = ["non_torque_load_kN"]
    result = orbitsr.laws(runs[:-1], variables=var, components=["main_shaft_2p"])
    held = orbitsr.law.law_table(runs, variables=var)
    law = result.law("main_shaft_2p")
    pred = result.predict("main_shaft_2p", non_torque_load_kN=150.0)
    measured = held.component("main_shaft_2p").amplitude_m[-1]
    assert abs(pred - measured) < max(4 * law.selected.loo_rmse_m, 0.3e-6)


def test_cli_writes_the_laws_and_refuses_bad_input(
    cases: dict[str, list[Path]], tmp_path: Path
) -> None:
    runs = [str(f) for f in cases["linear"] if "heldout" not in f.name]
    out = tmp_path / "laws.json"
    res = CliRunner().invoke(
        main, ["laws", *runs, "--component", "main_shaft_2p", "--json", str(out), "--all"]
    )
    assert res.exit_code == 0, res.output
    doc = json.loads(out.read_text())
    assert doc["schema"] == "orbitsr.laws/1"
    law = doc["laws"][0]
    assert law["component"] == "main_shaft_2p" and law["whirl"] == "backward"
    assert sp.Poly(sp.sympify(law["expression"]), sp.Symbol("non_torque_load_kN")).degree() == 1
    assert all(math.isfinite(m["loss"]) for m in law["pareto"])
    assert "main_shaft_2p" in res.output and "leave-one-run-out" in res.output
    # the terminal law in µm against kN, with its constants' SEs and its span
    assert "A_2p = " in res.output and "·F µm" in res.output
    assert " ± " in res.output and "supported on F from " in res.output
    # SEs in the JSON are in the unit of their values (m for the outer constants)
    for p in law["parameters"]:
        assert p["unit"] != "m" or abs(p["se"]) < 1e-5, p

    # the report: one laws.html with each law as MathML, linked from the folder's index
    rep = tmp_path / "rep"
    res = CliRunner().invoke(
        main, ["laws", *runs, "--component", "main_shaft_2p", "--report", str(rep)]
    )
    assert res.exit_code == 0, res.output
    html = (rep / "laws.html").read_text()
    assert '<section id="laws">' in html and "<math" in html and "main_shaft_2p" in html
    # it leads with the laws (no first run's spectra or kinematics before them), and the
    # MathML names the load F (not "non" with the subscript "torque_load_kN")
    assert html.index("<section") == html.index('<section id="laws">')
    assert "<mi>F</mi>" in html and "<mi>non</mi>" not in html
    assert 'href="laws.html"' in (rep / "index.html").read_text()

    res = CliRunner().invoke(main, ["laws", *runs[:2]])
    assert res.exit_code == 2 and "at least 3 runs" in res.output
    res = CliRunner().invoke(main, ["laws", *runs, "--vars", "non_torque_load"])
    assert res.exit_code == 2 and "Did you mean 'non_torque_load_kN'?" in res.output
    res = CliRunner().invoke(main, ["laws", *runs, "--component", "main_shft_2p"])
    assert res.exit_code == 2 and "Did you mean 'main_shaft_2p'?" in res.output


def test_runs_at_one_operating_point_are_refused(cases: dict[str, list[Path]]) -> None:
    one = cases["constant"][0]
    with pytest.raises(LawError, match="no operating variable varies"):
        orbitsr.laws([one, one, one])


@pytest.mark.skipif(
    importlib.util.find_spec("pyoperon") is None, reason="requires pyoperon (Linux x86_64)"
)
def test_operon_engine_gives_the_same_output_and_predicts_the_untested_load(
    cases: dict[str, list[Path]],
) -> None:
    case = lawgen.LAWS["linear"]
    fitted = [f for f in cases["linear"] if "heldout" not in f.name]
    embedded = orbitsr.laws(fitted, components=[case.target]).to_dict()
    operon = orbitsr.laws(fitted, components=[case.target], engine="operon").to_dict()
    assert operon["engine"] == "operon"
    assert set(operon["laws"][0]) == set(embedded["laws"][0])
    assert [m["quantity"] for m in operon["laws"][0]["pareto"]].count("amplitude_m") >= 1
    result = orbitsr.laws(fitted, components=[case.target], engine="operon")
    _check_heldout(result, case.target, cases["linear"])


def test_windows_of_one_run_give_the_law_of_its_varying_torque() -> None:
    """One 480 s run whose torque steps every 60 s, the 2p (backward) following it
    linearly with a fixed shaft-referred phase: written here with numpy, not orbitsr.sim."""
    rng = np.random.default_rng(5)
    fs, n = 100.0, 48000
    t = np.arange(n) / fs
    wc = 22.1 * 2 * math.pi / 60
    theta = wc * t
    torque_kNm = np.repeat(np.linspace(150.0, 400.0, 8), n // 8)
    amp_2p = 4e-6 + 3e-8 * torque_kNm
    w = (
        40e-6 * np.exp(1j * (theta + 0.4))
        + amp_2p * np.exp(-1j * (2 * theta - 1.1))
        + 1.5e-6 * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    )
    gb = orbitsr.Gearbox(99, 39, 21, 3, 20.0)
    run = orbitsr.Run(
        gb,
        fs,
        {
            "/sun/z": w.real,
            "/sun/y": w.imag,
            "/speed/main_shaft": np.full(n, wc),
            "/loads/torque": torque_kNm * 1e3,
        },
        name="ramp",
    )
    result = orbitsr.laws([run], window_s=60.0, components=["main_shaft_2p"])
    assert result.variables == ["torque_kNm"] and result.table.n_runs == 8
    law = result.law("main_shaft_2p")
    assert law.data.whirl == "backward"
    poly = sp.Poly(sp.expand(law.selected.expression), T)
    assert poly.degree() == 1
    slope, intercept = (float(c) for c in poly.all_coeffs())
    assert slope == pytest.approx(3e-8, rel=0.05) and intercept == pytest.approx(4e-6, abs=0.3e-6)
    # the phase referred back to the run's origin is the same in every window
    phases = np.angle(law.data.phasor)
    assert np.ptp(np.unwrap(phases)) < 0.05


def test_a_window_shorter_than_a_discovery_needs_is_refused(cases: dict[str, list[Path]]) -> None:
    with pytest.raises(LawError, match=r"holds 1e-07 samples .* at least 100: give --window 1 "):
        orbitsr.laws([cases["constant"][0]], window_s=1e-9)


# --- the second independent generator (tests/independent/lawgen2.py, written blind) ---

LAWGEN2_RUNS, LAWGEN2_SECONDS = 8, 60.0
# every run's amplitude SE is ~0.02-0.05 µm (0.3-0.8 µm AR(2) noise, 60 s); a law is held
# to its truth at the runs within 0.15 µm + 3 % (the law's own error, a few SEs, plus the
# 2 % a form outside the search space, a·T^0.7, may miss by over a 6:1 torque span)
LAWGEN2_TOL_UM, LAWGEN2_TOL_REL = 0.15, 0.03
LG2_SYMBOLS = {"F": "non_torque_load_kN", "T": "torque_kNm", "n": "speed_rpm"}


def _lawgen2():  # type: ignore[no-untyped-def]
    return pytest.importorskip("lawgen2", reason="tests/independent/lawgen2.py not merged")


@pytest.fixture(scope="module")
def lawgen2_laws(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple]:
    gen = _lawgen2()
    out = {}
    for case, law in gen.LAWS.items():
        folder = tmp_path_factory.mktemp(f"lg2_{case}")
        files = gen.make_runs(case, folder, LAWGEN2_RUNS, LAWGEN2_SECONDS, seed=0)
        truth = json.loads((folder / "truth.json").read_text())
        result = orbitsr.laws(files, components=[law.component])
        out[case] = (law, truth, result, result.law(law.component))
    return out


def _truth_amplitudes(truth: dict, component: str, whirl: str) -> np.ndarray:
    return np.array([math.hypot(*r["phasors_um"][component][whirl]) for r in truth["runs"]])


def _at_runs(result: orbitsr.law.Laws, component: str, truth: dict) -> np.ndarray:
    """The selected law (µm) at each run's operating point as the generator wrote it."""
    names = result.variables
    inv = {v: k for k, v in LG2_SYMBOLS.items()}
    x = np.array([[r["operating_point"][inv[v]] for v in names] for r in truth["runs"]])
    return np.asarray(result.law(component).selected.predict(x), float) * 1e6


@pytest.mark.slow
def test_lawgen2_laws_reproduce_the_truth_at_every_run(lawgen2_laws: dict) -> None:
    """Whichever whirl orbitsr tabulates (the larger on average), its selected law gives
    the true amplitude of that whirl at every run."""
    for case, (law, truth, result, found) in lawgen2_laws.items():
        want = _truth_amplitudes(truth, law.component, found.data.whirl)
        got = _at_runs(result, law.component, truth)
        tol = LAWGEN2_TOL_UM + LAWGEN2_TOL_REL * want
        text = found.law_text(result.variables)
        assert np.all(np.abs(got - want) <= tol), (case, text, got, want)
        sup = found.support  # the span is the runs' and every check passed on twice it
        assert sup is not None and found.selected.singular is None, case


@pytest.mark.slow
def test_lawgen2_forward_laws_have_the_true_form_and_constants(lawgen2_laws: dict) -> None:
    """Cases whose law is in the tabulated whirl: the form and its constants."""
    checked = 0
    for case, (law, _truth, _result, found) in lawgen2_laws.items():
        if found.data.whirl != law.whirl:
            continue
        expr = sp.expand(found.selected.expression * 1e6)
        sym = {k: sp.Symbol(v, real=True) for k, v in LG2_SYMBOLS.items()}
        used = {s.name for s in expr.free_symbols}
        p = law.params
        if case == "constant":
            assert used == set() and float(expr) == pytest.approx(p["a"], abs=0.1)
        elif case == "linear_F":
            poly = sp.Poly(expr, sym["F"])
            assert used == {LG2_SYMBOLS["F"]} and poly.degree() == 1, expr
            b, a = (float(c) for c in poly.all_coeffs())
            assert a == pytest.approx(p["a"], abs=0.1) and b == pytest.approx(p["b"], rel=0.03)
        elif case == "saturating_T":
            _, den = sp.fraction(sp.together(expr))
            assert used == {LG2_SYMBOLS["T"]}, expr
            pole = float(sp.solve(den, sym["T"])[0])
            assert pole == pytest.approx(-p["b"], rel=0.15), expr
            assert float(sp.limit(expr, sym["T"], sp.oo)) == pytest.approx(p["a"], rel=0.05)
        elif case == "speed_sq":
            assert used == {LG2_SYMBOLS["n"]}, expr
            f = sp.lambdify(sym["n"], expr)
            assert f(20.0) / 400 == pytest.approx(p["a"], rel=0.03), expr
        elif case == "inverse_n":
            assert used == {LG2_SYMBOLS["n"]}, expr
            f = sp.lambdify(sym["n"], expr)
            b = (f(12.0) - f(24.0)) / (1 / 12 - 1 / 24)
            assert b == pytest.approx(p["b"], rel=0.03)
            assert f(1e9) == pytest.approx(p["a"], abs=0.1)
        elif case == "power_T":
            # T^0.7 is not in the search space (no general power): only its values count
            assert used == {LG2_SYMBOLS["T"]}, expr
        else:
            continue
        checked += 1
    assert checked >= 6


def test_a_law_under_a_root_prints_in_micrometres_inside_it() -> None:
    """sign_change's amplitude law was printed 1e6·√(1.956e-16·F² − …): not pasteable.
    A bare root or absolute value takes the µm factor inside; a coefficient stays out."""
    from orbitsr.law.names import law_text

    f = sp.Symbol("non_torque_load_kN", real=True)
    names = ["non_torque_load_kN"]
    root = sp.sqrt(1.956e-16 * f**2 - 2.241e-14 * f + 6.419e-13)
    assert law_text(root, names) == "√(1.956e-4·F² - 0.02241·F + 0.6419)"
    assert law_text(sp.Abs(-8e-7 + 1.4e-8 * f), names) == "|0.014·F - 0.8|"
    assert law_text(1.2e-6 * sp.sqrt(f**2 + 2.32e4), names) == "1.2·√(F² + 23200)"


@pytest.mark.slow
def test_lawgen2_backward_whirl_laws_are_searched(lawgen2_laws: dict) -> None:
    """lawgen2's backward-whirl laws (abs_F, two_var, sign_change, inverse_n) sit under a
    constant forward whirl of the same line, which may be the larger: the varying smaller
    whirl has its own law (``LINE_backward``), and it gives that whirl's true amplitude at
    every run. A constant smaller whirl (every other case's) gets none."""
    backward = [c for c, (law, *_rest) in lawgen2_laws.items() if law.whirl == "backward"]
    assert len(backward) >= 4
    for case, (law, truth, result, _found) in lawgen2_laws.items():
        mine = [f for f in result.laws if f.data.line == law.component]
        whirls = {f.data.whirl: f for f in mine}
        if law.whirl == "forward":  # the backward whirl is constant in these cases
            assert [f.data.whirl for f in mine] == ["forward"], case
            continue
        assert "backward" in whirls, (case, [f.component for f in mine])
        found = whirls["backward"]
        want = _truth_amplitudes(truth, law.component, "backward")
        names = result.variables
        inv = {v: k for k, v in LG2_SYMBOLS.items()}
        x = np.array([[r["operating_point"][inv[v]] for v in names] for r in truth["runs"]])
        got = np.asarray(found.selected.predict(x), float) * 1e6
        tol = LAWGEN2_TOL_UM + LAWGEN2_TOL_REL * want
        assert np.all(np.abs(got - want) <= tol), (case, found.law_text(names), got, want)
