"""discover() against known answers: simulator truth and orbits only the test knows.

Tolerances are the issue's: amplitudes within 3 % or 3 Cramér–Rao standard
deviations (σ/√N for a term seen on two channels), whichever is larger;
phases within 0.1 rad for terms above 10 µm; nothing above 1 µm invented.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from orbitsr import Kinematics, Run
from orbitsr.cli import main
from orbitsr.discovery import DiscoverError, discover
from orbitsr.io import write_run
from orbitsr.library import KinematicLibrary
from orbitsr.sim import load_case, simulate
from tests.conftest import GRC, RPM
from tests.independent.lawgen import carrier_angle

SIGMA = 2e-6


def truth_lines(truth: dict) -> dict[str, tuple[complex, complex, float]]:
    """component -> (forward, backward, Hz): phasors of every source summed."""
    out: dict[str, list] = {}
    for c in truth["components"]:
        acc = out.setdefault(c["component"], [0j, 0j, c["frequency_hz"]])
        acc[0] += c["forward_amplitude_m"] * np.exp(1j * c["forward_phase_rad"])
        acc[1] += c["backward_amplitude_m"] * np.exp(1j * c["backward_phase_rad"])
    return {k: (v[0], v[1], v[2]) for k, v in out.items()}


def found_lines(result) -> dict[str, tuple[complex, complex]]:
    out = {}
    for row in result.to_dict()["terms"]:
        fwd = row["amplitude_m"] * np.exp(1j * row["phase_rad"])
        bwd = row["backward_amplitude_m"] * np.exp(1j * row["backward_phase_rad"])
        out[row["component"]] = (fwd, bwd)
    return out


def assert_recovers(result, lines: dict[str, tuple[complex, complex, float]], sigma: float):
    n = result.n_samples_used
    crb = sigma / math.sqrt(n)
    found = found_lines(result)
    for comp, (fwd, bwd, _) in lines.items():
        if max(abs(fwd), abs(bwd)) < 10 * crb:
            continue  # below the noise: not required
        assert comp in found, f"{comp} not found; found {sorted(found)}"
        for want, got in zip((fwd, bwd), found[comp], strict=True):
            tol = max(0.03 * abs(want), 3 * crb)
            assert abs(abs(got) - abs(want)) <= tol, (comp, abs(got), abs(want), tol)
            if abs(want) > 10e-6:
                assert abs(np.angle(got / want)) < 0.1, (comp, np.angle(got / want))
    for comp, (fwd, bwd) in found.items():
        if comp not in lines:
            assert max(abs(fwd), abs(bwd)) < 1e-6, f"invented {comp}: {abs(fwd)}, {abs(bwd)}"


# -- orbits only the test knows ----------------------------------------------


def orbit_run(lines, seconds=300.0, fs=100.0, sigma=SIGMA, seed=0, speed_variation=0.0):
    """A run whose w = z + i y is the given lines plus white noise.

    ``lines``: (order or None, fixed Hz or None, forward, backward).
    """
    rng = np.random.default_rng(seed)
    n = round(seconds * fs)
    t = np.arange(n) / fs
    w0 = 22.1 * RPM
    speed = w0 * (1 + speed_variation * np.sin(2 * np.pi * t / 47.0)) if speed_variation else w0
    kin = Kinematics(GRC, speed, fs, n)
    w = np.full(n, 3e-6 - 1e-6j)
    for order, hz, fwd, bwd in lines:
        phase = order * kin.carrier_angle if order is not None else 2 * np.pi * hz * t
        w = w + fwd * np.exp(1j * phase) + bwd * np.exp(-1j * phase)
    w = w + sigma * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    return Run(
        gearbox=GRC,
        sample_rate_hz=fs,
        data={"/sun/y": w.imag, "/sun/z": w.real, "/speed/main_shaft": speed},
        name="orbit",
    )


SUN2 = 2 * GRC.ratio  # order of sun 2p
PLANET = GRC.ring_teeth / GRC.planet_teeth


@pytest.fixture(scope="module")
def grc_rated():
    sim = simulate(load_case("grc-rated"), seconds=600.0, seed=11)
    return sim, discover(sim.run)


def test_simulated_grc_run_every_line_found_and_nothing_invented(grc_rated):
    sim, result = grc_rated
    assert_recovers(result, truth_lines(sim.truth), SIGMA)
    assert set(truth_lines(sim.truth)) <= set(found_lines(result))


def test_standard_errors_are_the_cramer_rao_bound(grc_rated):
    _, result = grc_rated
    crb = SIGMA / math.sqrt(result.n_samples_used)
    for row in result.to_dict()["terms"]:
        assert row["amplitude_se_m"] == pytest.approx(crb, rel=0.05)


def test_noise_estimate_matches_the_probe_noise(grc_rated):
    _, result = grc_rated
    assert result.to_dict()["noise_m"] == pytest.approx(SIGMA, rel=0.02)


def test_eqs_4_5_parameters_and_the_sympy_check(grc_rated):
    sim, result = grc_rated
    a = result.analytic
    lines = truth_lines(sim.truth)
    cos_a = math.cos(math.radians(20.0))
    assert a.sympy_equal
    assert a.matched == ["carrier_1p", "main_shaft_2p", "sun_2p"] and a.missing == []
    assert a.whirl["carrier_1p"] == "backward"  # the simulator's carrier runout (Eqs. 1-2)
    assert a.parameters["E_C"] == pytest.approx(abs(lines["carrier_1p"][1]) / cos_a, rel=0.01)
    assert a.parameters["E_M"] == pytest.approx(abs(lines["main_shaft_2p"][0]), rel=0.01)
    assert a.parameters["theta_M"] == pytest.approx(np.angle(lines["main_shaft_2p"][0]), abs=0.01)
    assert a.parameters["E_S"] == pytest.approx(abs(lines["sun_2p"][0]), rel=0.01)
    assert "planet_runout" in a.extra and "mesh" in a.extra
    assert a.r2 > 0.97  # the paper's finding: three terms explain > 97 %
    assert a.simplest_above_0_97 is not None


def test_pure_eqs_4_5_orbit_recovers_the_papers_constants():
    e_c, th_c, e_m, th_m, e_s, th_s = 60e-6, 0.4, 25e-6, -1.1, 8e-6, 2.0
    cos_a = math.cos(math.radians(20.0))
    lines = [
        (1.0, None, e_c * cos_a * np.exp(1j * th_c), 0),
        (2.0, None, e_m * np.exp(1j * th_m), 0),
        (SUN2, None, e_s * np.exp(1j * th_s), 0),
    ]
    result = discover(orbit_run(lines, seconds=120.0))
    p = result.analytic.parameters
    crb = SIGMA / math.sqrt(12000)
    assert p["E_C"] == pytest.approx(e_c, abs=3 * crb / cos_a)
    assert p["E_M"] == pytest.approx(e_m, abs=3 * crb)
    assert p["E_S"] == pytest.approx(e_s, abs=3 * crb)
    for got, want in ((p["theta_C"], th_c), (p["theta_M"], th_m), (p["theta_S"], th_s)):
        assert abs(math.remainder(got - want, 2 * math.pi)) < 3 * crb / 8e-6
    assert result.analytic.extra == [
        "carrier_1p (backward whirl)",
        "main_shaft_2p (backward whirl)",
        "sun_2p (backward whirl)",
    ]
    assert result.analytic.r2 == pytest.approx(result.goodness.r2, abs=1e-4)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_only_1p_and_2p_never_grows_a_sun_term(seed):
    lines = [(1.0, None, 40e-6, 5e-6), (2.0, None, 15e-6j, 0)]
    result = discover(orbit_run(lines, seconds=300.0, seed=seed))
    assert [t.component for t in result.selected.terms] == ["carrier_1p", "main_shaft_2p"]


def test_a_line_no_source_explains_is_reported_unexplained():
    f_odd = 3.1  # Hz: no shaft or mesh harmonic within 0.03 Hz
    lines = [(1.0, None, 40e-6, 0), (None, f_odd, 3e-6, 1e-6)]
    result = discover(orbit_run(lines, seconds=300.0))
    rows = {r["component"]: r for r in result.to_dict()["terms"]}
    assert set(rows) == {"carrier_1p", "unexplained"}
    odd = rows["unexplained"]
    assert odd["frequency_hz"] == pytest.approx(f_odd, abs=1e-4)  # refined below a bin (3e-3 Hz)
    assert odd["amplitude_m"] == pytest.approx(3e-6, abs=3 * SIGMA / math.sqrt(30000))
    assert odd["nearest"]["component"] and abs(odd["nearest"]["difference_hz"]) > 0.02


def test_hidden_random_orbits_are_recovered():
    rng = np.random.default_rng(2026)
    orders = {
        "carrier_1p": 1.0,
        "main_shaft_2p": 2.0,
        "sun_2p": SUN2,
        "planet_runout": PLANET,
        "main_shaft_3p": 3.0,
        "mesh": 99.0,
    }
    for trial in range(3):
        chosen = rng.choice(list(orders), size=4, replace=False)
        lines, want = [], {}
        for comp in chosen:
            amp = rng.uniform(2e-6, 40e-6)
            fwd = amp * np.exp(1j * rng.uniform(-np.pi, np.pi))
            bwd = rng.uniform(0, 0.5) * amp * np.exp(1j * rng.uniform(-np.pi, np.pi))
            lines.append((orders[comp], None, fwd, bwd))
            want[comp] = (fwd, bwd, 0.0)
        result = discover(orbit_run(lines, seconds=200.0, seed=trial))
        assert_recovers(result, want, SIGMA)


def test_varying_speed_costs_no_accuracy():
    case = load_case("grc-rated")
    case.operating.speed_variation = 0.02
    sim = simulate(case, seconds=600.0, seed=3)
    assert sim.run["/speed/main_shaft"].ndim == 1
    result = discover(sim.run)
    assert_recovers(result, truth_lines(sim.truth), SIGMA)


def test_dropouts_are_left_out_not_fatal():
    case = load_case("grc-rated")
    case.sensors.dropout_fraction = 0.02
    sim = simulate(case, seconds=300.0)
    result = discover(sim.run)
    assert result.n_samples_used < sim.run.n_samples
    assert any("dropout" in n for n in result.notes)
    assert_recovers(result, truth_lines(sim.truth), SIGMA)


def test_front_is_non_dominated_and_shaped_like_pysr(grc_rated):
    _, result = grc_rated
    df = result.equations_
    for col in ("complexity", "loss", "score", "equation", "sympy_format"):
        assert col in df.columns
    assert df["complexity"].is_monotonic_increasing
    assert df["loss"].is_monotonic_decreasing
    best = result.front.best()
    assert best.complexity in set(df["complexity"])
    # the sympy expression evaluates to the model
    row = df.iloc[2]
    assert row["components"] == ["carrier_1p", "main_shaft_2p"]
    import sympy as sp

    value = row["sympy_format"].subs({sp.Symbol("theta_C"): 0.7})
    assert isinstance(float(value), float)


def test_ablation_and_buildup_agree(grc_rated):
    _, result = grc_rated
    drops = result.r2_drop
    assert all(d > 0 for d in drops)
    assert result.buildup_r2 == sorted(result.buildup_r2)
    assert result.buildup_r2[-1] == pytest.approx(result.goodness.r2, abs=1e-12)
    first = result.selected.terms[result.buildup_order[0]].component
    assert first == "carrier_1p"


def test_json_contract_and_determinism(grc_rated, tmp_path):
    sim, result = grc_rated
    doc = json.loads(result.to_json(tmp_path / "d.json"))
    assert doc["schema"] == "orbitsr.discover/1"
    for key in ("run", "engine", "provenance", "kinematics", "r2", "terms", "pareto", "analytic"):
        assert key in doc
    for key in ("carrier_hz", "sun_hz", "sun_rel_carrier_hz", "planet_rel_carrier_hz", "mesh_hz"):
        assert key in doc["kinematics"]
    for term in doc["terms"]:
        for key in (
            "component",
            "frequency_hz",
            "amplitude_m",
            "phase_rad",
            "amplitude_se_m",
            "backward_amplitude_m",
            "r2_drop",
        ):
            assert isinstance(term[key], (int, float, str))
    for member in doc["pareto"]:
        assert set(member) >= {"complexity", "loss", "r2", "expression", "components"}
    analytic = doc["analytic"]
    assert set(analytic["parameters"]) >= {"E_C", "theta_C", "E_M", "theta_M", "E_S", "theta_S"}
    assert set(analytic["simplest_above_0_97"]) == {"complexity", "components"}
    again = json.loads(discover(sim.run).to_json())
    doc.pop("provenance")  # wall time: how it was made
    again.pop("provenance")
    assert again == doc


# -- bad input -------------------------------------------------------------------


def test_a_run_too_short_to_separate_sources_says_which_and_how_long():
    run = orbit_run([(1.0, None, 40e-6, 0)], seconds=5.0)
    with pytest.raises(DiscoverError) as info:
        discover(run)
    msg = str(info.value)
    assert "too short to separate" in msg
    assert "main_shaft_2p" in msg and "planet_runout" in msg
    need = 1.5 / (PLANET - 2.0) / (22.1 / 60)
    assert f"{need:.4g} s" in msg


def test_speed_near_zero_is_refused():
    run = orbit_run([(1.0, None, 40e-6, 0)], seconds=60.0)
    stopped = run.with_data(data={"/speed/main_shaft": np.float64(0.0)})
    with pytest.raises(DiscoverError, match="turns at 0 rpm"):
        discover(stopped)


def test_all_nan_channels_are_refused():
    run = orbit_run([(1.0, None, 40e-6, 0)], seconds=60.0)
    blank = run.with_data(data={"/sun/y": np.full(run.n_samples, np.nan)})
    with pytest.raises(DiscoverError, match="all NaN"):
        discover(blank)


@pytest.mark.parametrize("bad", [0, -3, 2.5, True])
def test_max_terms_must_be_a_positive_integer(bad):
    with pytest.raises(DiscoverError, match="max_terms"):
        discover(orbit_run([(1.0, None, 40e-6, 0)], seconds=60.0), max_terms=bad)


def test_cli_discover_prints_front_and_writes_json(tmp_path):
    sim = simulate(load_case("grc-rated"), seconds=120.0)
    path = write_run(sim.run, tmp_path / "r.h5")
    out = tmp_path / "d.json"
    result = CliRunner().invoke(main, ["discover", str(path), "--json", str(out)])
    assert result.exit_code == 0, result.output
    assert "Pareto front" in result.output and "carrier_1p" in result.output
    assert "sympy identity" in result.output and "): holds" in result.output
    assert json.loads(out.read_text())["engine"] == "embedded"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--max-terms", "0"], "--max-terms"),
        (["--engine", "pyrs"], "unknown engine 'pyrs'"),
    ],
)
def test_cli_bad_input_exits_2_and_writes_nothing(tmp_path, args, message):
    sim = simulate(load_case("grc-rated"), seconds=30.0)
    path = write_run(sim.run, tmp_path / "r.h5")
    out = tmp_path / "d.json"
    result = CliRunner().invoke(main, ["discover", str(path), "--json", str(out), *args])
    assert result.exit_code == 2
    assert message in result.stderr
    assert not out.exists()


def test_cli_too_short_run_exits_2(tmp_path):
    path = write_run(orbit_run([(1.0, None, 40e-6, 0)], seconds=5.0), tmp_path / "short.h5")
    result = CliRunner().invoke(main, ["discover", str(path), "--json", str(tmp_path / "x.json")])
    assert result.exit_code == 2
    assert result.stderr.startswith("Error: the run is too short")
    assert not (tmp_path / "x.json").exists()


# -- baseline, unexplained lines, varying speed (issue 16 items 1, 2, 4) ---------
#
# Signals are written here with numpy (angles from tests/independent/lawgen.py,
# an orbitsr-free integration of the speed), not through orbitsr.sim. White
# noise of σ per axis over N samples gives a single axis's amplitude an SE of
# σ·sqrt(2/N) (Cramér–Rao); a whirl phasor, seen on both axes, σ/√N per
# component, which is the JSON's amplitude_se_m. With coloured noise of
# two-sided spectrum S(f) per axis (E|n|² per sample for white noise = 2σ²),
# the phasor SE at f is sqrt(S(f)/N). Amplitudes must agree within 4 SE.

T_RUN = 300.0
FS = 100.0


def numpy_run(w: np.ndarray, speed: np.ndarray | float, name: str = "numpy") -> Run:
    speed_data = np.full(w.size, speed) if np.isscalar(speed) else np.asarray(speed)
    return Run(
        gearbox=GRC,
        sample_rate_hz=FS,
        data={"/sun/y": w.imag, "/sun/z": w.real, "/speed/main_shaft": speed_data},
        name=name,
    )


def kinematic_orbit(theta: np.ndarray) -> tuple[np.ndarray, dict[str, complex]]:
    """1p, 2p and sun 2p, forward whirl, and their true forward phasors."""
    want = {"carrier_1p": 40e-6 * np.exp(0.3j), "main_shaft_2p": 15e-6j, "sun_2p": 5e-6 + 0j}
    orders = {"carrier_1p": 1.0, "main_shaft_2p": 2.0, "sun_2p": SUN2}
    w = sum(a * np.exp(1j * orders[c] * theta) for c, a in want.items())
    return np.asarray(w), want


def ar1(rng: np.random.Generator, n: int, sd: float, rho: float) -> np.ndarray:
    """Stationary complex AR(1) noise, sd per axis."""
    e = sd * math.sqrt(1 - rho**2) * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    out = np.empty(n, complex)
    out[0] = sd * (rng.standard_normal() + 1j * rng.standard_normal())
    for k in range(1, n):  # 30 000 samples: fast enough
        out[k] = rho * out[k - 1] + e[k]
    return out


def phasor_se(n: int, sigma: float, rho: float, f_hz: float) -> float:
    """σ/√N for white noise; sqrt(S(f)/N) for AR(1) with coefficient rho."""
    colour = (1 - rho**2) / abs(1 - rho * np.exp(-2j * np.pi * f_hz / FS)) ** 2
    return sigma * math.sqrt(colour / n)


def assert_phasors(result, want: dict[str, complex], se_at) -> None:
    rows = {r["component"]: r for r in result.to_dict()["terms"]}
    for comp, fwd in want.items():
        row = rows[comp]
        tol = 4 * se_at(row["frequency_hz"])
        assert abs(row["amplitude_m"] - abs(fwd)) <= tol, (comp, row["amplitude_m"], tol)
        assert row["backward_amplitude_m"] <= tol, (comp, row["backward_amplitude_m"], tol)


@pytest.mark.parametrize("rho", [0.0, 0.8])
def test_drift_offset_and_dropouts_are_baseline_never_lines(rho):
    """The issue's case: three 'unexplained' lines at 0.009-0.011 Hz of 0.07-10 m."""
    rng = np.random.default_rng(7)
    n = round(T_RUN * FS)
    t = np.arange(n) / FS
    w0 = 22.1 * RPM
    w, want = kinematic_orbit(w0 * t)
    w = w + (120e-6 - 40e-6j)  # DC offset of the probes
    w = w + 25e-6 * (1 - np.exp(-t / 90)) + 10e-6j * t / T_RUN + 6e-6 * np.sin(np.pi * t / T_RUN)
    w = w + ar1(rng, n, SIGMA, rho)
    drop = rng.random(n) < 0.02
    w[drop] = np.nan + 1j * np.nan
    w.real[rng.random(n) < 0.002] = np.nan  # a few dropouts on one channel only
    result = discover(numpy_run(w, w0))
    doc = result.to_dict()
    comps = [r["component"] for r in doc["terms"]]
    assert sorted(comps) == sorted(want), comps
    assert all(r["frequency_hz"] > 2 / T_RUN for r in doc["terms"])
    n_used = result.n_samples_used
    assert n_used < 0.98 * n + 100
    assert_phasors(result, want, lambda f: phasor_se(n_used, SIGMA, rho, f))
    assert any("drift" in note for note in result.notes)
    if rho == 0.0:  # σ per axis: its estimator scatters by 1/sqrt(2N) ≈ 0.4 %
        assert doc["noise_m"] == pytest.approx(SIGMA, rel=0.03)


