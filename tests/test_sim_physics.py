"""The simulator's physics against the closed forms of docs/simulator.md.

Each test builds a case with the source under test alone, simulates it in the
time domain (the per-sample solve), and compares with the analytic limit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from orbitsr import Kinematics
from orbitsr.sim import load_case, simulate
from orbitsr.sim.model import Case, Sensors, StageSpec
from orbitsr.sim.sources import (
    CarrierRunout,
    Gravity,
    PlanetPositionError,
    PlanetRunout,
)
from orbitsr.sim.stage import StageGeometry, StageStiffness
from orbitsr.sim.structure import Structure

ALPHA = math.radians(20.0)
FLOAT = 1.0e6  # N/m: a floating sun, kappa = 1.4e-3


def single(*sources, seconds=60.0, support=FLOAT, coupling=0.0, **kwargs) -> Case:
    return Case(
        name="test",
        seconds=seconds,
        sensors=Sensors(bearings=True, loads=False),
        stage=StageSpec(support_N_per_m=support, ring_radial_coupling=coupling),
        sources={s.name: s for s in sources},
        **kwargs,
    )


def kappa(support: float) -> float:
    kp = StageStiffness().path(ALPHA)
    return 2 * support / (3 * kp)


def fit(run, source: str, harmonic: int = 1):
    """Least-squares forward/backward phasors of one line, plus a constant."""
    kin = Kinematics.from_run(run)
    theta = harmonic * np.abs(kin.angle(source))
    u = run.sun_z + 1j * run.sun_y
    a = np.stack([np.ones_like(u), np.exp(1j * theta), np.exp(-1j * theta)], axis=1)
    coef, *_ = np.linalg.lstsq(a, u, rcond=None)
    return coef[1], coef[2], u - a @ coef


def test_carrier_runout_is_a_backward_1p_circle_of_radius_eps_cos_alpha():
    eps, beta = 50e-6, math.radians(30.0)
    sim = simulate(single(CarrierRunout(eccentricity_um=50.0, angle_deg=30.0)))
    fwd, bwd, resid = fit(sim.run, "carrier")
    radius = eps * math.cos(ALPHA) / (1 + kappa(FLOAT))
    assert abs(bwd) == pytest.approx(radius, rel=1e-9)
    assert abs(bwd) == pytest.approx(eps * math.cos(ALPHA), rel=2e-3)  # the float limit, O(kappa)
    assert abs(fwd) < 1e-12 and np.abs(resid).max() < 1e-12  # a pure circle
    # phase: u = eps cos(alpha) e^{-i(theta - beta - alpha - pi)}
    assert np.angle(bwd * np.exp(-1j * (beta + ALPHA + math.pi))) == pytest.approx(0, abs=1e-9)


def test_carrier_runout_equals_the_papers_eqs_1_2_with_beta_measured_the_other_way():
    eps, beta = 50e-6, math.radians(30.0)
    run = simulate(single(CarrierRunout(eccentricity_um=50.0, angle_deg=30.0))).run
    wt = Kinematics.from_run(run).carrier_angle
    beta_paper = -beta - 2 * ALPHA - math.pi / 2
    r = eps * math.cos(ALPHA) / (1 + kappa(FLOAT))
    np.testing.assert_allclose(run.sun_z, r * np.sin(wt + beta_paper + ALPHA), atol=1e-12)
    np.testing.assert_allclose(run.sun_y, r * np.cos(wt + beta_paper + ALPHA), atol=1e-12)


def test_a_rigid_ring_adds_the_radial_projection_in_quadrature():
    sim = simulate(single(CarrierRunout(eccentricity_um=50.0), coupling=1.0))
    _, bwd, _ = fit(sim.run, "carrier")
    assert abs(bwd) == pytest.approx(50e-6 / (1 + kappa(FLOAT)), rel=1e-9)


def test_planet_runout_appears_at_the_planet_spin_in_the_carrier():
    sim = simulate(single(PlanetRunout(eccentricity_um=[10.0, 0.0, 0.0]), seconds=120.0))
    run = sim.run
    kin = Kinematics.from_run(run)
    u = run.sun_z + 1j * run.sun_y
    spectrum = np.abs(np.fft.fft(u * np.hanning(u.size)))
    freqs = np.fft.fftfreq(u.size, 1 / run.sample_rate_hz)
    peak = abs(freqs[np.argmax(spectrum)])
    assert peak == pytest.approx(kin.frequency_hz("planet_rel_carrier"), abs=1 / 120.0)
    assert peak == pytest.approx(0.935, abs=0.01)  # not 1.303 Hz
    # one planet: a line along n_A, u = (2/3) E_A n_A / (1 + kappa), E_A = 2 cos(a) e_t
    fwd, bwd, _ = fit(run, "planet_rel_carrier")
    half = (2 / 3) * 2 * math.cos(ALPHA) * 10e-6 / (1 + kappa(FLOAT)) / 2
    assert abs(fwd) == pytest.approx(half, rel=1e-6)
    assert abs(bwd) == pytest.approx(half, rel=1e-6)


def test_in_phase_identical_planet_runouts_do_not_move_the_sun():
    sim = simulate(single(PlanetRunout(eccentricity_um=10.0, angle_deg=40.0)))
    u = sim.run.sun_z + 1j * sim.run.sun_y
    assert np.abs(u).max() < 1e-12  # common to every path: only the sun's rotation absorbs it


def kgamma(run):
    """ISO-style planet Kγ from the gauges: planet total over the mean planet."""
    per_planet = run["/planet_bearing/tangential"].sum(axis=(2, 3))
    return per_planet / per_planet.mean(axis=1, keepdims=True)


@pytest.mark.parametrize("support", [FLOAT, 3.7e8, 1e11])
def test_pinhole_error_raises_that_planets_kgamma_by_the_static_amount(support):
    delta = 80e-6
    sim = simulate(
        single(PlanetPositionError(tangential_um=[0.0, 0.0, 80.0]), seconds=2.0, support=support)
    )
    kp = StageStiffness().path(ALPHA)
    geometry = StageGeometry.of(sim.run.gearbox, 10e-3, 7.5)
    f_mean = 325e3 / sim.run.gearbox.ratio / geometry.sun_base_radius / 3
    e = 2 * math.cos(ALPHA) * delta
    k = kappa(support)
    expected = 1 + kp * (e - e / 3) * k / (1 + k) / f_mean
    kg = kgamma(sim.run)
    assert kg[:, 2] == pytest.approx(expected, rel=1e-9)
    assert sim.truth["kgamma_planet_mean"]["C"] == pytest.approx(expected, rel=1e-9)
    if support == FLOAT:
        assert kg[0, 2] - 1 < 1e-3  # enough float: statically determinate, equal sharing


def test_too_little_float_clearance_makes_sharing_unequal():
    source = PlanetPositionError(tangential_um=[0.0, 0.0, 80.0])
    free = simulate(single(source, seconds=1.0))
    case = single(source, seconds=1.0)
    case.stage.float_clearance_um = 20.0
    stopped = simulate(case)
    u_free = abs(free.run.sun_z[0] + 1j * free.run.sun_y[0])
    u_stop = abs(stopped.run.sun_z[0] + 1j * stopped.run.sun_y[0])
    assert u_free > 50e-6  # the sun would need (2/3) E_C of float
    # radial balance: K_m (u_free - u) = k_stop (u - c), K_m = (n/2) k_p + k_c
    k_m = 1.5 * StageStiffness().path(ALPHA) + FLOAT
    k_stop = StageStiffness().stop
    assert u_stop == pytest.approx((k_m * u_free + k_stop * 20e-6) / (k_m + k_stop), rel=1e-9)
    assert kgamma(stopped.run)[0, 2] > kgamma(free.run)[0, 2] + 0.05


def test_gravity_gives_a_1p_kgamma_cycle_120_degrees_apart():
    sim = simulate(single(Gravity(sun_mass_kg=120.0, planet_mass_kg=170.0), seconds=60.0))
    run = sim.run
    kin = Kinematics.from_run(run)
    kg = kgamma(run)
    theta = kin.carrier_angle
    basis = np.stack([np.ones_like(theta), np.cos(theta), np.sin(theta)], axis=1)
    coef, *_ = np.linalg.lstsq(basis, kg, rcond=None)
    amplitude = np.hypot(coef[1], coef[2])
    phase = np.arctan2(coef[2], coef[1])
    # analytic: bearing load 2 F cos(a) + dF from the sun weight on the meshes
    # minus the planet weight's tangential component (float limit, kappa -> 0)
    geometry = StageGeometry.of(run.gearbox, 10e-3, 7.5)
    f_mean = 325e3 / run.gearbox.ratio / geometry.sun_base_radius / 3
    b_mean = 2 * math.cos(ALPHA) * f_mean
    g = 9.81
    n, t = geometry.line_of_action, geometry.tangent
    # at theta = 0: down = -1; f = -m g; dF_i = -(2/3) n_i.f ; weight part -m g t_i.(-1)
    df0 = -(2 / 3) * np.real(np.conj(n) * (-120 * g)) / (1 + kappa(FLOAT))
    db0 = 2 * math.cos(ALPHA) * df0 - 170 * g * np.real(np.conj(t) * -1)
    # the cycle is a pure 1p of amplitude |db(theta)| / b_mean
    db90 = 2 * math.cos(ALPHA) * (-(2 / 3) * np.real(np.conj(n) * (-120 * g * -1j))) / (
        1 + kappa(FLOAT)
    ) - 170 * g * np.real(np.conj(t) * 1j)
    expected = np.hypot(db0, db90) / b_mean
    np.testing.assert_allclose(amplitude, expected, rtol=1e-6)
    assert 0.003 < amplitude[0] < 0.02
    spread = np.mod(np.diff(phase), 2 * np.pi)
    np.testing.assert_allclose(np.minimum(spread, 2 * np.pi - spread), 2 * np.pi / 3, atol=1e-6)


def test_time_domain_matches_the_linear_truth_for_the_full_grc_case():
    sim = simulate(load_case("grc-rated"), seconds=300.0, probe_noise_um=0.0)
    run = sim.run
    kin = Kinematics.from_run(run)
    lines: dict[tuple[str, int], list[complex]] = {}
    for c in sim.truth["components"]:
        acc = lines.setdefault((c["kinematic_source"], c["harmonic"]), [0j, 0j])
        acc[0] += c["forward_amplitude_m"] * np.exp(1j * c["forward_phase_rad"])
        acc[1] += c["backward_amplitude_m"] * np.exp(1j * c["backward_phase_rad"])
    u = run.sun_z + 1j * run.sun_y
    cols = [np.ones_like(u)]
    for source, h in lines:
        theta = h * np.abs(kin.angle(source))
        cols += [np.exp(1j * theta), np.exp(-1j * theta)]
    a = np.stack(cols, axis=1)
    coef, *_ = np.linalg.lstsq(a, u, rcond=None)
    offset = sim.truth["static_offset_m"]
    assert coef[0] == pytest.approx(offset["z"] + 1j * offset["y"], abs=2e-8)
    for i, (fwd, bwd) in enumerate(lines.values()):
        # second-order terms (stiffness variation x errors) stay below 20 nm
        assert abs(coef[1 + 2 * i] - fwd) < 2e-8
        assert abs(coef[2 + 2 * i] - bwd) < 2e-8
    assert np.sqrt(np.mean(np.abs(u - a @ coef) ** 2)) < 0.2e-6


def test_rigid_model_has_no_shaft_harmonics_and_low_damping_amplifies_4p_6p():
    rigid = simulate(load_case("grc-rigid-model"), seconds=10.0).truth["components"]
    flexible = simulate(load_case("grc-flexible-model"), seconds=10.0).truth["components"]
    measured = simulate(load_case("grc-rated"), seconds=10.0).truth["components"]

    def amp(components, label):
        return sum(
            c["forward_amplitude_m"] + c["backward_amplitude_m"]
            for c in components
            if c["component"] == label
        )

    assert amp(rigid, "main_shaft_2p") == 0.0
    assert amp(flexible, "main_shaft_2p") > 0.0
    for label in ("main_shaft_4p", "main_shaft_6p"):
        assert amp(flexible, label) > 2.0 * amp(measured, label)  # same compliance


def test_structure_transfer_is_one_at_zero_and_conjugate_backwards():
    s = Structure(fidelity="flexible", natural_frequency_hz=2.0, damping_ratio=0.1)
    assert s.transfer(0.0) == 1
    assert s.transfer(-1.0) == pytest.approx(np.conj(s.transfer(1.0)))
    assert abs(s.transfer(2.0)) == pytest.approx(1 / 0.2)


def test_varying_speed_keeps_every_line_on_its_kinematic_angle():
    case = single(CarrierRunout(eccentricity_um=50.0), seconds=120.0)
    case.operating.speed_variation = 0.02
    run = simulate(case).run
    assert run["/speed/main_shaft"].ndim == 1
    _, bwd, resid = fit(run, "carrier")
    assert abs(bwd) == pytest.approx(50e-6 * math.cos(ALPHA) / (1 + kappa(FLOAT)), rel=1e-9)
    assert np.abs(resid).max() < 1e-12


def test_rows_split_as_asked_and_cycle_out_of_phase_with_bending():
    case = load_case("grc-rated")
    case.sensors.gauge_noise_N = 0.0
    run = simulate(case, seconds=60.0).run
    rows = run["/planet_bearing/tangential"].sum(axis=3)
    ratio = rows[:, :, 0].mean() / rows[:, :, 1].mean()
    assert ratio == pytest.approx(1.13 / 0.87, rel=0.01)  # upwind carries ~30 % more
    up = rows[:, 0, 0] - rows[:, 0, 0].mean()
    down = rows[:, 0, 1] - rows[:, 0, 1].mean()
    assert np.corrcoef(up, down)[0, 1] < -0.5  # the rows trade load
