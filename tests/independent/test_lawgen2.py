"""Known-answer tests of the independent law generator ``lawgen2`` (numpy and h5py only).

The files are read back with a reader written here from run-format.md, the carrier angle
is integrated from the written speed, and every line is fitted by complex least squares.
The expected amplitudes come from the laws as typed out below (not from the generator's
``Law.value``), and the tolerance from the AR(2) noise spectrum at each line's frequency.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import h5py
import numpy as np
import pytest

from tests.independent import lawgen2

# The laws as their docstrings state them: independent of the generator's eval of templates.
EXPECTED = {
    "constant": lambda F, T, n: 11.0,
    "linear_F": lambda F, T, n: 4.0 + 0.012 * F,
    "abs_F": lambda F, T, n: 1.2 + 0.016 * abs(F),
    "power_T": lambda F, T, n: 0.12 * T**0.7,
    "saturating_T": lambda F, T, n: 8.0 * T / (T + 100.0),
    "two_var": lambda F, T, n: 3.0 + 0.008 * F + 0.015 * T,
    "speed_sq": lambda F, T, n: 0.006 * n**2,
    "sign_change": lambda F, T, n: -0.8 + 0.014 * F,
    "inverse_n": lambda F, T, n: 0.5 + 40.0 / n,
}
ORDER = {
    "carrier_1p": 1.0,
    "main_shaft_2p": 2.0,
    "planet_runout": 99.0 / 39.0,
    "sun_2p": 2.0 * (1.0 + 99.0 / 21.0),
    "mesh": 99.0,
}
TO_UM = {None: 1e6, "um": 1.0, "mm": 1e3}
TO_RAD_S = {None: 2 * math.pi / 60, "rad/s": 1.0, "Hz": 2 * math.pi}
TO_KNM = {None: 1e-3, "kN·m": 1.0}
N_RUNS = 8


def _text(value) -> str:
    if isinstance(value, bytes | np.bytes_):
        return bytes(value).decode("utf-8")
    return str(value)


def _units(ds) -> str | None:
    return _text(ds.attrs["units"]) if "units" in ds.attrs else None


def read_run(path: Path) -> dict:
    """Read one run the way run-format.md describes it, checking the rules on the way."""
    with h5py.File(path, "r") as h:
        a = h.attrs
        assert _text(a["format"]) == "orbitsr-run"
        assert int(a["format_version"]) == 1
        assert np.issubdtype(np.asarray(a["format_version"]).dtype, np.integer)
        fs = float(a["sample_rate_hz"])
        assert fs > 0
        assert _text(a["source"]) in ("measured", "simulated", "synthetic")
        gb = h["gearbox"].attrs
        ring, planet, sun = int(gb["ring_teeth"]), int(gb["planet_teeth"]), int(gb["sun_teeth"])
        assert (ring, planet, sun, int(gb["n_planets"])) == (99, 39, 21, 3)
        assert ring == sun + 2 * planet
        assert float(gb["pressure_angle_deg"]) == 20.0
        if "planet_angles_deg" in gb:
            assert np.allclose(gb["planet_angles_deg"], [0.0, 120.0, 240.0])
        if "planet_names" in gb:
            assert [_text(x) for x in gb["planet_names"]] == ["A", "B", "C"]
        assert _text(h["sun"].attrs["frame"]) == "carrier"
        series = {}
        for name in ("sun/y", "sun/z", "speed/main_shaft", "loads/torque", "speed/sun", "time"):
            if name in h:
                ds = h[name]
                data = ds[()]
                assert data.ndim == 1 and data.size >= 2, name
                assert np.issubdtype(data.dtype, np.floating), name
                assert np.all(np.isfinite(data)), name
                series[name] = (data.astype(float), _units(ds))
        n = series["sun/y"][0].size
        assert all(d.size == n for d, _ in series.values())
        assert series["sun/y"][1] == series["sun/z"][1]
        w = (series["sun/z"][0] + 1j * series["sun/y"][0]) * TO_UM[series["sun/z"][1]]
        speed, unit = series["speed/main_shaft"]
        omega = speed * TO_RAD_S[unit]
        if "speed/sun" in series:
            sun_speed, sun_unit = series["speed/sun"]
            assert np.allclose(sun_speed * TO_RAD_S[sun_unit], omega * (1 + ring / sun))
        if "time" in series:
            t = series["time"][0]
            assert np.all(np.diff(t) > 0) and t[0] == 0.0
            assert np.allclose(np.diff(t), 1 / fs, rtol=1e-6, atol=0)
        torque, t_unit = series["loads/torque"]
        return {
            "w": w,
            "omega": omega,
            "fs": fs,
            "F": float(a["non_torque_load_kN"]),
            "T": float(np.mean(torque * TO_KNM[t_unit])),
            "n": float(np.mean(omega) * 60 / (2 * math.pi)),
            "units": (series["sun/z"][1], unit, t_unit),
        }


def fit_lines(run: dict) -> tuple[dict, np.ndarray]:
    """Complex least squares of the offset and all ten lines; returns phasors and residual."""
    dt = 1.0 / run["fs"]
    om = run["omega"]
    theta = np.concatenate([[0.0], np.cumsum(0.5 * (om[1:] + om[:-1]) * dt)])
    cols, keys = [np.ones_like(theta, dtype=complex)], [("offset", "")]
    for comp, q in ORDER.items():
        fwd = np.exp(1j * q * theta)
        cols += [fwd, fwd.conj()]
        keys += [(comp, "forward"), (comp, "backward")]
    a = np.stack(cols, axis=1)
    # Normal equations: the 11 columns are near-orthogonal over >40 revolutions, and this is
    # several times faster than an SVD of the tall matrix.
    coef = np.linalg.solve(a.conj().T @ a, a.conj().T @ run["w"])
    return dict(zip(keys, coef, strict=True)), run["w"] - a @ coef


def amplitude_se(noise: dict, freq_hz: float, fs: float, n: int) -> float:
    """Standard error (µm) of one line's amplitude in AR(2) noise on both axes."""
    w = 2 * math.pi * freq_hz / fs
    z = np.exp(-1j * w)
    s = noise["innovation_std_um"] ** 2 / abs(1 - noise["a1"] * z - noise["a2"] * z * z) ** 2
    return math.sqrt(s / n)


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("lawgen2")
    out = {}
    for case in lawgen2.LAWS:
        paths = lawgen2.make_runs(case, root / case, n_runs=N_RUNS, seconds=60.0, seed=3)
        truth = json.loads((root / case / "truth.json").read_text())
        runs = [read_run(p) for p in paths]
        fits = [fit_lines(r) for r in runs]
        out[case] = {"paths": paths, "truth": truth, "runs": runs, "fits": fits}
    return out


