"""Aliasing, housing-fixed probes and modulation sidebands (issue 16 items 3, 5, 6).

Signals are written here with numpy from the run-file contract's definitions
(θ_C = ω_C t; sun 2p at 2(1 + R/S)θ_C; planet runout at (R/P)θ_C; mesh at
R θ_C), not through orbitsr.sim.

Tolerances come from the Cramér–Rao bound. White noise of σ per axis over N
samples gives a single channel's amplitude an SE of σ·sqrt(2/N); a whirl
phasor, seen on both channels, has SE σ/√N per component (the discover JSON's
``amplitude_se_m``). Amplitudes must agree within 4 such SEs (a 6e-5
two-sided miss per check). A modulation index m from a parent A and its two
sidebands has SE ≈ (σ/√N)·sqrt(2 + m²)/A; it must agree within 4 of those.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from orbitsr import Kinematics, Run
from orbitsr.diagnose.decompose import line_key
from orbitsr.discovery import discover
from orbitsr.kinematics import alias_hz
from orbitsr.library import (
    OFFSET_LABEL,
    KinematicLibrary,
    as_sideband,
    display_name,
    fixed_frequency_term,
    make_term,
    modulation,
)
from tests.conftest import GRC, RPM

SIGMA = 2e-6
FS = 100.0
SECONDS = 200.0
N = round(SECONDS * FS)
SE = SIGMA / math.sqrt(N)  # phasor SE per component, both channels
TOL = 4 * SE

R, P, S = GRC.ring_teeth, GRC.planet_teeth, GRC.sun_teeth
SUN2 = 2 * (1 + R / S)
PLANET = R / P


def make_run(w: np.ndarray, speed: float, frame: str = "carrier", seed: int = 0) -> Run:
    rng = np.random.default_rng(seed)
    w = w + SIGMA * (rng.standard_normal(w.size) + 1j * rng.standard_normal(w.size))
    return Run(
        gearbox=GRC,
        sample_rate_hz=FS,
        data={"/sun/y": w.imag, "/sun/z": w.real, "/speed/main_shaft": np.float64(speed)},
        name=f"frames-{frame}",
        sun_frame=frame,
    )


def whirls(doc: dict) -> dict[tuple[str, int], complex]:
    """(physical label, carrier-frame direction) -> fitted phasor, every whirl of every row."""
    out: dict[tuple[str, int], complex] = {}
    for row in doc["terms"]:
        fwd = row["amplitude_m"] * np.exp(1j * row["phase_rad"])
        bwd = row["backward_amplitude_m"] * np.exp(1j * row["backward_phase_rad"])
        for key, z in (("forward", fwd), ("backward", bwd)):
            label = row.get(f"{key}_component", row["component"])
            sense = row.get(f"{key}_carrier_frame_whirl", key)
            if label is not None:
                out[(label, 1 if sense == "forward" else -1)] = z
    return out


def assert_phasor(got: complex, want: complex) -> None:
    assert abs(got - want) <= TOL * math.sqrt(2), (got, want, TOL)


# -- item 3: aliasing ----------------------------------------------------------


def test_alias_frequency():
    assert alias_hz(54.45, 100.0) == pytest.approx(45.55)
    assert alias_hz(108.9, 100.0) == pytest.approx(8.9)
    assert alias_hz(30.0, 100.0) == 30.0


@pytest.fixture(scope="module")
def aliased():
    """33 rpm: the mesh at 99 × 0.55 = 54.45 Hz, sampled at 100 Hz with no anti-alias filter."""
    w_c = 33.0 * RPM
    theta = w_c * np.arange(N) / FS
    mesh_f, mesh_b = 3e-6 * np.exp(0.4j), 1e-6 * np.exp(-1.1j)
    carrier = 20e-6
    w = carrier * np.exp(1j * theta) + mesh_f * np.exp(1j * R * theta)
    w = w + mesh_b * np.exp(-1j * R * theta) + (3e-6 - 1e-6j)
    return discover(make_run(w, w_c)).to_dict(), (carrier, mesh_f, mesh_b)


def test_mesh_above_nyquist_is_found_at_its_alias_with_its_label(aliased):
    doc, (carrier, mesh_f, mesh_b) = aliased
    rows = {r["component"]: r for r in doc["terms"]}
    assert set(rows) == {"carrier_1p", "mesh"}
    mesh = rows["mesh"]
    assert mesh["frequency_hz"] == pytest.approx(45.55, abs=1e-6)
    assert mesh["aliased_from_hz"] == pytest.approx(54.45, abs=1e-6)
    assert mesh["order"] == pytest.approx(R)
    found = whirls(doc)
    assert_phasor(found[("mesh", 1)], mesh_f)
    assert_phasor(found[("mesh", -1)], mesh_b)
    assert_phasor(found[("carrier_1p", 1)], carrier)
    assert "aliased_from_hz" not in rows["carrier_1p"]
    assert any("alias" in n and "mesh 54.450 -> 45.550 Hz" in n for n in doc["notes"])


# -- item 5: housing-fixed probes ---------------------------------------------


def test_probe_frame_orders_forward_up_backward_down():
    kin = Kinematics(GRC, 22.1 * RPM, FS, 100, "fixed")
    fwd = make_term(kin, "sun", 2)
    assert fwd.order == pytest.approx(SUN2 + 1)
    assert fwd.component == "sun_2p" and fwd.whirl(0).direction == 1 and fwd.whirl(1) is None
    bwd = make_term(kin, "planet_rel_carrier", 1, whirl=-1)
    assert bwd.order == pytest.approx(PLANET - 1)
    assert bwd.whirl(1).label == "planet_runout" and bwd.whirl(0) is None
    terms = {round(t.order, 6): t for t in KinematicLibrary().terms(kin)}
    # gravity (backward carrier 1p) is the constant: no term at order 0
    assert 0.0 not in terms
    assert terms[1.0].whirl(0).label == OFFSET_LABEL  # carrier-fixed offset: forward 1p
    assert terms[2.0].component == "carrier_1p"
    assert (terms[3.0].whirl(0).label, terms[3.0].whirl(1).label) == (
        "main_shaft_2p",
        "main_shaft_4p",
    )
    carrier = Kinematics(GRC, 22.1 * RPM, FS, 100)
    assert make_term(carrier, "sun", 2).order == pytest.approx(SUN2)


@pytest.fixture(scope="module")
def housing():
    """The issue's case as housing probes see it: w_F = g + e^{iθ_C}(c + Σ carrier-frame lines)."""
    w_c = 22.1 * RPM
    theta = w_c * np.arange(N) / FS
    lines = {  # label: (carrier order, forward, backward)
        "carrier_1p": (1.0, 20e-6 * np.exp(0.3j), 0j),  # its backward part is gravity-like
        "main_shaft_2p": (2.0, 15e-6 * np.exp(-0.8j), 0j),
        "sun_2p": (SUN2, 8e-6 * np.exp(1.9j), 0j),
        "planet_runout": (PLANET, 2e-6 * np.exp(0.5j), 5e-6 * np.exp(-2.0j)),
    }
    gravity, offset = -40e-6 + 0j, 4e-6 * np.exp(1.2j)
    w_carrier = np.full(N, offset)
    for q, f, b in lines.values():
        w_carrier = w_carrier + f * np.exp(1j * q * theta) + b * np.exp(-1j * q * theta)
    w = gravity + np.exp(1j * theta) * w_carrier
    return discover(make_run(w, w_c, "fixed", seed=3)).to_dict(), lines, offset


