"""Spectra, peak labels, whirl direction, zero-phase filters, order tracking."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from orbitsr import Kinematics, open_run
from orbitsr.exceptions import OrbitsrError
from orbitsr.signal import (
    amplitude_spectrum,
    band_filter,
    needs_order_tracking,
    order_track,
    spectra,
)
from orbitsr.sim import load_case, simulate
from tests.test_discover import SUN2, orbit_run

DATASETS = Path(__file__).resolve().parents[1] / "datasets"


def test_amplitude_spectrum_reads_a_sinusoids_amplitude():
    fs, n = 100.0, 6000
    t = np.arange(n) / fs
    f, a = amplitude_spectrum(3e-6 * np.cos(2 * np.pi * 4.2 * t + 0.3), fs)
    k = np.argmax(a)
    assert f[k] == pytest.approx(4.2, abs=0.01)
    assert a[k] == pytest.approx(3e-6, rel=0.01)


def test_whirl_spectrum_separates_forward_and_backward():
    run = orbit_run([(1.0, None, 0, 40e-6), (2.0, None, 15e-6, 0)], seconds=120.0, sigma=0.0)
    s = spectra(run)
    whirl = s.peaks[s.peaks.channel == "whirl"].set_index("component")
    assert whirl.loc["carrier_1p", "whirl"] == "backward"
    assert whirl.loc["carrier_1p", "frequency"] < 0
    assert whirl.loc["main_shaft_2p", "whirl"] == "forward"
    assert whirl.loc["carrier_1p", "amplitude_m"] == pytest.approx(40e-6, rel=0.01)


def test_example_peaks_are_the_papers_five_sources_and_nothing_else():
    s = spectra(open_run(DATASETS / "grc-rated.h5"))
    labels = set(s.peaks["component"])
    assert {"carrier_1p", "main_shaft_2p", "planet_runout", "sun_2p", "mesh"} <= labels
    assert "unexplained" not in labels
    low = s.peaks[(s.peaks.frequency_hz < 7)]
    high = s.peaks[(s.peaks.frequency_hz > 25) & (s.peaks.frequency_hz < 40)]
    assert len(low) and set(high["component"]) == {"mesh"}  # both of Fig. 5's bands


def test_an_odd_line_is_labelled_unexplained():
    run = orbit_run([(1.0, None, 40e-6, 0), (None, 3.1, 3e-6, 0)], seconds=120.0)
    s = spectra(run)
    odd = s.peaks[(s.peaks.channel == "whirl") & (abs(s.peaks.frequency_hz - 3.1) < 0.02)]
    assert list(odd["component"]) == ["unexplained"]


def test_band_filter_is_zero_phase():
    run = orbit_run([(1.0, None, 40e-6, 0), (SUN2, None, 5e-6, 0)], seconds=120.0, sigma=0.0)
    kin = Kinematics.from_run(run)
    f_sun = kin.frequency_hz("sun", 2)
    out = band_filter(run.sun_z, run.sample_rate_hz, f_sun, 0.3)
    truth = 5e-6 * np.cos(SUN2 * kin.carrier_angle)
    mid = slice(2000, -2000)  # away from the filter's edge transients
    np.testing.assert_allclose(out[mid], truth[mid], atol=0.1e-6)


def test_band_filter_refuses_a_band_past_nyquist():
    with pytest.raises(OrbitsrError, match="Nyquist"):
        band_filter(np.zeros(100), 100.0, 49.0, 2.0)


def test_order_tracking_sharpens_a_line_under_varying_speed():
    case = load_case("grc-rated")
    case.operating.speed_variation = 0.02
    run = simulate(case, seconds=300.0, probe_noise_um=0.0).run
    kin = Kinematics.from_run(run)
    assert needs_order_tracking(kin, run.duration_s)
    per_rev, (z,) = order_track(kin, [run.sun_z])
    orders, amp_o = amplitude_spectrum(z, per_rev)
    hz, amp_h = amplitude_spectrum(run.sun_z, run.sample_rate_hz)
    mesh_order = amp_o[np.abs(orders - 99.0) < 0.05].max()
    mesh_hz = amp_h[np.abs(hz - 36.465) < 1.0].max()
    assert mesh_order > 3 * mesh_hz  # smeared over ~1.5 Hz in Hz, one line in orders
    s = spectra(run)
    assert s.order_tracked and "mesh" in set(s.peaks["component"])


def test_constant_speed_needs_no_order_tracking():
    run = orbit_run([(1.0, None, 40e-6, 0)], seconds=60.0)
    assert not needs_order_tracking(Kinematics.from_run(run), run.duration_s)
    assert math.isclose(Kinematics.from_run(run).carrier_rpm, 22.1)
