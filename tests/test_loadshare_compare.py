"""Load share against the simulator's truth; Table 2 changes against its truth."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from orbitsr.cli import main
from orbitsr.comparison import CompareError, compare
from orbitsr.io import write_run
from orbitsr.loadshare import LoadShareError, load_share, row_names
from orbitsr.run import Gearbox
from orbitsr.sim import load_case, simulate
from orbitsr.sim.model import Case, Sensors
from orbitsr.sim.sources import Gravity
from orbitsr.sim.stage import StageGeometry
from tests.test_discover import orbit_run


@pytest.fixture(scope="module")
def rated():
    return simulate(load_case("grc-rated"), seconds=300.0, seed=5)


def test_planet_kgamma_matches_the_truth_within_0_01(rated):
    doc = load_share(rated.run).to_dict()
    for planet, want in rated.truth["kgamma_planet_mean"].items():
        assert doc["kgamma_planet"][planet]["mean"] == pytest.approx(want, abs=0.01)
        for row in ("upwind", "downwind"):
            assert doc["kgamma"][planet][row]["mean"] == pytest.approx(want, abs=0.01)
    assert doc["worst_planet"] == "C"
    assert doc["upwind_over_downwind"] == pytest.approx(1.13 / 0.87, abs=0.01)


def test_rows_cycle_out_of_phase(rated):
    doc = load_share(rated.run).to_dict()
    up = doc["kgamma"]["A"]["upwind"]["cyclic_1p"]
    down = doc["kgamma"]["A"]["downwind"]["cyclic_1p"]
    gap = abs(math.remainder(up["phase_rad"] - down["phase_rad"], 2 * math.pi))
    assert gap > 2.0  # near pi: the rows trade load as the carrier turns


def test_gravity_1p_cycle_matches_the_closed_form():
    case = Case(
        name="g",
        seconds=60.0,
        sensors=Sensors(loads=False),
        sources={"gravity": Gravity(sun_mass_kg=120.0, planet_mass_kg=170.0)},
    )
    sim = simulate(case)
    doc = load_share(sim.run).to_dict()
    gb = Gearbox(99, 39, 21, 3, 20.0)
    geo = StageGeometry.of(gb, 10e-3, 7.5)
    b_mean = 2 * math.cos(geo.alpha) * 325e3 / gb.ratio / geo.sun_base_radius / 3
    kappa = 2 * 1e6 / (3 * 4.92e8)
    n, t = geo.line_of_action, geo.tangent
    # bearing load change for the weight pointing -Z (theta=0) and +Y (theta=pi/2)
    d0 = 2 * math.cos(geo.alpha) * (-(2 / 3) * np.real(np.conj(n) * (-120 * 9.81)) / (1 + kappa))
    d0 -= 170 * 9.81 * np.real(np.conj(t) * -1)
    d90 = 2 * math.cos(geo.alpha) * (
        -(2 / 3) * np.real(np.conj(n) * (-120 * 9.81 * -1j)) / (1 + kappa)
    ) - 170 * 9.81 * np.real(np.conj(t) * 1j)
    expected = np.hypot(d0, d90) / b_mean
    for i, planet in enumerate(doc["planets"]):
        got = doc["kgamma_planet"][planet]["cyclic_1p"]["amplitude"]
        assert got == pytest.approx(expected[i], rel=1e-3)


def test_row_names():
    assert row_names(2) == ["upwind", "downwind"]
    assert row_names(3) == ["row1", "row2", "row3"]


def test_a_run_without_gauges_is_refused():
    with pytest.raises(LoadShareError, match="planet-bearing gauges"):
        load_share(orbit_run([(1.0, None, 40e-6, 0)], seconds=10.0))


def test_loadshare_cli_json_contract(rated, tmp_path):
    path = write_run(rated.run, tmp_path / "r.h5")
    out = tmp_path / "ls.json"
    result = CliRunner().invoke(main, ["loadshare", str(path), "--json", str(out)])
    assert result.exit_code == 0, result.output
    doc = json.loads(out.read_text())
    assert doc["schema"] == "orbitsr.loadshare/1"
    assert doc["planets"] == ["A", "B", "C"]
    assert set(doc["kgamma"]["A"]) == {"upwind", "downwind"}
    assert set(doc["kgamma"]["A"]["upwind"]) >= {"mean", "max", "min", "cyclic_1p"}
    assert set(doc["kgamma_planet"]["A"]) >= {"mean", "max"}
    assert isinstance(doc["upwind_over_downwind"], float) and doc["worst_planet"] == "C"
    assert "worst planet: C" in result.output


def _truth_amplitudes(truth) -> dict[str, float]:
    acc: dict[str, list[complex]] = {}
    for c in truth["components"]:
        a = acc.setdefault(c["component"], [0j, 0j])
        a[0] += c["forward_amplitude_m"] * np.exp(1j * c["forward_phase_rad"])
        a[1] += c["backward_amplitude_m"] * np.exp(1j * c["backward_phase_rad"])
    return {k: math.hypot(abs(f), abs(b)) for k, (f, b) in acc.items()}


@pytest.fixture(scope="module")
def table2():
    names = ["grc-rated", "grc-m200kN", "grc-p200kN"]
    sims = [simulate(load_case(n), seconds=300.0, seed=k) for k, n in enumerate(names)]
    return sims, compare(sims[0].run, [s.run for s in sims[1:]])


def test_table2_changes_match_the_truth_within_2_points(table2):
    sims, result = table2
    base = _truth_amplitudes(sims[0].truth)
    for sim, row in zip(sims, result.to_dict()["runs"], strict=True):
        truth = _truth_amplitudes(sim.truth)
        for comp in ("carrier_1p", "main_shaft_2p", "planet_runout", "sun_2p"):
            want = 100 * (truth[comp] / base[comp] - 1)
            assert row["components"][comp]["pct_change"] == pytest.approx(want, abs=2.0), comp


def test_compare_labels_and_contract(table2, tmp_path):
    _, result = table2
    doc = json.loads(result.to_json(tmp_path / "c.json"))
    assert doc["schema"] == "orbitsr.compare/1"
    labels = [r["label"] for r in doc["runs"]]
    assert labels == [
        "rated power, no non-torque load",
        "rated power, -200 kN",
        "rated power, +200 kN",
    ]
    assert [r["non_torque_load_kN"] for r in doc["runs"]] == [0.0, -200.0, 200.0]
    assert doc["runs"][0]["components"]["main_shaft_2p"]["pct_change"] == 0.0
    csv_text = result.to_csv(tmp_path / "c.csv")
    assert csv_text.splitlines()[0].startswith("run,label,non_torque_load_kN,component")
    assert (tmp_path / "c.csv").read_text() == csv_text


def test_runs_at_different_speeds_compare_by_order():
    slow_case = load_case("grc-rated")
    slow_case.operating.rpm = 14.7  # the GRC's other rated speed
    fast = simulate(load_case("grc-rated"), seconds=300.0)
    slow = simulate(slow_case, seconds=400.0)
    result = compare(fast.run, [slow.run]).to_dict()
    # the coupling's 2p does not depend on speed in the simulator: same amplitude
    change = result["runs"][1]["components"]["main_shaft_2p"]["pct_change"]
    assert abs(change) < 2.0


def test_other_gearbox_or_rate_is_refused():
    run = orbit_run([(1.0, None, 40e-6, 0)], seconds=30.0)
    other_case = load_case("grc-rated")
    other_case.gearbox.sun_teeth, other_case.gearbox.ring_teeth = 23, 101
    other = simulate(other_case, seconds=30.0).run
    with pytest.raises(CompareError, match="ring_teeth is 101 there and 99 in the baseline"):
        compare(run, [other])
    fast_case = load_case("grc-rated")
    fast_case.sensors.sample_rate_hz = 200.0
    with pytest.raises(CompareError, match="200 Hz"):
        compare(run, [simulate(fast_case, seconds=30.0).run])


def test_compare_cli(tmp_path):
    a = write_run(simulate(load_case("grc-rated"), seconds=60.0).run, tmp_path / "a.h5")
    b = write_run(simulate(load_case("grc-p200kN"), seconds=60.0).run, tmp_path / "b.h5")
    out = tmp_path / "t.csv"
    result = CliRunner().invoke(main, ["compare", str(a), str(b), "--csv", str(out)])
    assert result.exit_code == 0, result.output
    assert "main_shaft_2p" in result.output and "(+3" in result.output  # ~ +385 %
    assert out.exists()
    bad = CliRunner().invoke(main, ["compare", str(a)])
    assert bad.exit_code == 2