def test_housing_probes_give_the_physical_sources(housing):
    doc, lines, offset = housing
    comps = {r["component"] for r in doc["terms"]}
    assert "unexplained" not in comps
    assert comps == {*lines, OFFSET_LABEL}
    found = whirls(doc)
    for label, (_, fwd, bwd) in lines.items():
        assert_phasor(found[(label, 1)], fwd)
        if abs(bwd) > 0:
            assert_phasor(found[(label, -1)], bwd)
    assert_phasor(found[(OFFSET_LABEL, 1)], offset)
    # every fitted whirl with no source behind it is noise
    for key, z in found.items():
        if key[0] not in lines and key != (OFFSET_LABEL, 1):
            assert abs(z) < 5 * SE, (key, abs(z))


def test_housing_probes_see_each_line_one_order_up(housing):
    doc, _, _ = housing
    rows = {
        r["component"]: r for r in doc["terms"] if r["amplitude_m"] > r["backward_amplitude_m"]
    }
    assert rows["carrier_1p"]["order"] == pytest.approx(2.0)
    assert rows["main_shaft_2p"]["order"] == pytest.approx(3.0)
    assert rows["sun_2p"]["order"] == pytest.approx(SUN2 + 1)
    assert rows["sun_2p"]["forward_carrier_frame_order"] == pytest.approx(SUN2)
    back = next(r for r in doc["terms"] if r["component"] == "planet_runout" and r["order"] < 2)
    assert back["order"] == pytest.approx(PLANET - 1)
    assert back["backward_carrier_frame_whirl"] == "backward"


