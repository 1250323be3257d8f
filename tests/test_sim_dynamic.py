"""The dynamic model (orbitsr.sim.dynamic) against the quasi-static model and physics.

Known answers and where they come from:

- Linear limit: with the bearing clearances closed, no coupling friction,
  constant mesh stiffness, stiff carrier and ring supports and a slow carrier
  (2 rpm, inertia negligible), the dynamic model solves the same equilibrium
  as the quasi-static one with a rigid ring (``ring_radial_coupling = 1``), so
  every line agrees to the issue's 2 % (measured: 0.05 %; 1.5 % on the 1p
  with planet weights, which the quasi-static model leaves out of the sun's
  equilibrium, hence planet weight 0 here).
- Energy: Newmark average acceleration conserves energy exactly for a linear
  system; the ledger (work in by the excitations, drive and loads = damping +
  change of stored energy) closes to 1e-6 of the damping losses at rated
  torque (measured), the test asks 1e-3.
- Time step: dt and dt/4 give every main line within 1 %, 10 % torque is
  bounded and independent of the step, and a step Newton cannot converge is
  an error, not a warning.
- A clearance that never closes cannot change anything: the same run to
  round-off (1e-15 m).
"""

from __future__ import annotations

import copy
import math
import subprocess
import sys

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from orbitsr.cli import main
from orbitsr.exceptions import CaseError, OrbitsrError, SimulationError
from orbitsr.kinematics import Kinematics
from orbitsr.sim import load_case, simulate
from orbitsr.sim.cases import SimCase
from orbitsr.sim.dynamic import DynamicSpec, respond
from orbitsr.sim.dynamic import simulate as simulate_dynamic
from orbitsr.sim.dynamic.params import contact_ratio
from orbitsr.sim.dynamic.truth import fit_lines

RPM = 2 * math.pi / 60
REV = 60.0 / 22.1  # one carrier revolution at rated speed, s


def _quiet(case: SimCase, *keep: str) -> SimCase:
    """A noise-free copy of ``case`` with only the sources in ``keep`` on (all if empty)."""
    c = copy.deepcopy(case)
    c.sensors.probe_noise_um = 0.0
    c.sensors.gauge_noise_N = 0.0
    if keep:
        for name, src in c.sources.items():
            src.enabled = name in keep
    return c


def _kin(case: SimCase, n: int) -> Kinematics:
    return Kinematics(case.gearbox.gearbox(), case.operating.rpm * RPM, 100.0, n)


@pytest.fixture(scope="module")
def rated() -> SimCase:
    return load_case("grc-rated")


def _phasors(truth: dict) -> dict[str, list[complex]]:
    out: dict[str, list[complex]] = {}
    for c in truth["components"]:
        fb = out.setdefault(c["component"], [0j, 0j])
        fb[0] += c["forward_amplitude_m"] * np.exp(1j * c["forward_phase_rad"])
        fb[1] += c["backward_amplitude_m"] * np.exp(1j * c["backward_phase_rad"])
    return out


def test_linear_limit_agrees_with_quasi_static(rated: SimCase) -> None:
    c = _quiet(rated)
    # the main-shaft moment reaches the sun through the shaft's tilt here, a
    # prescribed gain c·H·M there: not the same model (next test)
    for name in ("gear_coupling_misalignment", "sun_spline_coupling", "main_shaft_bending"):
        c.sources[name].enabled = False
    c.operating.rpm = 2.0
    c.sources["mesh_variation"].stiffness_variation = 0.0  # type: ignore[attr-defined]
    c.sources["gravity"].planet_mass_kg = 0.0  # type: ignore[attr-defined]
    c.stage.ring_radial_coupling = 1.0
    d = c.dynamic
    d.planet_bearing_clearance_um = 0.0
    d.carrier_support_N_per_m = d.ring_mount_N_per_m = 1e12
    d.ring_torsion_Nm_per_rad = 1e12
    d.shaft_tilt_Nm_per_rad = 1e14  # a rigid carrier, as the quasi-static model's
    seconds = 60.0  # two carrier revolutions at 2 rpm
    qs = simulate(c, seconds=seconds)
    expected = _phasors(qs.truth)
    r = respond(c, seconds)
    lines, mean = fit_lines(r.probe, r.t, _kin(c, r.t.size))
    # carrier runout + sun weight at 1p; planet runout; transmission error
    for label in ("carrier_1p", "planet_runout", "mesh"):
        f, b = expected[label]
        scale = max(abs(f), abs(b))
        assert abs(lines[label][0] - f) <= 0.02 * scale, label
        assert abs(lines[label][1] - b) <= 0.02 * scale, label
    off = qs.truth["static_offset_m"]
    assert abs(mean - complex(off["z"], off["y"])) <= 0.02 * abs(complex(off["z"], off["y"]))
    kg = r.bearing.mean(axis=0) / r.bearing.mean()
    expected_kg = np.array(list(qs.truth["kgamma_planet_mean"].values()))
    # planet C's pinhole: Kγ − 1 agrees to 2 %
    np.testing.assert_allclose(kg - 1, expected_kg - 1, rtol=0.02)