def test_the_fitted_drift_is_the_baseline_and_the_report_compares_without_it():
    """The drift is kept (JSON, ``drift_at``), and the report's measured traces have it
    taken out, as R² does: they differ from the model by the noise alone."""
    from orbitsr.report.sections import ReportInputs

    rng = np.random.default_rng(7)
    n = round(T_RUN * FS)
    t = np.arange(n) / FS
    w0 = 22.1 * RPM
    w, _ = kinematic_orbit(w0 * t)
    base = (120e-6 - 40e-6j) + 25e-6 * (1 - np.exp(-t / 90)) + 10e-6j * t / T_RUN
    run = numpy_run(w + base + ar1(rng, n, SIGMA, 0.0), w0)
    result = discover(run)
    doc = result.to_dict()["drift"]
    assert doc["order"] >= 1 and len(doc["z_m"]) == doc["order"]
    # offset + drift against the truth: a low-order Legendre series of e^{-t/90} is the
    # limit here (the offset's own SE is σ/√N = 0.012 µm); 0.3 µm RMS is 40x under the
    # 12 µm the baseline moves
    err = result.selected.offset + result.drift_at(run.time) - base
    assert math.sqrt(float(np.mean(np.abs(err) ** 2))) < 0.3e-6
    inp = ReportInputs(run, result)
    gap = inp.measured() - inp.model()
    assert float(np.std(gap.real)) == pytest.approx(SIGMA, rel=0.03)
    assert float(np.std(gap.imag)) == pytest.approx(SIGMA, rel=0.03)