def test_housing_probes_with_a_paper_line_in_both_whirls_fit_eqs_4_5():
    """Sun 2p forward and backward are two terms for housing probes (orders q+1 and q-1):
    the Eqs. 4-5 check reads each whirl where it is, and Eqs. 1-2, whose backward
    carrier 1p is then the probes' own offset, are left out with a note, not a crash."""
    w_c = 22.1 * RPM
    theta = w_c * np.arange(N) / FS
    e_m, e_s, back = 15e-6 * np.exp(-0.8j), 8e-6 * np.exp(1.9j), 3e-6 * np.exp(0.4j)
    w_carrier = (
        e_m * np.exp(2j * theta)
        + e_s * np.exp(1j * SUN2 * theta)
        + back * np.exp(-1j * SUN2 * theta)
    )
    doc = discover(make_run(np.exp(1j * theta) * w_carrier, w_c, "fixed", seed=4)).to_dict()
    found = whirls(doc)
    assert_phasor(found[("sun_2p", 1)], e_s)
    assert_phasor(found[("sun_2p", -1)], back)
    a = doc["analytic"]
    assert a["whirl"]["sun_2p"] == "forward" and a["whirl"]["main_shaft_2p"] == "forward"
    # Eqs. 4-5 fitted as they stand: their E's are the forward circles, within 4 SE
    assert a["parameters"]["E_S"] == pytest.approx(abs(e_s), abs=TOL)
    assert a["parameters"]["E_M"] == pytest.approx(abs(e_m), abs=TOL)
    assert a["parameters"]["theta_S"] == pytest.approx(np.angle(e_s), abs=TOL / abs(e_s))
    assert a["sympy_check"]["equal"], a["sympy_check"]
    assert a["eqs_1_2"] is None
    assert any("Eqs. 1-2 not fitted" in n and "offset" in n for n in doc["notes"])


# -- item 6: modulation sidebands -----------------------------------------------


@pytest.fixture(scope="module")
def modulated():
    """Sun 2p of 10 µm modulated 60 % by the 1p: A (1 + m cos(θ_C + ψ)) e^{i(qθ_C + φ)}."""
    w_c = 22.1 * RPM
    theta = w_c * np.arange(N) / FS
    amp, m, psi = 10e-6 * np.exp(0.25j), 0.6, 0.7
    w = 20e-6 * np.exp(1j * theta) + amp * (1 + m * np.cos(theta + psi)) * np.exp(
        1j * SUN2 * theta
    )
    return discover(make_run(w, w_c, seed=5)).to_dict(), amp, m, psi