def test_a_tilt_of_the_main_shaft_moves_the_sun_as_the_same_shift_by_runout(
    rated: SimCase,
) -> None:
    """Floating sun, linear contacts: the sun cannot tell a carrier shift L φ at its
    pins (the shaft tilted by the rotor moment) from a ring offset −L φ (runout).

    Known answer: probe / (L φ) from bending = probe / (−a) from runout, both
    backward 1p phasors, to 2 %. It fails if the tilt does not reach the pins,
    acts with the wrong lever or sign, or if the probes ignore the carrier's
    shift at the gear plane.
    """
    c = _quiet(rated)
    for src in c.sources.values():
        src.enabled = False
    c.operating.rpm = 2.0
    c.stage.support_N_per_m = 1.0  # floating: the sun support does not tell the frames apart
    c.dynamic.planet_bearing_clearance_um = 0.0
    c.dynamic.ring_mount_N_per_m = 1e12
    seconds = 30.0
    kin = _kin(c, round(seconds * 100))
    bend = copy.deepcopy(c)
    bend.sources["main_shaft_bending"].enabled = True
    rb = respond(bend, seconds)
    tilt = rb.stage.tilt_lever * (
        rb.record.x[rb.grid.n_warm :, rb.stage.tilt]
        + 1j * rb.record.x[rb.grid.n_warm :, rb.stage.tilt + 1]
    )
    shift, _ = fit_lines(tilt, rb.t, kin)
    lines_b, _ = fit_lines(rb.probe, rb.t, kin)
    run = copy.deepcopy(c)
    run.sources["carrier_runout"].enabled = True
    rr = respond(run, seconds)
    lines_r, _ = fit_lines(rr.probe, rr.t, kin)
    ro = run.sources["carrier_runout"]
    a_b = ro.eccentricity_um * 1e-6 * np.exp(1j * math.radians(ro.angle_deg))  # type: ignore[attr-defined]
    by_tilt = lines_b["carrier_1p"][1] / shift["carrier_1p"][1]
    by_runout = lines_r["carrier_1p"][1] / (-a_b)
    assert abs(shift["carrier_1p"][1]) > 1e-6  # the tilt does shift the pins (µm)
    assert abs(by_tilt - by_runout) <= 0.02 * abs(by_runout)