def test_a_decaying_line_never_becomes_cancelling_lines():
    """The issue's case: e^{-t/15} at 3.1 Hz became four lines 0.0002 Hz apart of 2.47 m."""
    rng = np.random.default_rng(8)
    n = round(T_RUN * FS)
    t = np.arange(n) / FS
    w0 = 22.1 * RPM
    w, want = kinematic_orbit(w0 * t)
    w = w + 20e-6 * np.exp(-t / 15) * np.exp(2j * np.pi * 3.1 * t)
    w = w + SIGMA * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    result = discover(numpy_run(w, w0))
    rows = result.to_dict()["terms"]
    odd = [r for r in rows if r["component"] == "unexplained"]
    assert 1 <= len(odd) <= 4
    rms = float(np.sqrt(np.mean(np.abs(w - w.mean()) ** 2)))
    kin = result.kinematics
    library = [t.frequency_hz(kin) for t in KinematicLibrary().terms(kin)]
    for k, r in enumerate(odd):
        assert max(r["amplitude_m"], r["backward_amplitude_m"]) < min(rms, 20e-6)
        assert abs(r["frequency_hz"] - 3.1) < 0.05  # where the transient's power is
        for other in odd[k + 1 :]:
            assert abs(r["frequency_hz"] - other["frequency_hz"]) >= 1.5 / T_RUN
        assert min(abs(r["frequency_hz"] - f) for f in library) >= 1.5 / T_RUN
    # the transient is not white noise: the kinematic lines keep the white-noise SE
    se = SIGMA / math.sqrt(n)
    assert_phasors(result, want, lambda f: se)