def test_modulated_sun_2p_is_a_parent_and_two_sidebands(modulated):
    doc, amp, m, psi = modulated
    rows = doc["terms"]
    assert all(r["component"] != "unexplained" for r in rows)
    assert not any("planet_8x" in str(r.get("nearest", "")) for r in rows)
    sidebands = sorted(
        (r for r in rows if r["component"] == "sun_2p_sideband"), key=lambda r: r["sideband_order"]
    )
    assert [r["sideband_order"] for r in sidebands] == [-1, 1]
    assert all(r["parent"] == "sun_2p" for r in sidebands)
    assert [r["display_name"] for r in sidebands] == [
        "sun_2p_sideband_minus_1p",
        "sun_2p_sideband_plus_1p",
    ]
    for r, sign in zip(sidebands, (-1, 1), strict=True):
        want = amp * m / 2 * np.exp(1j * sign * psi)
        assert_phasor(r["amplitude_m"] * np.exp(1j * r["phase_rad"]), want)
        assert r["order"] == pytest.approx(SUN2 + sign)
    parent = next(r for r in rows if r["component"] == "sun_2p")
    mod = parent["modulation"][0]
    se = SE * math.sqrt(2 + m * m) / abs(amp)
    assert mod["sideband_order"] == 1
    assert mod["index"] == pytest.approx(m, abs=4 * se)
    assert mod["index_se"] == pytest.approx(se, rel=0.2)
    assert mod["phase_rad"] == pytest.approx(psi, abs=4 * se / m)


def test_modulation_index_of_a_backward_parent():
    kin = Kinematics(GRC, 22.1 * RPM, FS, 100)
    lib = {(t.component, t.sideband_order): t for t in KinematicLibrary().terms(kin)}
    parent = lib[("planet_runout", 0)]
    upper = lib[("planet_runout_sideband", 1)]
    b, mu = 5e-6 * np.exp(0.3j), 0.4 * np.exp(-1.0j)
    # B (1 + m cos(θ + ψ)) e^{-iqθ}: B μ̄/2 at e^{-i(q+1)θ}
    out = modulation([parent, upper], [(0j, b), (0j, b * np.conj(mu) / 2)], [1e-8, 1e-8])
    got = out["planet_runout"][0]
    # one of the two sidebands only: half the index, the right phase
    assert got["index"] == pytest.approx(abs(mu) / 2)
    assert got["phase_rad"] == pytest.approx(np.angle(mu))


def test_mesh_sidebands_share_the_scheme_and_the_gap_names():
    kin = Kinematics(GRC, 22.1 * RPM, FS, 100)
    sidebands = [t for t in KinematicLibrary().terms(kin) if t.component == "mesh_sideband"]
    assert {t.sideband_order for t in sidebands} == {-2, -1, 1, 2}
    assert all(t.parent == "mesh" for t in sidebands)
    assert [display_name(t) for t in sidebands] == [line_key(t) for t in sidebands]
    assert "mesh_sideband_plus_1p" in {display_name(t) for t in sidebands}


def test_an_unexplained_line_at_a_line_plus_1p_is_its_sideband():
    kin = Kinematics(GRC, 22.1 * RPM, FS, 100)
    sun2 = make_term(kin, "sun", 2)
    near = fixed_frequency_term(sun2.frequency_hz(kin) + kin.carrier_hz + 1e-4)
    far = fixed_frequency_term(sun2.frequency_hz(kin) + 0.5 * kin.carrier_hz)
    got = as_sideband(near, [sun2, near], kin, resolution_hz=0.01)
    assert got is not None and got.component == "sun_2p_sideband" and got.sideband_order == 1
    assert as_sideband(far, [sun2, far], kin, resolution_hz=0.01) is None


def test_nearest_source_looks_where_lines_are_seen():
    from orbitsr.discovery import nearest_source

    fixed = Kinematics(GRC, 22.1 * RPM, FS, 100, "fixed")
    near = nearest_source(fixed, (SUN2 + 1) * fixed.carrier_hz + 0.01)
    assert near["component"] == "sun_2p"
    assert near["difference_hz"] == pytest.approx(0.01)
    fast = Kinematics(GRC, 33.0 * RPM, FS, 100)
    assert nearest_source(fast, 45.6)["component"] == "mesh"