def test_cases_cover_the_required_laws():
    laws = lawgen2.LAWS
    assert len(laws) >= 8
    assert set(EXPECTED) == set(laws)
    assert laws["constant"].variables == ()
    assert laws["two_var"].variables == ("F", "T")
    assert laws["speed_sq"].variables == ("n",)
    assert laws["sign_change"].signed
    for law in laws.values():
        assert law.component in ORDER and law.whirl in ("forward", "backward")
        assert math.isclose(law.order, ORDER[law.component])
    # Law.value (the generator's eval of its template) agrees with the laws typed out here.
    for case, law in laws.items():
        for F, T, n in [(-200.0, 100.0, 15.0), (0.0, 300.0, 22.1), (150.0, 50.0, 20.0)]:
            assert math.isclose(law.value(F, T, n), EXPECTED[case](F, T, n), rel_tol=1e-12)


def test_expr_is_sympy_parsable_and_equals_the_law():
    sympy = pytest.importorskip("sympy", reason="sympy parses the law strings")
    F, T, n = sympy.symbols("F T n")
    for case, law in lawgen2.LAWS.items():
        e = sympy.sympify(law.expr, locals={"F": F, "T": T, "n": n})
        assert {str(s) for s in e.free_symbols} == set(law.variables), case
        for pt in [(-200.0, 100.0, 15.0), (120.0, 330.0, 23.0)]:
            got = float(e.subs({F: pt[0], T: pt[1], n: pt[2]}))
            assert math.isclose(got, EXPECTED[case](*pt), rel_tol=1e-12), case


def test_default_points_span_the_ranges_and_are_not_collinear():
    for case in lawgen2.LAWS:
        for n_runs in (3, 8, 12):
            pts = lawgen2.default_points(case, n_runs)
            f = np.array([p["F"] for p in pts])
            t = np.array([p["T"] for p in pts])
            assert f.min() == -250.0 and f.max() == 250.0
            if n_runs >= 8:
                assert abs(np.corrcoef(f, t)[0, 1]) < 0.5
            # Every non-signed law is positive at every default point.
            if not lawgen2.LAWS[case].signed:
                assert all(EXPECTED[case](p["F"], p["T"], p["n"]) > 0.5 for p in pts)
    n_values = [p["n"] for p in lawgen2.default_points("speed_sq", 8)]
    assert max(n_values) - min(n_values) > 8.0  # a speed law needs a wide speed span