def test_a_stiffer_sun_support_shrinks_the_sun_float_lines(rated: SimCase) -> None:
    """Causality: the main-shaft moment tilts the carrier, and the sun follows it
    because it floats; holding it harder (support ×4) must shrink the sun's own
    lines, and the probes (on the carrier) then see the carrier's shift, no
    more. The old one-way ring offset, whose gain grew with the support, made
    the 2p grow (5.96 → 9.73 µm) and a pinned sun move 1.4 mm."""
    c = _quiet(rated, "main_shaft_bending", "gear_coupling_misalignment")
    held = copy.deepcopy(c)
    held.stage.support_N_per_m = 4 * c.stage.support_N_per_m
    kin = _kin(c, round(2 * REV * 100))
    sun, probe, shift = [], [], []
    for case in (c, held):
        r = respond(case, 2 * REV)
        x = r.record.x[r.grid.n_warm :]
        tilt = r.stage.tilt
        pins = x[:, 0] + 1j * x[:, 1] + r.stage.tilt_lever * (x[:, tilt] + 1j * x[:, tilt + 1])
        for out, u in ((sun, x[:, 6] + 1j * x[:, 7]), (probe, r.probe), (shift, pins)):
            lines, _ = fit_lines(u, r.t, kin)
            out.append({k: max(abs(f), abs(b)) for k, (f, b) in lines.items()})
    for label in ("carrier_1p", "main_shaft_2p"):
        assert sun[1][label] < 0.6 * sun[0][label], label
        assert probe[1][label] < 1.05 * shift[1][label], label


def test_the_coupling_2p_comes_from_its_misalignment_and_contact_pattern(
    rated: SimCase,
) -> None:
    """Causality at the gear coupling: no misalignment, no 2p; a contact pattern
    twice as sensitive to misalignment (less crowning) gives a larger 2p.

    Measured (coupling alone, 2 revolutions, larger of F, B): 5.994 µm as
    shipped, 3e-15 m aligned, 11.79 µm with the pattern's sensitivity
    doubled. Friction is not asserted: in this model it makes a fixed-space
    moment and odd shaft orders, not the 2p (doubled: 5.994 µm, unchanged;
    docs/simulator.md).
    """
    c = _quiet(rated, "gear_coupling_misalignment")
    kin = _kin(c, round(2 * REV * 100))

    def two_p(case: SimCase) -> float:
        r = respond(case, 2 * REV)
        lines, _ = fit_lines(r.probe, r.t, kin)
        return max(abs(lines["main_shaft_2p"][0]), abs(lines["main_shaft_2p"][1]))

    base = two_p(c)
    aligned = copy.deepcopy(c)
    aligned.dynamic.coupling_misalignment_mrad = [0.0, 0.0]
    aligned.dynamic.coupling_misalignment_mrad_per_kN = [0.0, 0.0]
    sharper = copy.deepcopy(c)
    sharper.dynamic.coupling_load_modulation_per_mrad *= 2
    assert base > 1e-6
    assert two_p(aligned) < 0.01 * base
    assert two_p(sharper) > 1.2 * base


def test_energy_balance_over_a_steady_stretch(rated: SimCase) -> None:
    """Work in (excitations, drive and load torques, weights) = damping + stored energy."""
    c = _quiet(rated)
    r = respond(c, REV)
    led = r.record.ledger[r.grid.n_warm :]
    d_energy = led[-1, 0] - led[0, 0]
    work_in = (led[-1, 1] - led[0, 1]) + (led[-1, 2] - led[0, 2])
    damping = led[-1, 3] - led[0, 3]
    # J per revolution (measured: excitations +4.31, loads -4.17, damping 0.046,
    # stored +0.10; the 59 J of damping the rectangular mesh cycle's jumps fed
    # into the unresolved modes is gone with the sliced mesh)
    excitation = led[-1, 2] - led[0, 2]
    assert excitation > 0.3 and damping > 0.01
    assert abs(work_in - damping - d_energy) <= 1e-3 * damping


MAIN_LINES = ("carrier_1p", "main_shaft_2p", "planet_runout", "sun_runout", "mesh")