def test_noise_is_estimated_with_the_unexplained_line_in_the_model():
    """The issue: σ reported as 4.68 µm against a true 1.99 µm, with an unexplained line."""
    rng = np.random.default_rng(9)
    n = round(T_RUN * FS)
    t = np.arange(n) / FS
    w0 = 22.1 * RPM
    w, want = kinematic_orbit(w0 * t)
    w = w + 6e-6 * np.exp(2j * np.pi * 3.1 * t)
    w = w + SIGMA * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    result = discover(numpy_run(w, w0))
    doc = result.to_dict()
    assert [r["component"] for r in doc["terms"]].count("unexplained") == 1
    # the estimator's own scatter is 1/sqrt(2N) ≈ 0.4 %; the issue asks for 10 %
    assert doc["noise_m"] == pytest.approx(SIGMA, rel=0.03)
    for row in doc["terms"]:  # and the SEs are the Cramér-Rao bound at the true σ
        assert row["amplitude_se_m"] == pytest.approx(SIGMA / math.sqrt(n), rel=0.05)
    assert_phasors(result, want, lambda f: SIGMA / math.sqrt(n))


def test_speed_ramp_tells_shaft_locked_from_time_locked_lines():
    """±15 % ramp: an order-7.37 line (2.3-3.1 Hz) and a fixed 3.1 Hz line both found."""
    rng = np.random.default_rng(10)
    n = round(T_RUN * FS)
    t = np.arange(n) / FS
    rpm = 22.1 * (0.85 + 0.30 * t / T_RUN)
    theta = carrier_angle(rpm, FS)
    w, want = kinematic_orbit(theta)
    q_odd, f_odd = 7.37, 3.1  # no library order within 0.03 / no line within 0.02 Hz
    w = w + 3e-6 * np.exp(1j * q_odd * theta) + 2e-6 * np.exp(-2j * np.pi * f_odd * t)
    w = w + SIGMA * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    result = discover(numpy_run(w, rpm * RPM))
    rows = result.to_dict()["terms"]
    odd = {r["locked_to"]: r for r in rows if r["component"] == "unexplained"}
    assert set(odd) == {"shaft", "time"}, rows
    se = SIGMA / math.sqrt(n)
    shaft, time_locked = odd["shaft"], odd["time"]
    assert shaft["order"] == pytest.approx(q_odd, abs=1e-3)
    assert shaft["amplitude_m"] == pytest.approx(3e-6, abs=4 * se)
    assert time_locked["frequency_hz"] == pytest.approx(f_odd, abs=1e-4)
    assert time_locked["backward_amplitude_m"] == pytest.approx(2e-6, abs=4 * se)
    assert time_locked["amplitude_m"] < 4 * se
    assert_phasors(result, want, lambda f: se)
    assert result.to_dict()["noise_m"] == pytest.approx(SIGMA, rel=0.03)


