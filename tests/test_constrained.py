"""Eqs. 1–5 fitted as they stand: constants within their standard errors, standard
errors that hold under coloured noise, and a sympy identity that can fail."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from orbitsr import Gearbox, Kinematics, Run, discover
from orbitsr.discovery import orbit_data
from orbitsr.verify.constrained import fit_paper, hac_var, identity

GRC = Gearbox(ring_teeth=99, planet_teeth=39, sun_teeth=21, n_planets=3, pressure_angle_deg=20.0)
RPM = 2 * math.pi / 60
ALPHA = math.radians(20.0)
SUN2 = 2 * GRC.ratio
PLANET = GRC.ring_teeth / GRC.planet_teeth


def _ar1(rng: np.random.Generator, n: int, sigma: float, rho: float = 0.8) -> np.ndarray:
    e = rng.standard_normal(n) * sigma * math.sqrt(1 - rho**2)
    out = np.empty(n)
    out[0] = rng.standard_normal() * sigma
    for i in range(1, n):
        out[i] = rho * out[i - 1] + e[i]
    return out


def eq45_run(seed: int, seconds: float = 300.0, fs: float = 100.0, sigma: float = 2e-6) -> Run:
    """Eqs. 4–5 written out (z = E cos(ωt + θ), y = E sin(ωt + θ)), a 4p the paper
    neglects, and AR(1) probe noise: data only this test's formulas made."""
    rng = np.random.default_rng(seed)
    n = round(seconds * fs)
    t = np.arange(n) / fs
    wc = 22.1 * RPM
    a1, a2, a_s, a4 = wc * t, 2 * wc * t, SUN2 * wc * t, 4 * wc * t
    z = (
        55e-6 * math.cos(ALPHA) * np.cos(a1 - 0.3)
        + 18e-6 * np.cos(a2 - 1.5)
        + 5.5e-6 * np.cos(a_s + 1.7)
        + 1.5e-6 * np.cos(a4 - 0.4)
    )
    y = (
        55e-6 * math.cos(ALPHA) * np.sin(a1 - 0.3)
        + 18e-6 * np.sin(a2 - 1.5)
        + 5.5e-6 * np.sin(a_s + 1.7)
        + 1.5e-6 * np.sin(a4 - 0.4)
    )
    return Run(
        gearbox=GRC,
        sample_rate_hz=fs,
        data={
            "/sun/z": z + _ar1(rng, n, sigma),
            "/sun/y": y + _ar1(rng, n, sigma),
            "/speed/main_shaft": np.full(n, wc),
        },
        name=f"eq45-{seed}",
    )


TRUE_45 = {
    "E_C": 55e-6,
    "theta_C": -0.3,
    "E_M": 18e-6,
    "theta_M": -1.5,
    "E_S": 5.5e-6,
    "theta_S": 1.7,
}


def test_eqs_4_5_constants_within_their_hac_errors_and_the_errors_hold() -> None:
    fits = []
    for seed in range(12):
        run = eq45_run(seed, seconds=120.0)
        kin = Kinematics.from_run(run)
        fits.append(fit_paper(orbit_data(run, kin), kin, "4-5"))
    for name, true in TRUE_45.items():
        values = np.array([f.parameters[name] for f in fits])
        ses = np.array([f.standard_errors[name] for f in fits])
        # every fit within 4 SE; the SEs match the scatter over seeds (AR(1), ρ = 0.8, where
        # σ/√N would be 3× too small) to within the ±35 % a 12-seed scatter allows
        assert np.all(np.abs(values - true) <= 4 * ses), (name, values, ses)
        scatter = np.std(values, ddof=1)
        assert 0.65 < np.median(ses) / scatter < 1.6, (name, np.median(ses), scatter)


def test_eqs_1_2_conventions() -> None:
    """z = ε_C cos α sin(ω_C t + β_C + α) + ε_P cos α sin((ω_P + ω_C) t − β_P − α) (φ_1 = 0)."""
    rng = np.random.default_rng(3)
    fs, n = 100.0, 30000
    t = np.arange(n) / fs
    wc = 22.1 * RPM
    ec, bc, ep, bp = 50e-6, 0.7, 8e-6, -1.1
    ac, ap = wc * t, PLANET * wc * t
    z = ec * math.cos(ALPHA) * np.sin(ac + bc + ALPHA) + ep * math.cos(ALPHA) * np.sin(
        ap - bp - ALPHA
    )
    y = ec * math.cos(ALPHA) * np.cos(ac + bc + ALPHA) + ep * math.cos(ALPHA) * np.cos(
        ap - bp - ALPHA
    )
    run = Run(
        GRC,
        fs,
        {
            "/sun/z": z + rng.normal(0, 1e-6, n),
            "/sun/y": y + rng.normal(0, 1e-6, n),
            "/speed/main_shaft": np.full(n, wc),
        },
        name="eq12",
    )
    kin = Kinematics.from_run(run)
    f = fit_paper(orbit_data(run, kin), kin, "1-2")
    p, se = f.parameters, f.standard_errors
    assert f.whirl == {"carrier_1p": "backward", "planet_runout": "backward"}
    for name, true in (("epsilon_C", ec), ("beta_C", bc), ("epsilon_P", ep), ("beta_P", bp)):
        assert abs(p[name] - true) <= 4 * se[name], (name, p[name], true, se[name])


def test_identity_holds_for_the_discovered_model_and_fails_when_a_paper_term_is_off() -> None:
    run = eq45_run(0)
    result = discover(run)
    a = result.analytic
    assert a.sympy_equal and a.identity is not None and a.identity.worst_z < 3
    # constrained constants: the truth within 4 SE
    for name, true in TRUE_45.items():
        assert abs(a.parameters[name] - true) <= 4 * a.standard_errors[name], name
    # the 4p the paper neglects is detected as mattering
    assert a.neglected["p_value"] < 1e-6

    kin = Kinematics.from_run(run)
    data = orbit_data(run, kin)
    model = result.selected
    var = hac_var(data, model)
    k = [t.component for t in model.terms].index("main_shaft_2p")
    moved = model.coef.copy()
    moved[1 + 2 * k] *= 1 + 10 * math.sqrt(var[1 + 2 * k]) / abs(moved[1 + 2 * k])
    off = identity(dataclasses.replace(model, coef=moved), kin, a.constrained, var)
    # 10 SE of the discovered coefficient, judged against the SE of the difference (√2 larger)
    assert not off.equal and off.worst == "main_shaft_2p:forward" and off.worst_z > 6


def test_discover_json_states_where_the_constants_come_from() -> None:
    doc = discover(eq45_run(1, seconds=120.0)).to_dict()["analytic"]
    assert doc["eqs_4_5"]["equations"] == "4-5" and doc["eqs_1_2"]["equations"] == "1-2"
    assert doc["parameters"]["E_M"] == pytest.approx(doc["eqs_4_5"]["parameters"]["E_M"])
    assert doc["sympy_check"]["equal"] is True and doc["sympy_check"]["tolerance_z"] == 3.0
    assert set(doc["neglected_terms"]) == {"statistic", "dof", "p_value"}