def test_every_main_line_converges_between_dt_and_a_quarter_of_it(rated: SimCase) -> None:
    """dt = 1.25 ms (20 steps per mesh period) against dt/4: every main line within 1 %.

    With the rectangular (unsliced) mesh stiffness the probe signal moved by
    0.95 µm rms between 1.25 ms and 43 µs steps; with the sliced helical mesh
    by 0.025 µm (measured), so the bound 0.1 µm fails on the old kernel.
    """
    c = _quiet(rated)
    fine = copy.deepcopy(c)
    fine.dynamic.steps_per_mesh = 4 * c.dynamic.steps_per_mesh
    coarse_r, fine_r = respond(c, 4 * REV), respond(fine, 4 * REV)
    assert fine_r.grid.dt <= coarse_r.grid.dt / 3.5
    kin = _kin(c, coarse_r.t.size)
    coarse, _ = fit_lines(coarse_r.probe, coarse_r.t, kin)
    ref, _ = fit_lines(fine_r.probe, fine_r.t, kin)
    for label in MAIN_LINES:
        scale = max(abs(ref[label][0]), abs(ref[label][1]))
        err = max(abs(coarse[label][0] - ref[label][0]), abs(coarse[label][1] - ref[label][1]))
        assert err <= 0.01 * scale, (label, err / scale)
    rms = np.sqrt(np.mean(np.abs(coarse_r.probe - fine_r.probe) ** 2))
    assert rms < 0.1e-6


def test_light_load_is_bounded_and_its_contact_loss_counted(rated: SimCase) -> None:
    """10 % torque: the teeth stay in contact, and the orbit does not depend on the step.

    Before (Newton's unconverged iterate accepted): a 1.7 mm orbit with mesh
    forces −213× their mean. Measured now: 117 µm at dt and at dt/8, the
    smallest mesh force 988 N of a 19 kN mean. At 1 % torque the meshes
    rattle through their backlash, and the truth counts it.
    """
    c = _quiet(rated)
    c.operating.torque_kNm = 32.5
    coarse = respond(c, 2.0)
    fine_case = copy.deepcopy(c)
    fine_case.dynamic.steps_per_mesh = 8 * c.dynamic.steps_per_mesh
    fine = respond(fine_case, 2.0)
    assert np.max(np.abs(coarse.probe - fine.probe)) < 1e-6
    assert np.abs(coarse.probe).max() < 200e-6  # rated torque's orbit is ~60 µm + offset
    assert coarse.record.mesh_force.min() > 0.0
    assert coarse.record.contact_open_steps.sum() == 0
    c.operating.torque_kNm = 3.25
    sim = simulate_dynamic(c, seconds=3.0, truth=False)
    loss = sim.truth["integration"]["contact_loss"]
    # sun meshes lose contact (or flip to the back flank) for over a fifth of the time
    for i in range(3):
        m = loss[f"sun_mesh_{i}"]
        assert m["open_fraction"] + m["back_flank_fraction"] > 0.2
    assert loss["worst_mesh_time_s"] > 0.2 * 4.0  # of 4 s (3 s + 1 s warm-up)
    assert sim.truth["integration"]["steps_subdivided"] > 0


def test_a_step_newton_cannot_converge_raises_and_says_where(rated: SimCase) -> None:
    """1 % torque: whole steps fail while the teeth rattle; without sub-steps that is an error."""
    c = _quiet(rated)
    c.operating.torque_kNm = 3.25
    c.dynamic.max_step_halvings = 0
    with pytest.raises(SimulationError, match=r"at step \d+ of \d+ \(t = -?[0-9.]+ s\).*Newton"):
        respond(c, 3.0)


def test_a_clearance_that_never_closes_changes_nothing(rated: SimCase) -> None:
    c = _quiet(rated)
    base = respond(c, 2.0)
    wide = copy.deepcopy(c)
    wide.stage.float_clearance_um = 1000.0  # the orbit is ~60 µm
    wide.dynamic.backlash_um = 3000.0  # rated torque never opens a mesh
    other = respond(wide, 2.0)
    assert np.max(np.abs(other.probe - base.probe)) < 1e-15
    # and one that does close holds the sun inside it (plus the stop's deflection)
    tight = copy.deepcopy(c)
    tight.stage.float_clearance_um = 30.0
    held = respond(tight, 2.0)
    sun = held.record.x[:, 6] + 1j * held.record.x[:, 7]  # the sun itself, not the probes
    free = base.record.x[:, 6] + 1j * base.record.x[:, 7]
    assert np.abs(free).max() > 60e-6
    # held at 30 µm, plus the stop's rounding (0.5 µm) and its deflection: the
    # meshes push with under 100 kN (k_path ~0.7 GN/m over < 140 µm), 2e10 N/m
    assert 30e-6 < np.abs(sun).max() < 30e-6 + 0.5e-6 + 100e3 / 2e10


