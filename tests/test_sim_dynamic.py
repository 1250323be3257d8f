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
  change of stored energy) closes to far under 1 % of the damping losses.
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
from orbitsr.exceptions import CaseError, OrbitsrError
from orbitsr.kinematics import Kinematics
from orbitsr.sim import load_case, simulate
from orbitsr.sim.cases import SimCase
from orbitsr.sim.dynamic import DynamicSpec, respond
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
    for name in ("gear_coupling_misalignment", "sun_spline_coupling"):
        c.sources[name].enabled = False
    c.operating.rpm = 2.0
    c.sources["mesh_variation"].stiffness_variation = 0.0  # type: ignore[attr-defined]
    c.sources["gravity"].planet_mass_kg = 0.0  # type: ignore[attr-defined]
    c.stage.ring_radial_coupling = 1.0
    d = c.dynamic
    d.planet_bearing_clearance_um = 0.0
    d.carrier_support_N_per_m = d.ring_mount_N_per_m = 1e12
    d.ring_torsion_Nm_per_rad = 1e12
    seconds = 60.0  # two carrier revolutions at 2 rpm
    qs = simulate(c, seconds=seconds)
    expected = _phasors(qs.truth)
    r = respond(c, seconds)
    lines, mean = fit_lines(r.probe, r.t, _kin(c, r.t.size))
    # carrier runout + sun weight + rotor bending at 1p; planet runout; transmission error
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


def test_energy_balance_over_a_steady_stretch(rated: SimCase) -> None:
    """Work in (excitations, drive and load torques, weights) = damping + stored energy."""
    c = _quiet(rated)
    r = respond(c, REV)
    led = r.record.ledger[r.grid.n_warm :]
    d_energy = led[-1, 0] - led[0, 0]
    work_in = (led[-1, 1] - led[0, 1]) + (led[-1, 2] - led[0, 2])
    damping = led[-1, 3] - led[0, 3]
    assert damping > 10.0  # J per revolution: the meshes and supports do dissipate
    assert abs(work_in - damping - d_energy) <= 0.01 * damping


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
