"""Gap diagnosis on pairs whose missing effect the test withheld."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from orbitsr import Kinematics
from orbitsr.cli import main
from orbitsr.diagnose import GapError, gap
from orbitsr.io import write_run
from orbitsr.sim import load_case, simulate

SECONDS = 150.0
HELD_RPM = 14.7


def model_error(run, seed=0):
    """A few % gain and phase error and spurious 4p/6p, as real models have."""
    rng = np.random.default_rng(seed)
    kin = Kinematics.from_run(run)
    g = (1 + rng.uniform(-0.03, 0.03)) * np.exp(1j * rng.uniform(-0.03, 0.03))
    w = g * (run.sun_z + 1j * run.sun_y)
    for order in (4, 6):
        w = w + 0.3e-6 * np.exp(1j * (order * kin.carrier_angle + rng.uniform(0, 6)))
    return run.with_data(data={"/sun/y": w.imag, "/sun/z": w.real})


def pair(sim_case_name: str, rpm: float = 22.1, seed: int = 0, seconds: float = SECONDS):
    meas, model = load_case("grc-rated"), load_case(sim_case_name)
    meas.operating.rpm = model.operating.rpm = rpm
    m = simulate(meas, seconds=seconds, seed=seed + 1).run
    s = model_error(simulate(model, seconds=seconds, seed=seed).run, seed)
    return m, s


@pytest.mark.parametrize(
    "effect",
    ["planet_runout", "structural_flexibility", "planet_position_error", "carrier_runout"],
)
def test_the_withheld_effect_ranks_first_and_the_gap_shrinks(effect):
    m, s = pair(f"withheld-{effect}")
    hm, hs = pair(f"withheld-{effect}", rpm=HELD_RPM, seconds=SECONDS * 22.1 / HELD_RPM)
    doc = gap(m, s, heldout=(hm, hs)).to_dict()
    assert doc["causes"][0]["effect"] == effect
    assert effect in doc["recommended"]
    assert doc["gap"]["heldout_shrink"] >= 0.8
    top = doc["causes"][0]
    assert top["heldout_shrink"] > 0.5 and 0 <= top["train_shrink"] <= 1


def test_where_points_at_the_missing_line():
    m, s = pair("withheld-planet_runout")
    doc = gap(m, s).to_dict()
    assert doc["where"][0]["component"] == "planet_runout"
    assert (
        doc["where"][0]["simulated_amplitude_m"] < 1e-8 < doc["where"][0]["measured_amplitude_m"]
    )
    assert sum(w["gap_share"] for w in doc["where"]) == pytest.approx(1.0)
    assert doc["gap"]["noise_floor_m"] == pytest.approx(2e-6, rel=0.05)


def test_without_heldout_the_runs_are_split_and_it_says_so():
    m, s = pair("withheld-sun_spline_coupling", seconds=200.0)
    doc = gap(m, s).to_dict()
    assert "split in time" in doc["heldout"]
    assert any("split in time" in n for n in doc["notes"])
    assert doc["causes"][0]["effect"] == "sun_spline_coupling"


def test_open_search_finds_a_line_outside_the_library():
    m, s = pair("grc-rated")
    s = s.with_data(data={"/sun/z": m.sun_z - 0.0, "/sun/y": m.sun_y})  # same orbit...
    t = m.time
    odd = 1.5e-6 * np.exp(2j * np.pi * 3.1 * t)  # ...but the measurement has an extra line
    m = m.with_data(data={"/sun/z": m.sun_z + odd.real, "/sun/y": m.sun_y + odd.imag})
    doc = gap(m, s).to_dict()
    outside = [r for r in doc["open_search"] if not r["in_library"]]
    assert outside and outside[0]["frequency_hz"] == pytest.approx(3.1, abs=1e-3)


def test_json_contract(tmp_path):
    m, s = pair("withheld-mesh_variation")
    result = gap(m, s)
    doc = json.loads(result.to_json(tmp_path / "g.json"))
    assert doc["schema"] == "orbitsr.gap/1"
    for w in doc["where"]:
        assert set(w) >= {
            "channel",
            "component",
            "frequency_hz",
            "measured_amplitude_m",
            "simulated_amplitude_m",
            "phase_error_rad",
            "gap_share",
        }
    for c in doc["causes"]:
        assert set(c) >= {"effect", "components", "parameters", "train_shrink", "heldout_shrink"}
        assert 0.0 <= c["heldout_shrink"] <= 1.0
    assert set(doc["gap"]) >= {
        "train_before_m",
        "train_after_m",
        "heldout_before_m",
        "heldout_after_m",
        "noise_floor_m",
    }
    assert isinstance(doc["recommended"], list)


def test_other_gearbox_rate_or_speed_is_refused():
    m, _ = pair("withheld-planet_runout", seconds=60.0)
    fast = load_case("withheld-planet_runout")
    fast.operating.rpm = 22.1 * 1.02
    with pytest.raises(GapError, match="same operating point"):
        gap(m, simulate(fast, seconds=60.0).run)
    other = load_case("withheld-planet_runout")
    other.sensors.sample_rate_hz = 200.0
    with pytest.raises(GapError, match="200 Hz"):
        gap(m, simulate(other, seconds=60.0).run)
    box = load_case("withheld-planet_runout")
    box.gearbox.pressure_angle_deg = 25.0
    with pytest.raises(GapError, match=r"pressure_angle_deg is 25\.0 there and 20\.0"):
        gap(m, simulate(box, seconds=60.0).run)


def test_runs_of_different_length_use_the_overlap():
    m, _ = pair("withheld-planet_runout", seconds=120.0)
    s = model_error(simulate(load_case("withheld-planet_runout"), seconds=100.0).run)
    doc = gap(m, s).to_dict()
    assert any("differ in length" in n for n in doc["notes"])


def test_gap_cli(tmp_path):
    m, s = pair("withheld-planet_runout", seconds=100.0)
    a, b = write_run(m, tmp_path / "m.h5"), write_run(s, tmp_path / "s.h5")
    out = tmp_path / "g.json"
    result = CliRunner().invoke(main, ["gap", str(a), str(b), "--json", str(out)])
    assert result.exit_code == 0, result.output
    assert "planet_runout" in result.output and "recommended" in result.output
    assert json.loads(out.read_text())["causes"][0]["effect"] == "planet_runout"


def test_gap_report_section(tmp_path):
    from orbitsr.report import write_report

    m, s = pair("withheld-planet_runout", seconds=100.0)
    html = write_report(tmp_path, m, gap=gap(m, s)).read_text()
    assert '<section id="gap">' in html and "planet_runout" in html