@pytest.mark.parametrize(
    ("mechanism", "line", "direction"),
    [
        ("carrier_runout", "carrier_1p", 1),
        ("gravity", "carrier_1p", 1),
        ("main_shaft_bending", "carrier_1p", 1),
        ("planet_runout", "planet_runout", 0),
        ("mesh_variation", "mesh", 1),
        ("gear_coupling_misalignment", "main_shaft_2p", 0),
    ],
)
def test_each_mechanism_alone_puts_its_line_where_the_paper_does(
    rated: SimCase, mechanism: str, line: str, direction: int
) -> None:
    c = _quiet(rated, mechanism)
    r = respond(c, 4 * REV)
    lines, _ = fit_lines(r.probe, r.t, _kin(c, r.t.size))
    amp = {k: max(abs(f), abs(b)) for k, (f, b) in lines.items()}
    if mechanism == "gear_coupling_misalignment":
        # the coupling's friction also leaves a fixed moment (1p): the paper's
        # line is the largest of the even harmonics, and the largest line of all
        even = {k: amp[k] for k in ("main_shaft_2p", "main_shaft_4p", "main_shaft_6p")}
        assert max(even, key=even.__getitem__) == line
    assert max(amp, key=amp.__getitem__) == line
    assert amp[line] > 0.1e-6
    # runouts and weights whirl backwards at 1p in the carrier frame
    if direction:
        f, b = lines[line]
        assert abs(b) > 2 * abs(f) if line == "carrier_1p" else True


def test_sun_spline_lines_are_where_its_kinematics_put_them(rated: SimCase) -> None:
    """The spline's friction and contact pattern, fixed-space misalignment: 1p and θ_SC.

    The paper names 2 f_S; this mechanism gives the sun's frame's orders 0 and
    −1 turned into the carrier's: f_SC (a constant shear turning with the sun)
    and a backward 1p (the friction's fixed moment). docs/simulator.md says why.
    """
    c = _quiet(rated, "sun_spline_coupling")
    r = respond(c, 4 * REV)
    lines, _ = fit_lines(r.probe, r.t, _kin(c, r.t.size))
    amp = {k: max(abs(f), abs(b)) for k, (f, b) in lines.items()}
    top2 = sorted(amp, key=amp.__getitem__)[-2:]
    assert set(top2) == {"carrier_1p", "sun_runout"}
    assert amp["sun_2p"] < 0.05 * amp["sun_runout"]


def test_a_changing_speed_costs_the_drive_the_inertia_torque(rated: SimCase) -> None:
    """ΔT = J Ω̇ with J = I_C + n I_P (1 − R/P)² + n m_P R_c² + I_S (1 + R/S)² (power balance)."""
    c = _quiet(rated)
    for src in c.sources.values():
        src.enabled = False
    c.operating.speed_variation, c.operating.speed_period_s = 0.05, 5.0
    r = respond(c, 10.0)
    d = c.dynamic
    rc = 10e-3 / math.cos(math.radians(7.5)) * (21 + 39) / 2
    j = (
        d.carrier_inertia_kgm2
        + 3 * d.planet_inertia_kgm2 * (1 - 99 / 39) ** 2
        + 3 * d.planet_mass_kg * rc**2
        + d.sun_inertia_kgm2 * (1 + 99 / 21) ** 2
    )
    k = 2 * math.pi / 5.0
    expected = j * 22.1 * RPM * 0.05 * k  # 26.6 N·m, in phase with cos(kt)
    a = np.stack([np.ones_like(r.t), np.cos(k * r.t), np.sin(k * r.t)], axis=1)
    coef = np.linalg.lstsq(a, r.torque - 325e3, rcond=None)[0]
    assert coef[1] == pytest.approx(expected, rel=1e-3)
    assert abs(coef[2]) < 1e-3 * expected


