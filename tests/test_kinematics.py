"""Kinematics against hand-computed GRC values and closed-form angles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orbitsr import Gearbox, GearboxError, Kinematics, KinematicsError
from tests.conftest import GRC, RPM, known_run

W_RATED = 22.1 * RPM


@pytest.fixture
def grc_kin() -> Kinematics:
    return Kinematics(GRC, W_RATED, 100.0, 6000)


def test_grc_frequencies_match_hand_computed_values(grc_kin):
    # shared/grc-facts.md: ring 99, planet 39, sun 21 at 22.1 rpm
    s = grc_kin.summary()
    assert s["carrier_hz"] == pytest.approx(0.3683, abs=5e-5)
    assert s["carrier_2p_hz"] == pytest.approx(0.7367, abs=5e-5)
    assert s["sun_hz"] == pytest.approx(2.105, abs=5e-4)
    assert s["sun_rel_carrier_hz"] == pytest.approx(1.736, abs=5e-4)
    assert s["planet_rel_carrier_hz"] == pytest.approx(0.935, abs=5e-4)
    # 99 * 22.1 / 60 = 36.465 exactly, quoted as 36.47
    assert s["mesh_hz"] == pytest.approx(99 * 22.1 / 60, abs=1e-9)
    assert s["mesh_hz"] == pytest.approx(36.47, abs=0.006)
    # 22.1/60 * (1 - 99/39) = -0.5666 Hz: the planet turns against the carrier
    assert s["planet_hz"] == pytest.approx(0.5666, abs=5e-4)
    assert grc_kin.angular_velocity("planet") < 0
    # The paper's (omega_P + omega_C), omega_P the absolute planet speed turning
    # against the carrier, is the spin relative to the carrier: 0.567 + 0.368.
    assert s["planet_hz"] + s["carrier_hz"] == pytest.approx(s["planet_rel_carrier_hz"])


def test_mesh_frequency_is_the_same_from_every_member():
    # Tooth passing seen by ring, sun and planet must agree: R*fc = S*(fs-fc) = P*|fp|
    k = Kinematics(GRC, W_RATED, 100.0, 100)
    fc = k.frequency_hz("carrier")
    assert k.frequency_hz("mesh") == pytest.approx(GRC.ring_teeth * fc)
    assert k.frequency_hz("mesh") == pytest.approx(
        GRC.sun_teeth * k.frequency_hz("sun_rel_carrier")
    )
    assert k.frequency_hz("mesh") == pytest.approx(
        GRC.planet_teeth * k.frequency_hz("planet_rel_carrier")
    )


def test_other_gearbox_ratios():
    gb = Gearbox(ring_teeth=72, planet_teeth=24, sun_teeth=24, n_planets=4, pressure_angle_deg=25)
    k = Kinematics(gb, 2 * math.pi, 50.0, 10)  # 1 Hz carrier
    assert k.frequency_hz("sun") == pytest.approx(4.0)
    assert k.frequency_hz("sun_rel_carrier") == pytest.approx(3.0)
    assert k.frequency_hz("planet_rel_carrier") == pytest.approx(3.0)
    assert k.frequency_hz("planet") == pytest.approx(2.0)
    assert k.frequency_hz("mesh") == pytest.approx(72.0)
    assert gb.planet_angles_deg == (0.0, 90.0, 180.0, 270.0)
    assert gb.planet_names == ("A", "B", "C", "D")


def test_constant_speed_angle_is_omega_t(grc_kin):
    t = np.arange(6000) / 100.0
    np.testing.assert_allclose(grc_kin.carrier_angle, W_RATED * t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        grc_kin.angle("sun", 2), 2 * GRC.ratio * W_RATED * t, rtol=0, atol=1e-9
    )


def test_angle_is_integral_of_a_ramping_speed():
    # w = w0 + a t: theta = w0 t + a t^2 / 2; trapezoids are exact for a ramp
    fs, n = 100.0, 3000
    t = np.arange(n) / fs
    w = W_RATED * (1.0 + 0.02 * t / t[-1])
    k = Kinematics(GRC, w, fs, n)
    a = W_RATED * 0.02 / t[-1]
    np.testing.assert_allclose(k.carrier_angle, W_RATED * t + a * t**2 / 2, rtol=0, atol=1e-10)
    assert k.carrier_angle[0] == 0.0


def test_angle_of_a_sinusoidally_varying_speed():
    # w = w0 (1 + 0.02 sin(W t)) -> theta = w0 t + 0.02 w0 (1 - cos W t) / W
    fs, n = 100.0, 6000
    t = np.arange(n) / fs
    big_w = 2 * math.pi / 20.0
    w = W_RATED * (1 + 0.02 * np.sin(big_w * t))
    k = Kinematics(GRC, w, fs, n)
    exact = W_RATED * t + 0.02 * W_RATED * (1 - np.cos(big_w * t)) / big_w
    # trapezoid error ~ dt^2/12 * |w''| * T = tiny; well below a milliradian
    np.testing.assert_allclose(k.carrier_angle, exact, rtol=0, atol=1e-6)
    assert k.carrier_hz == pytest.approx(exact[-1] / t[-1] / (2 * math.pi))


def test_speed_dropouts_are_bridged():
    fs, n = 100.0, 1000
    w = np.full(n, W_RATED)
    w[100:120] = np.nan
    k = Kinematics(GRC, w, fs, n)
    np.testing.assert_allclose(k.carrier_angle, W_RATED * np.arange(n) / fs, atol=1e-12)


def test_all_nan_speed_is_an_error():
    with pytest.raises(KinematicsError, match="NaN at every sample"):
        Kinematics(GRC, np.full(10, np.nan), 100.0, 10)


def test_unknown_source_suggests_the_nearest():
    k = Kinematics(GRC, W_RATED, 100.0, 10)
    with pytest.raises(KinematicsError, match="Did you mean 'carrier'"):
        k.angle("carier")


def test_from_run_uses_the_measured_speed():
    run = known_run(seconds=10.0)
    k = Kinematics.from_run(run)
    assert k.carrier_rpm == pytest.approx(22.1)
    assert k.n_samples == run.n_samples


def test_table_lists_every_source(grc_kin):
    table = grc_kin.table()
    assert set(table.index) == set(grc_kin.sources)
    assert table.loc["mesh", "frequency_hz"] == pytest.approx(36.465, abs=1e-9)
    assert table.loc["sun", "symbol"] == "theta_S"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"ring_teeth": 98}, "cannot mesh"),
        ({"sun_teeth": 0}, "positive integer"),
        ({"n_planets": 2.5}, "positive integer"),
        ({"pressure_angle_deg": 0}, "between 0 and 90"),
        ({"planet_angles_deg": (0.0, 1.0)}, "one per planet"),
        ({"planet_names": ("A", "B", "B")}, "unique"),
    ],
)
def test_impossible_gearboxes_are_refused(kwargs, match):
    args = {
        "ring_teeth": 99,
        "planet_teeth": 39,
        "sun_teeth": 21,
        "n_planets": 3,
        "pressure_angle_deg": 20.0,
    } | kwargs
    with pytest.raises(GearboxError, match=match):
        Gearbox(**args)