@pytest.mark.slow  # shares the ~8 s fixture that writes and fits 9 cases x 8 runs
def test_operating_point_in_truth_matches_the_files(generated):
    for case, g in generated.items():
        for run, rt in zip(g["runs"], g["truth"]["runs"], strict=True):
            op = rt["operating_point"]
            assert op["F"] == run["F"]
            assert math.isclose(op["T"], run["T"], rel_tol=1e-12)
            assert math.isclose(op["n"], run["n"], rel_tol=1e-12)
            want = EXPECTED[case](run["F"], run["T"], run["n"])
            assert math.isclose(rt["target_signed_um"], want, rel_tol=1e-12, abs_tol=1e-12)
            assert math.isclose(rt["target_amplitude_um"], abs(want), rel_tol=1e-12)


@pytest.mark.slow  # shares the ~8 s fixture that writes and fits 9 cases x 8 runs
def test_fit_recovers_the_law_at_every_run(generated):
    worst = 0.0
    for case, g in generated.items():
        law = g["truth"]["law"]
        direction = complex(*g["truth"]["target_direction"])
        for run, (coef, _), rt in zip(g["runs"], g["fits"], g["truth"]["runs"], strict=True):
            want = EXPECTED[case](run["F"], run["T"], run["n"])
            sign = 1 if law["whirl"] == "forward" else -1
            freq = sign * ORDER[law["component"]] * run["n"] / 60
            se = amplitude_se(rt["noise"], freq, run["fs"], run["w"].size)
            got = coef[(law["component"], law["whirl"])]
            # Along the case's fixed direction the fit is the signed law, across it zero.
            along = (got * direction.conjugate()).real
            across = (got * direction.conjugate()).imag
            assert abs(along - want) < 5 * se + 2e-3, (case, rt["file"], along, want, se)
            assert abs(across) < 5 * se + 2e-3, (case, rt["file"], across, se)
            assert abs(abs(got) - abs(want)) < 5 * se + 2e-3
            worst = max(worst, abs(along - want) / (se + 1e-9))
    assert worst > 0.1  # the noise is really there: the fits are not exact


@pytest.mark.slow  # shares the ~8 s fixture that writes and fits 9 cases x 8 runs
def test_sign_change_phasor_flips_between_runs(generated):
    g = generated["sign_change"]
    direction = complex(*g["truth"]["target_direction"])
    along = [(c[("sun_2p", "backward")] * direction.conjugate()).real for c, _ in g["fits"]]
    loads = [r["F"] for r in g["runs"]]
    signs = np.sign(along)
    assert signs[0] < 0 < signs[-1]
    flips = np.flatnonzero(np.diff(signs))
    assert len(flips) == 1
    zero = 0.8 / 0.014  # 57.1 kN
    assert loads[flips[0]] < zero < loads[flips[0] + 1]
    assert all(abs(r["operating_point"]["F"] - zero) > 1.0 for r in g["truth"]["runs"])


@pytest.mark.slow  # shares the ~8 s fixture that writes and fits 9 cases x 8 runs
def test_non_targets_are_constant_and_recovered(generated):
    for case, g in generated.items():
        law = g["truth"]["law"]
        target = (law["component"], law["whirl"])
        first = g["truth"]["runs"][0]["phasors_um"]
        for rt, run, (coef, _) in zip(g["truth"]["runs"], g["runs"], g["fits"], strict=True):
            for comp, q in ORDER.items():
                for whirl, sign in (("forward", 1), ("backward", -1)):
                    if (comp, whirl) == target:
                        continue
                    true = complex(*rt["phasors_um"][comp][whirl])
                    assert true == complex(*first[comp][whirl])
                    se = amplitude_se(
                        rt["noise"], sign * q * run["n"] / 60, run["fs"], run["w"].size
                    )
                    assert abs(coef[(comp, whirl)] - true) < 6 * se + 2e-3, (case, comp, whirl)
            assert abs(coef[("offset", "")] - complex(14.0, -6.0)) < 0.5
    # The constant lines have the documented sizes (here in a case whose target is 2p forward).
    first = generated["linear_F"]["truth"]["runs"][0]["phasors_um"]
    sizes = {c: abs(complex(*first[c]["backward"])) for c in ORDER}
    assert sizes == pytest.approx(
        {"carrier_1p": 2.5, "main_shaft_2p": 1.5, "planet_runout": 0.8, "sun_2p": 1.0, "mesh": 0.5}
    )