def test_contact_ratio_of_the_grc_sun_mesh() -> None:
    # 21/39 teeth, m_t = 10/cos 7.5° = 10.086 mm, α = 20°, full depth, by hand:
    # (√(116.0² − 99.52²) + √(206.8² − 184.8²) − 302.6 sin 20°) / (π m_t cos 20°)
    # = (59.58 + 92.70 − 103.49) / 29.78 = 1.639
    mt = 10e-3 / math.cos(math.radians(7.5))
    assert contact_ratio(21, 39, mt, math.radians(20)) == pytest.approx(1.639, abs=0.002)
    assert 1.0 < contact_ratio(39, 99, mt, math.radians(20), internal=True) < 2.0


def _entries(planet: int, ring: int, mt: float, alpha: float) -> tuple[float, float]:
    """Tooth-by-tooth: the planet angle (turning backwards, as in the carrier frame) at
    which a new pair first enters contact at the sun mesh and at the ring mesh.

    Each loaded planet flank is an involute; its contact point lies on the mesh's line
    of action at the base-circle arc from its origin to the line's tangency point.
    Sun mesh (pitch point at planet angle π): loaded flank = each tooth's leading side,
    origin at its pitch crossing + inv α, tangency at π − α; the pair enters at the
    planet's tip. Ring mesh (pitch point at 0): the other side, origin at its pitch
    crossing − inv α, tangency at α; the pair enters at the ring's tip.
    """
    inv = math.tan(alpha) - alpha
    rp, rr = mt * planet / 2, mt * ring / 2
    rbp = rp * math.cos(alpha)
    s_enter_sun = math.sqrt((rp + mt) ** 2 - rbp**2)  # from the planet's tangency point
    ring_tip = math.sqrt((rr - mt) ** 2 - (rr * math.cos(alpha)) ** 2)
    s_enter_ring = rp * math.sin(alpha) - (rr * math.sin(alpha) - ring_tip)
    assert 0 < s_enter_ring < s_enter_sun
    half = math.pi / (2 * planet)  # half a standard tooth's thickness, as an angle
    teeth = 2 * math.pi * np.arange(planet) / planet
    delta = np.linspace(0.0, -2 * 2 * math.pi / planet, 200_001)  # two mesh cycles

    def wrapped(a: np.ndarray) -> np.ndarray:
        return np.mod(a + math.pi, 2 * math.pi) - math.pi

    # arc positions (m) of every loaded flank's contact, for every planet angle
    sun = rbp * wrapped(teeth[None, :] + half + inv + delta[:, None] - (math.pi - alpha))
    ring = rbp * wrapped(alpha - (teeth[None, :] - half - inv + delta[:, None]))
    # sun side: contacts run towards the tangency point (s falls) and enter at the tip
    hit_sun = np.flatnonzero(((sun[:-1] > s_enter_sun) & (sun[1:] <= s_enter_sun)).any(axis=1))
    # ring side: contacts run away from it (s grows) and enter at the ring's tip
    hit_ring = np.flatnonzero(
        ((ring[:-1] < s_enter_ring) & (ring[1:] >= s_enter_ring)).any(axis=1)
    )
    return float(-delta[hit_sun[0]]), float(-delta[hit_ring[0]])


@pytest.mark.parametrize("planet", [39, 40, 27])
def test_ring_sun_mesh_phase_from_the_tooth_geometry(planet: int) -> None:
    """The closed form against a tooth-by-tooth count of involute contacts: for the
    GRC's 39-tooth planet (0.228 cycles), an even count (half a cycle more) and another
    odd one, with the ring sized to fit a 21-tooth sun (whose size does not enter)."""
    from orbitsr.sim.dynamic.params import ring_sun_mesh_phase

    mt, alpha = 10e-3 / math.cos(math.radians(7.5)), math.radians(20)
    ring = 99 if planet == 39 else 21 + 2 * planet  # a 21-tooth sun
    at_sun, at_ring = _entries(planet, ring, mt, alpha)
    cycle = 2 * math.pi / planet
    # the ring's cycle leads by γ: it enters γ cycles before the sun does
    measured = ((at_sun - at_ring) / cycle) % 1.0
    expected = ring_sun_mesh_phase(planet, ring, mt, alpha)
    assert min(abs(measured - expected), 1 - abs(measured - expected)) < 1e-4
    if planet == 39:
        assert expected == pytest.approx(0.228, abs=0.001)