# -- found by an independent examiner: 1/f noise, coloured SEs, estimated frequencies --


def pink(rng: np.random.Generator, n: int, rms: float) -> np.ndarray:
    """Noise with a 1/f spectrum from 1/T to Nyquist (shaped white noise), rms per axis."""
    spec = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n)
    f[0] = f[1]
    x = np.fft.irfft(spec / np.sqrt(f), n)
    return x * rms / x.std()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_one_over_f_noise_invents_no_line_and_widens_the_ses(seed):
    """3 µm of 1/f noise (plus 0.5 µm white) made 1-4 'unexplained' lines at 0.01-0.05 Hz,
    each test against a band median that lay far below the noise so near 0 Hz. Now
    the 1p and 2p are all there is besides a true 1.5 µm line at 2.9 Hz, and each SE is
    the noise at its own frequency: the 1p's is 4x the white σ/√N."""
    rng = np.random.default_rng(100 + seed)
    n = round(T_RUN * FS)
    t = np.arange(n) / FS
    w0 = 22.1 * RPM
    truth = {"carrier_1p": 10e-6, "main_shaft_2p": 6e-6, "unexplained": 1.5e-6}
    w = (
        50e-6
        + 10e-6 * np.exp(1j * (w0 * t + 0.3))
        + 6e-6 * np.exp(1j * (2 * w0 * t + 1.0))
        + 1.5e-6 * np.exp(1j * (2 * np.pi * 2.9 * t + 0.5))
    )
    noise = pink(rng, n, 3e-6) + 1j * pink(rng, n, 3e-6)
    w = w + noise + 0.5e-6 * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    doc = discover(numpy_run(w, w0)).to_dict()
    rows = {r["component"]: r for r in doc["terms"]}
    assert sorted(r["component"] for r in doc["terms"]) == sorted(truth), doc["terms"]
    assert rows["unexplained"]["frequency_hz"] == pytest.approx(2.9, abs=1e-3)
    for comp, amp in truth.items():
        row = rows[comp]
        assert abs(row["amplitude_m"] - amp) < 4 * row["amplitude_se_m"], (comp, row)
    white = doc["noise_m"] / math.sqrt(n)
    assert rows["carrier_1p"]["amplitude_se_m"] > 2.5 * white