def _ar2_fit(x: np.ndarray) -> tuple[float, float]:
    """Conditional least-squares AR(2) fit (Yule-Walker is biased for poles near 1)."""
    x = x - x.mean()
    lags = np.stack([x[1:-1], x[:-2]], axis=1)
    (a1, a2), *_ = np.linalg.lstsq(lags, x[2:], rcond=None)
    return float(a1), float(a2)


@pytest.mark.slow  # shares the ~8 s fixture that writes and fits 9 cases x 8 runs
def test_noise_is_resonant_ar2_of_the_stated_size(generated):
    for g in generated.values():
        for rt, (_, resid) in zip(g["truth"]["runs"], g["fits"], strict=True):
            noise = rt["noise"]
            assert 0.2 <= noise["std_um"] <= 1.0
            for axis in (resid.real, resid.imag):
                assert abs(axis.std() / noise["std_um"] - 1) < 0.2
                a1, a2 = _ar2_fit(axis)
                assert abs(a1 - noise["a1"]) < 0.05 and abs(a2 - noise["a2"]) < 0.05
                assert a2 < -0.6  # a second-order resonance, not an AR(1)
            # The two axes are independent: their correlation is within 4.5 standard errors of
            # zero, the standard error of a correlation of two independent AR(2) series being
            # sqrt(sum_k rho(k)^2 / N) (Bartlett).
            rho = [1.0, noise["a1"] / (1 - noise["a2"])]
            for _ in range(2000):
                rho.append(noise["a1"] * rho[-1] + noise["a2"] * rho[-2])
            se = math.sqrt((2 * np.sum(np.square(rho)) - 1) / resid.size)
            assert abs(np.corrcoef(resid.real, resid.imag)[0, 1]) < 4.5 * se


@pytest.mark.slow  # shares the ~8 s fixture that writes and fits 9 cases x 8 runs
def test_speed_has_a_small_ripple_and_units_vary(generated):
    units = set()
    for g in generated.values():
        for run in g["runs"]:
            rel = run["omega"] / run["omega"].mean() - 1
            assert 0.003 < np.abs(rel).max() <= 0.01
            units.add(run["units"])
    assert {u[0] for u in units} == {None, "um", "mm"}
    assert {u[1] for u in units} == {None, "rad/s", "Hz"}
    assert {u[2] for u in units} == {None, "kN·m"}
    rates = {r["fs"] for g in generated.values() for r in g["runs"]}
    assert rates == {100.0, 200.0}


def _contents(path: Path) -> dict:
    out = {}
    with h5py.File(path, "r") as h:

        def visit(name, obj):
            out[name] = obj[()] if isinstance(obj, h5py.Dataset) else None
            for k, v in obj.attrs.items():
                out[f"{name}@{k}"] = v

        h.visititems(visit)
        for k, v in h.attrs.items():
            out[f"@{k}"] = v
    return out


def test_same_seed_same_files_other_seed_other_noise(tmp_path):
    a = lawgen2.make_runs("two_var", tmp_path / "a", n_runs=3, seconds=20.0, seed=5)
    b = lawgen2.make_runs("two_var", tmp_path / "b", n_runs=3, seconds=20.0, seed=5)
    c = lawgen2.make_runs("two_var", tmp_path / "c", n_runs=3, seconds=20.0, seed=6)
    for pa, pb, pc in zip(a, b, c, strict=True):
        ca, cb, cc = _contents(pa), _contents(pb), _contents(pc)
        assert ca.keys() == cb.keys()
        for k in ca:
            assert np.array_equal(np.asarray(ca[k]), np.asarray(cb[k])), k
        assert not np.array_equal(ca["sun/y"], cc["sun/y"])
    ta = json.loads((tmp_path / "a" / "truth.json").read_text())
    tb = json.loads((tmp_path / "b" / "truth.json").read_text())
    assert ta == tb


def test_cli_writes_a_case_and_refuses_an_unknown_one(tmp_path, capsys):
    assert (
        lawgen2.main(["speed_sq", "--out", str(tmp_path), "--runs", "3", "--seconds", "10"]) == 0
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "run_00.h5",
        "run_01.h5",
        "run_02.h5",
        "truth.json",
    ]
    assert "0.006*n**2" in capsys.readouterr().out
    assert lawgen2.main(["speed_squared", "--out", str(tmp_path)]) == 2
    assert "Error: unknown case" in capsys.readouterr().err
