"""Simulation cases: data files, inheritance, errors, determinism, the synth CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from orbitsr import open_run
from orbitsr.cli import main
from orbitsr.io import read_truth
from orbitsr.sim import CaseError, list_cases, load_case, simulate, synth

REQUIRED = ["grc-rated", "grc-m200kN", "grc-p200kN", "grc-rigid-model", "grc-flexible-model"]


def test_the_issue_cases_exist():
    cases = list_cases()
    for name in REQUIRED:
        assert cases.get(name)
    withheld = [c for c in cases if c.startswith("withheld-")]
    enabled = [n for n, s in load_case("grc-rated").sources.items() if s.enabled]
    for source in enabled:
        assert f"withheld-{source}" in withheld


@pytest.mark.parametrize("name", sorted(list_cases()))
def test_every_case_simulates_with_every_channel(name):
    sim = simulate(load_case(name), seconds=5.0)
    run = sim.run
    for channel in (
        "/sun/y",
        "/sun/z",
        "/speed/main_shaft",
        "/loads/torque",
        "/loads/bending_y",
        "/loads/bending_z",
        "/planet_bearing/tangential",
    ):
        assert channel in run
    assert run["/planet_bearing/tangential"].shape == (500, 3, 2, 6)
    assert sim.truth["case"] == name


@pytest.mark.parametrize(
    "name", [c for c in list_cases() if c.startswith("withheld-") and "structural" not in c]
)
def test_withheld_case_lacks_exactly_its_effect(name):
    effect = name.removeprefix("withheld-")
    base = load_case("grc-rated")
    case = load_case(name)
    assert case.source == "simulated" and case.sensors.probe_noise_um == 0.0
    assert not case.sources[effect].enabled
    for other, src in case.sources.items():
        if other != effect:
            assert src == base.sources[other]


def test_withheld_structural_flexibility_is_the_rigid_structure():
    assert load_case("withheld-structural_flexibility").structure.fidelity == "rigid"


def test_table2_cases_differ_only_in_non_torque_load():
    base = load_case("grc-rated")
    for name, load in (("grc-m200kN", -200.0), ("grc-p200kN", 200.0)):
        case = load_case(name)
        assert case.operating.non_torque_load_kN == load
        assert case.sources == base.sources


def _amplitudes(name):
    out: dict[str, complex] = {}
    for c in simulate(load_case(name), seconds=5.0).truth["components"]:
        phasor = c["forward_amplitude_m"] * np.exp(1j * c["forward_phase_rad"])
        phasor += c["backward_amplitude_m"] * np.exp(1j * c["backward_phase_rad"])
        out[c["component"]] = out.get(c["component"], 0) + phasor
    return {k: abs(v) for k, v in out.items()}


def test_table2_trends_of_the_paper_are_reproduced():
    # Paper Table 2 (% change from assembled weight): -200 kN: 1p +30, 2p +144;
    # +200 kN: 1p -27, 2p +386. docs/simulator.md states the simulator's numbers.
    base = _amplitudes("grc-rated")
    minus, plus = _amplitudes("grc-m200kN"), _amplitudes("grc-p200kN")

    def pct(case, key):
        return 100 * (case[key] / base[key] - 1)

    assert pct(minus, "main_shaft_2p") == pytest.approx(144, abs=1.5)
    assert pct(plus, "main_shaft_2p") == pytest.approx(386, abs=1.5)
    assert pct(minus, "carrier_1p") == pytest.approx(30, abs=1.5)
    assert pct(plus, "carrier_1p") == pytest.approx(-27, abs=3.0)


def test_same_seed_same_run_other_seed_other_noise():
    a = simulate(load_case("grc-rated"), seconds=5.0, seed=4).run
    b = simulate(load_case("grc-rated"), seconds=5.0, seed=4).run
    c = simulate(load_case("grc-rated"), seconds=5.0, seed=5).run
    np.testing.assert_array_equal(a.sun_y, b.sun_y)
    assert not np.array_equal(a.sun_y, c.sun_y)
    noise = a.sun_y - c.sun_y
    assert np.std(noise) == pytest.approx(np.sqrt(2) * 2e-6, rel=0.1)  # 2 um per channel


def test_dropouts_on_request():
    case = load_case("grc-rated")
    case.sensors.dropout_fraction = 0.01
    run = simulate(case, seconds=100.0).run
    count = run.dropout_counts["/sun/y"]
    assert 50 <= count <= 100  # 1 % in bursts of 5 (bursts may overlap)


def test_unknown_case_and_typos_are_named(tmp_path):
    with pytest.raises(CaseError, match="Did you mean 'grc-rated'"):
        load_case("grc-ratd")
    bad = tmp_path / "mine.toml"
    bad.write_text(
        '[mine]\nextends = "grc-rated"\n[mine.sources.carrier_runout]\neccentricity = 3\n'
    )
    with pytest.raises(
        CaseError, match=r"\[sources.carrier_runout\].*Did you mean 'eccentricity_um'"
    ):
        load_case("mine", bad)
    bad.write_text('[mine]\nextends = "grc-rated"\n[mine.sources.carier_runout]\nangle_deg = 3\n')
    with pytest.raises(CaseError, match="Did you mean 'carrier_runout'"):
        load_case("mine", bad)
    bad.write_text('[a]\nextends = "b"\n[b]\nextends = "a"\n')
    with pytest.raises(CaseError, match="loops"):
        load_case("a", bad)


def test_user_case_extends_a_builtin(tmp_path):
    mine = tmp_path / "mine.toml"
    mine.write_text(
        '[quiet]\nextends = "grc-rated"\nsensors.probe_noise_um = 0.0\noperating.rpm = 14.7\n'
    )
    case = load_case("quiet", mine)
    assert case.operating.rpm == 14.7
    assert case.sources["carrier_runout"].eccentricity_um == 70.0


def test_synth_writes_run_truth_inside_and_beside(tmp_path):
    path = tmp_path / "rated.h5"
    result = synth("grc-rated", path, seconds=3.0)
    run = open_run(path)
    np.testing.assert_array_equal(run.sun_z, result.run.sun_z)
    assert run.source == "synthetic"
    inside = read_truth(path)
    beside = json.loads((tmp_path / "rated.truth.json").read_text())
    assert inside == beside == json.loads(json.dumps(result.truth, sort_keys=True))
    assert beside["sources"]["carrier_runout"]["eccentricity_um"] == 70.0


def test_synth_cli_list_write_and_refuse_to_overwrite(tmp_path):
    cli = CliRunner()
    listed = cli.invoke(main, ["synth", "--list"])
    assert listed.exit_code == 0
    assert "grc-flexible-model" in listed.output
    out = tmp_path / "m.h5"
    args = ["synth", "grc-flexible-model", "-o", str(out), "--seconds", "4", "--seed", "2"]
    first = cli.invoke(main, [*args, "--noise", "1um"])
    assert first.exit_code == 0, first.output
    assert "main_shaft_2p" in first.output
    assert open_run(out).n_samples == 400
    again = cli.invoke(main, args)
    assert again.exit_code == 2
    assert again.stderr.startswith("Error: ") and "--force" in again.stderr
    assert cli.invoke(main, [*args, "--force"]).exit_code == 0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["synth"], "CASE"),
        (["synth", "grc-rated", "-o", "x.h5", "--noise", "2"], "Did you mean 2um"),
        (["synth", "grc-rated", "-o", "x.h5", "--noise", "abc"], "not a length"),
        (["synth", "grc-rated", "-o", "x.h5", "--seconds", "0"], "seconds"),
        (["synth", "nope", "-o", "x.h5"], "unknown simulation case"),
    ],
)
def test_synth_cli_bad_input(tmp_path, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 2
    assert message in result.stderr
    assert not (tmp_path / "x.h5").exists()