def test_dynamic_table_is_checked() -> None:
    with pytest.raises(CaseError, match="steps_per_mesh"):
        DynamicSpec(steps_per_mesh=5)
    with pytest.raises(CaseError, match="coupling_misalignment_mrad"):
        DynamicSpec(coupling_misalignment_mrad=[1.0])


def test_a_case_file_dynamic_table_is_read_and_checked(tmp_path) -> None:
    f = tmp_path / "cases.toml"
    f.write_text('[mine]\nextends = "grc-rated"\n[mine.dynamic]\nbacklash_um = 150.0\n')
    assert load_case("mine", f).dynamic.backlash_um == 150.0
    f.write_text('[mine]\nextends = "grc-rated"\n[mine.dynamic]\nbacklash = 150.0\n')
    with pytest.raises(CaseError, match="backlash_um"):
        load_case("mine", f)


def test_unknown_fidelity_is_refused(rated: SimCase) -> None:
    with pytest.raises(OrbitsrError, match="quasi-static"):
        simulate(rated, fidelity="multibody", seconds=1.0)


@pytest.mark.slow
def test_synth_dynamic_writes_the_run_contract(tmp_path) -> None:
    out = tmp_path / "dyn.h5"
    res = CliRunner().invoke(
        main, ["synth", "grc-rated", "--fidelity", "dynamic", "--seconds", "3", "-o", str(out)]
    )
    assert res.exit_code == 0, res.output
    with h5py.File(out) as f:
        assert f["sun/y"].shape == (300,)
        assert f["planet_bearing/tangential"].shape == (300, 3, 2, 6)
        assert f["loads/bending_z"].shape == (300,)
    assert (tmp_path / "dyn.truth.json").exists()


def test_import_orbitsr_does_not_import_numba() -> None:
    code = "import sys, orbitsr, orbitsr.sim; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip() == "False", out.stderr


@pytest.mark.parametrize(("planets", "singles", "pairs"), [(3, 6, 7), (4, 9, 7), (5, 6, 10)])
def test_lin_parker_modal_structure_on_the_mean_stiffness(
    planets: int, singles: int, pairs: int
) -> None:
    """Lin & Parker (1999), equally spaced planets, 3(N + 3) coordinates: 6 rotational
    modes (single), 6 translational pairs and 3 planet modes of multiplicity N − 3.

    The carrier's tilt (two more coordinates, isotropic like a translation)
    adds one translational pair. N = 3: 6 singles, 7 pairs; N = 4: the planet
    modes are single (9, 7); N = 5: they are pairs (6, 10).
    """
    from orbitsr.sim.dynamic.assemble import assemble, natural_frequencies

    psi = 2 * np.pi * np.arange(planets) / planets
    zeros = np.zeros(planets)
    stage = assemble(
        teeth=(99, 39, 21), psi=psi, alpha=math.radians(20), module_n=0.01, helix_deg=7.5,
        stiff={"sun_mesh": 1.0e9, "ring_mesh": 1.5e9, "bearing": 2.0e9, "support": 3.7e8,
               "float_clearance": math.inf, "stop": 0.0},
        spec=DynamicSpec(), torque_Nm=325e3, weights=(120.0, 170.0), te=(zeros, zeros),
        stiffness_variation=0.0, planet_runout=zeros.astype(complex), pinhole=zeros,
        gravity_on=False,
    )  # fmt: skip
    f = natural_frequencies(stage)
    assert f.size == 3 * (planets + 3) + 2
    groups: list[list[float]] = []
    for value in f:
        if groups and value - groups[-1][-1] <= 1e-6 * max(value, 1.0):
            groups[-1].append(value)
        else:
            groups.append([value])
    sizes = [len(g) for g in groups]
    assert sizes.count(1) == singles
    assert sizes.count(2) == pairs
    assert sum(sizes) == f.size
