"""A line whose amplitude follows the torque within a run is one term with a slope,
not a comb of lines around it (issue 16 item 7). Signals written here with numpy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orbitsr import Gearbox, Run, discover
from orbitsr.library import KinematicLibrary

GRC = Gearbox(ring_teeth=99, planet_teeth=39, sun_teeth=21, n_planets=3, pressure_angle_deg=20.0)
WC = 22.1 * 2 * math.pi / 60
SIGMA = 2e-6


def ramp_run(torque_kNm: np.ndarray, seed: int = 0, fs: float = 100.0) -> Run:
    """carrier 1p fixed; main-shaft 2p (forward) of 18 µm at the mean torque,
    changing by 0.3 of its size per relative change of the torque."""
    rng = np.random.default_rng(seed)
    n = torque_kNm.size
    t = np.arange(n) / fs
    theta = WC * t
    rel = (torque_kNm - torque_kNm.mean()) / torque_kNm.mean()
    w = (
        45e-6 * np.exp(-1j * (theta - 0.3))
        + 18e-6 * (1 + 0.3 * rel) * np.exp(1j * (2 * theta - 1.5))
        + SIGMA * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    )
    return Run(
        GRC,
        fs,
        {
            "/sun/z": w.real,
            "/sun/y": w.imag,
            "/speed/main_shaft": np.full(n, WC),
            "/loads/torque": torque_kNm * 1e3 * (1 + 0.002 * rng.standard_normal(n)),
        },
        name="ramp",
    )


def test_an_amplitude_following_a_torque_ramp_is_one_term_with_a_slope() -> None:
    n = 60000  # 600 s
    torque = np.linspace(250.0, 400.0, n)
    doc = discover(ramp_run(torque)).to_dict()
    rows = {r["component"]: r for r in doc["terms"]}
    assert "unexplained" not in rows, sorted(rows)
    assert {"carrier_1p", "main_shaft_2p", "main_shaft_2p_x_torque"} <= set(rows)
    slope = rows["main_shaft_2p_x_torque"]
    assert slope["line"] == "main_shaft_2p" and slope["covariate"] == "torque"
    # the slope phasor: 0.3 × 18 µm per relative change, in phase with the line. Its SE is
    # σ/√N / std(x̃) ≈ 2e-6/245/0.125 = 0.07 µm (Cramér–Rao); 5 SE is 0.33 µm
    assert slope["amplitude_m"] == pytest.approx(0.3 * 18e-6, abs=0.35e-6)
    assert (
        abs(math.remainder(slope["phase_rad"] - rows["main_shaft_2p"]["phase_rad"], 2 * math.pi))
        < 0.1
    )
    assert rows["main_shaft_2p"]["amplitude_m"] == pytest.approx(18e-6, abs=0.1e-6)
    assert slope["covariate_mean"] == pytest.approx(325e3, rel=1e-3)
    assert slope["slope_per_unit_m"] == pytest.approx(0.3 * 18e-6 / 325e3, rel=0.07)
    assert "d_torque" in doc["equation"]["z"]
    # without the slope terms the same run is a comb of lines around the 2p
    plain = discover(ramp_run(torque), library=KinematicLibrary()).to_dict()
    assert [r["component"] for r in plain["terms"]].count("unexplained") >= 1


def test_a_steady_torque_adds_no_slope_terms() -> None:
    doc = discover(ramp_run(np.full(30000, 325.0))).to_dict()
    assert not any("covariate" in r for r in doc["terms"])
    assert {r["component"] for r in doc["terms"]} >= {"carrier_1p", "main_shaft_2p"}


@pytest.mark.parametrize(
    ("history", "law", "slope_m"),
    [
        # torque stepping 250/400 kN·m every 100 s, amplitude linear in it: 0.3 × 18 µm
        (
            lambda n: np.where((np.arange(n) // 10000) % 2 == 0, 250.0, 400.0),
            lambda rel: 1 + 0.3 * rel,
            0.3 * 18e-6,
        ),
        # a ramp with the amplitude quadratic in torque, 18 µm·(T/T̄)²: the slope term is
        # its tangent at the mean, 2 × 18 µm per relative change, and the curvature left
        # (0.1 µm at the ends) is below the noise
        (lambda n: np.linspace(250.0, 400.0, n), lambda rel: (1 + rel) ** 2, 2 * 18e-6),
    ],
    ids=["steps", "quadratic"],
)
def test_other_load_histories_and_laws_are_one_slope_term(history, law, slope_m) -> None:
    n = 60000
    torque = history(n)
    rel = (torque - torque.mean()) / torque.mean()
    rng = np.random.default_rng(1)
    t = np.arange(n) / 100.0
    theta = WC * t
    w = (
        45e-6 * np.exp(-1j * (theta - 0.3))
        + 18e-6 * law(rel) * np.exp(1j * (2 * theta - 1.5))
        + SIGMA * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    )
    run = Run(
        GRC,
        100.0,
        {
            "/sun/z": w.real,
            "/sun/y": w.imag,
            "/speed/main_shaft": np.full(n, WC),
            "/loads/torque": torque * 1e3,
        },
        name="history",
    )
    doc = discover(run).to_dict()
    rows = {r["component"]: r for r in doc["terms"]}
    assert "unexplained" not in rows, sorted(rows)
    # Cramér–Rao SE of the slope: σ/√N / std(x̃) ≤ 0.07 µm here; 5 SE
    assert rows["main_shaft_2p_x_torque"]["amplitude_m"] == pytest.approx(slope_m, abs=0.35e-6)
    assert doc["noise_m"] == pytest.approx(SIGMA, rel=0.03)  # nothing left but the noise