def test_ses_under_ar1_noise_match_the_scatter_over_seeds():
    """AR(1) noise, ρ = 0.9: the SEs were σ/√N, 2-4x below the scatter. Over 10 seeds each
    line's reported SE must match the seeds' own scatter of its amplitude error within
    the band a 10-seed scatter allows (0.6-1.6)."""
    n = round(T_RUN * FS)
    t = np.arange(n) / FS
    w0 = 22.1 * RPM
    w, want = kinematic_orbit(w0 * t)
    errors: dict[str, list[float]] = {c: [] for c in want}
    ses: dict[str, list[float]] = {c: [] for c in want}
    for seed in range(10):
        rng = np.random.default_rng(200 + seed)
        doc = discover(numpy_run(w + ar1(rng, n, SIGMA, 0.9), w0)).to_dict()
        rows = {r["component"]: r for r in doc["terms"]}
        for comp, fwd in want.items():
            errors[comp].append(rows[comp]["amplitude_m"] - abs(fwd))
            ses[comp].append(rows[comp]["amplitude_se_m"])
    orders = {"carrier_1p": 1.0, "main_shaft_2p": 2.0, "sun_2p": SUN2}
    for comp in want:
        scatter = math.sqrt(float(np.mean(np.square(errors[comp]))))
        reported = float(np.median(ses[comp]))
        assert 0.6 < reported / scatter < 1.6, (comp, reported, scatter)
        # and it is the bound for coloured noise, sqrt(S(f)/N), within the level's 15 %
        theory = phasor_se(n, SIGMA, 0.9, orders[comp] * w0 / (2 * math.pi))
        assert reported == pytest.approx(theory, rel=0.15), (comp, reported, theory)


def test_the_phase_se_of_a_line_whose_frequency_was_estimated_counts_that_estimate():
    """A line found by its own frequency: its phase at t = 0 scatters 2x the known-frequency
    bound (the frequency's error grows it over the run). Over 12 seeds the reported
    phase SE must match the scatter within 0.65-1.5 (it was 0.54)."""
    n = round(T_RUN * FS)
    t = np.arange(n) / FS
    w0 = 22.1 * RPM
    line = 3e-6 * np.exp(1j * 0.7)
    tangential, reported = [], []
    for seed in range(12):
        rng = np.random.default_rng(300 + seed)
        w = 20e-6 * np.exp(1j * w0 * t) + line * np.exp(2j * np.pi * 3.3 * t)
        w = w + SIGMA * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
        doc = discover(numpy_run(w, w0)).to_dict()
        row = next(r for r in doc["terms"] if r["component"] == "unexplained")
        tangential.append(
            abs(line) * math.remainder(row["phase_rad"] - np.angle(line), 2 * math.pi)
        )
        reported.append(abs(line) * row["phase_se_rad"])
    scatter = math.sqrt(float(np.mean(np.square(tangential))))
    assert 0.65 < float(np.median(reported)) / scatter < 1.5
    # and it is the 2x of the bound, not the bound itself
    assert float(np.median(reported)) == pytest.approx(2 * SIGMA / math.sqrt(n), rel=0.1)


def test_a_short_run_in_one_over_f_noise_judges_lines_near_0_hz_by_the_noise_there():
    """20 s with 1/f noise: lines a few cells above 0 Hz (planet_1x_sideband at 4/T) were
    judged against the quieter bins above them: 12 invented rows in 16 seeds, and the 1p's
    SE a third of its scatter. The level there is now also extrapolated down from the
    lowest symmetric bands: nothing invented, the 1p's SE matches its scatter."""
    seconds, n_seeds = 20.0, 12
    n = round(seconds * FS)
    t = np.arange(n) / FS
    w0 = 22.1 * RPM
    theta = w0 * t
    f = np.fft.rfftfreq(n, 1 / FS)
    psd = 2e-11 / np.maximum(f, 1 / seconds) + 0.25e-12  # per axis, white σ² -> S = σ²

    def noise(rng: np.random.Generator) -> np.ndarray:
        spec = np.sqrt(n * psd / 2) * (
            rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)
        )
        spec[0] = 0
        return np.fft.irfft(spec, n)

    one_p = 10e-6 * np.exp(0.3j)
    w = (
        40e-6
        + one_p * np.exp(1j * theta)
        + 3e-6 * np.exp(-1.2j) * np.exp(-1j * theta)
        + 6e-6 * np.exp(1j * (2 * theta + 1.0))
        + 4e-6 * np.exp(1j * (SUN2 * theta - 2.0))
        + 5e-6 * np.exp(-1j * (GRC.ring_teeth / GRC.planet_teeth * theta - 2.2))
    )
    errors, ses, invented = [], [], []
    for seed in range(n_seeds):
        rng = np.random.default_rng(400 + seed)
        doc = discover(numpy_run(w + noise(rng) + 1j * noise(rng), w0)).to_dict()
        for row in doc["terms"]:
            if row["component"] == "carrier_1p":
                errors.append(row["amplitude_m"] * np.exp(1j * row["phase_rad"]) - one_p)
                ses.append(row["amplitude_se_m"])
            elif row["component"] not in {"main_shaft_2p", "sun_2p", "planet_runout"}:
                invented.append((seed, row["component"], row["frequency_hz"]))
    assert not invented, invented
    scatter = math.sqrt(float(np.mean(np.abs(errors) ** 2)) / 2)
    assert 0.6 < float(np.median(ses)) / scatter < 1.6


def test_the_largest_of_every_cell_searched_is_tested_as_such():
    """White noise and one 10 µm 1p: an 'unexplained' line is the largest of the ~fs·T
    cells searched, so its test holds the false-alarm probability over all of them
    (Bonferroni). Against one cell's 10⁻⁶, 1 run in 100 (seed 10015, an independent
    examiner's) showed a 55 nm line at 40.08 Hz, 4.8 SE; none of these ten may."""
    n = round(T_RUN * FS)
    t = np.arange(n) / FS
    w0 = 22.1 * RPM
    w = 10e-6 * np.exp(1j * (w0 * t + 0.3))
    for seed in range(10010, 10020):
        rng = np.random.default_rng(seed)
        noisy = (
            w.real
            + SIGMA * rng.standard_normal(n)
            + 1j * (w.imag + SIGMA * rng.standard_normal(n))
        )
        doc = discover(numpy_run(noisy, w0)).to_dict()
        assert [r["component"] for r in doc["terms"]] == ["carrier_1p"], (seed, doc["terms"])


def test_a_backward_whirl_has_its_own_standard_errors():
    """A backward-only line (planet runout seen backward, 5 µm): its amplitude SE is the
    Cramér-Rao bound σ/√N and its phase SE that over |B| (the forward phase SE of a
    line with no forward part says nothing about it)."""
    rng = np.random.default_rng(21)
    n = round(T_RUN * FS)
    t = np.arange(n) / FS
    w0 = 22.1 * RPM
    back = 5e-6 * np.exp(0.9j)
    w = 20e-6 * np.exp(1j * w0 * t) + back * np.exp(
        -1j * (GRC.ring_teeth / GRC.planet_teeth) * w0 * t
    )
    w = w + SIGMA * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    doc = discover(numpy_run(w, w0)).to_dict()
    row = next(r for r in doc["terms"] if r["component"] == "planet_runout")
    crb = SIGMA / math.sqrt(n)
    assert row["backward_amplitude_se_m"] == pytest.approx(crb, rel=0.05)
    assert row["backward_phase_se_rad"] == pytest.approx(crb / abs(back), rel=0.05)
    assert abs(row["backward_amplitude_m"] - abs(back)) < 4 * row["backward_amplitude_se_m"]
    # backward_phase_rad is the angle of the backward phasor B
    miss = math.remainder(row["backward_phase_rad"] - float(np.angle(back)), 2 * math.pi)
    assert abs(miss) < 4 * row["backward_phase_se_rad"]
