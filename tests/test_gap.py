"""Gap diagnosis against known answers, on three generators.

- ``lines_run``: runs built here from line phasors (the answer is what the test typed);
- ``tests/independent/phasorgen.py``: written apart from orbitsr (its own kinematics,
  conventions and model errors);
- ``orbitsr.sim``: the quasi-static simulator with one effect withheld.

Tolerances: a recovered parameter within 5 of its standard errors or the stated
relative figure; the absolute held-out gap after the recommended causes within a few
noise floors plus the model error the case puts in.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from orbitsr import Kinematics, Run, open_run
from orbitsr.cli import main
from orbitsr.diagnose import GapError, gap
from orbitsr.diagnose.gap import _shrink
from orbitsr.io import write_run
from orbitsr.sim import load_case, simulate
from tests.conftest import GRC, RPM
from tests.independent import phasorgen as pg

R_P = 99 / 39
SUN_2P = 2 * (1 + 99 / 21)
BASE_LINES = {  # order: (forward, backward), m
    1.0: (0.5e-6, 60e-6 * np.exp(-1.2j)),
    2.0: (15e-6 * np.exp(0.7j), 0j),
    R_P: (5e-6 * np.exp(2.0j), 2e-6 * np.exp(-0.4j)),
    SUN_2P: (5e-6 * np.exp(-2.2j), 0j),
}


def lines_run(
    lines: dict[float, tuple[complex, complex]],
    *,
    rpm: float = 22.1,
    seconds: float = 120.0,
    sigma: float = 1e-6,
    seed: int = 0,
    load_kN: float | None = 0.0,
    name: str = "run",
    moments: dict[float, tuple[complex, complex]] | None = None,
) -> Run:
    """A run whose orbit is the given lines (order: forward, backward) plus white noise.

    ``moments``: main-shaft moment lines (N·m, rotating frame) written to /loads.
    """
    fs = 100.0
    n = round(seconds * fs)
    kin = Kinematics(GRC, rpm * RPM, fs, n)
    w = np.zeros(n, complex)
    for q, (f, b) in lines.items():
        e = np.exp(1j * q * kin.carrier_angle)
        w += f * e + b * np.conj(e)
    if sigma:
        rng = np.random.default_rng(seed)
        w += sigma * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    data = {"/sun/y": w.imag, "/sun/z": w.real, "/speed/main_shaft": rpm * RPM}
    if moments is not None:
        m = np.zeros(n, complex)
        for q, (f, b) in moments.items():
            e = np.exp(1j * q * kin.carrier_angle)
            m += f * e + b * np.conj(e)
        data |= {"/loads/bending_y": m.imag, "/loads/bending_z": m.real}
    return Run(gearbox=GRC, sample_rate_hz=fs, data=data, non_torque_load_kN=load_kN, name=name)


def with_lines(base: dict, **changes: tuple[complex, complex]) -> dict:
    out = dict(base)
    for key, value in changes.items():
        out[float(key.removeprefix("q").replace("_", "."))] = value
    return out


def cause(doc: dict, effect: str, kind: str | None = None) -> dict:
    return next(c for c in doc["causes"] if c["effect"] == effect and kind in (None, c["kind"]))


def recommended_kinds(doc: dict) -> set[str]:
    return {c["kind"] for c in doc["causes"] if c["recommended"]}


# -- the four kinds, each with a known answer --------------------------------


def test_angle_offset_is_found_and_sized():
    delta = math.radians(15.0)
    m, mh = lines_run(BASE_LINES), lines_run(BASE_LINES, rpm=14.7, seconds=180, seed=1)
    lagged = {
        q: (f * np.exp(-1j * q * delta), b * np.exp(1j * q * delta))
        for q, (f, b) in BASE_LINES.items()
    }
    s, sh = lines_run(lagged, sigma=0), lines_run(lagged, rpm=14.7, seconds=180, sigma=0)
    doc = gap(m, s, heldout=(mh, sh)).to_dict()
    assert "angle_offset" in doc["recommended"]
    assert "missing_effect" not in recommended_kinds(doc)
    p = cause(doc, "angle_offset")["parameters"]
    assert p["shaft_angle_deg"]["value"] == pytest.approx(15.0, abs=0.3)
    g = doc["gap"]
    assert g["heldout_after_m"] < 3 * g["noise_floor_m"] < 0.05 * g["heldout_before_m"]


def test_probe_angle_is_found_and_sized():
    """A model whose probe pair sits 3° round from the rig's: the whole orbit turned."""
    turn = math.radians(3.0)
    m, mh = lines_run(BASE_LINES), lines_run(BASE_LINES, rpm=14.7, seconds=180, seed=1)
    turned = {
        q: (f * np.exp(1j * turn), b * np.exp(1j * turn)) for q, (f, b) in BASE_LINES.items()
    }
    s, sh = lines_run(turned, sigma=0), lines_run(turned, rpm=14.7, seconds=180, sigma=0)
    doc = gap(m, s, heldout=(mh, sh)).to_dict()
    c = cause(doc, "angle_offset")
    assert c["recommended"] and c["variant"] == "probe angle and gain"
    assert c["parameters"]["probe_angle_rad"]["value"] == pytest.approx(-turn, abs=0.002)
    assert "missing_effect" not in recommended_kinds(doc)
    assert doc["gap"]["heldout_shrink"] > 0.95


def test_parameter_error_recalibrates_the_carrier_runout():
    big = with_lines(BASE_LINES, q1=tuple(1.12 * x for x in BASE_LINES[1.0]))
    m, mh = lines_run(BASE_LINES), lines_run(BASE_LINES, rpm=14.7, seconds=180, seed=1)
    s, sh = lines_run(big, sigma=0), lines_run(big, rpm=14.7, seconds=180, sigma=0)
    doc = gap(m, s, heldout=(mh, sh)).to_dict()
    c = cause(doc, "carrier_runout")
    assert c["recommended"] and c["kind"] == "parameter_error"
    gain = c["parameters"]["gain"]
    assert gain["value"] == pytest.approx(1 / 1.12, abs=max(5 * gain["se"], 0.002))
    eps = c["parameters"]["epsilon_C_corrected_m"]["value"]
    assert eps == pytest.approx(60e-6 / math.cos(math.radians(20)), rel=0.01)
    assert "missing_effect" not in recommended_kinds(doc)


def test_missing_planet_runout_is_first_and_its_phasors_are_recovered():
    lacking = {q: v for q, v in BASE_LINES.items() if q != R_P}
    m, mh = lines_run(BASE_LINES), lines_run(BASE_LINES, rpm=14.7, seconds=180, seed=1)
    s, sh = lines_run(lacking, sigma=0), lines_run(lacking, rpm=14.7, seconds=180, sigma=0)
    result = gap(m, s, heldout=(mh, sh))
    doc = result.to_dict()
    assert result.first_missing_effect == "planet_runout"
    p = cause(doc, "planet_runout", "missing_effect")["parameters"]
    fwd, bwd = BASE_LINES[R_P]
    assert p["planet_runout_forward_m"]["value"] == pytest.approx(abs(fwd), abs=0.05e-6)
    assert p["planet_runout_backward_m"]["value"] == pytest.approx(abs(bwd), abs=0.05e-6)
    assert p["planet_runout_forward_phase_rad"]["value"] == pytest.approx(2.0, abs=0.02)
    g = doc["gap"]
    assert g["heldout_shrink"] > 0.95
    assert g["heldout_after_m"] < 3 * g["noise_floor_m"]
    assert doc["baseline"]["heldout_after_m"] >= g["heldout_after_m"] - g["noise_floor_m"]


def test_spurious_lines_are_named_and_never_a_missing_effect():
    spurious = with_lines(BASE_LINES, q4=(1.5e-6 * np.exp(0.3j), 0j), q6=(1e-6, 0j))
    spurious_ho = with_lines(BASE_LINES, q4=(0.8e-6 * np.exp(2.0j), 0j), q6=(1.3e-6j, 0j))
    m, mh = lines_run(BASE_LINES), lines_run(BASE_LINES, rpm=14.7, seconds=180, seed=1)
    s = lines_run(spurious, sigma=0)
    sh = lines_run(spurious_ho, rpm=14.7, seconds=180, sigma=0)
    doc = gap(m, s, heldout=(mh, sh)).to_dict()
    c = cause(doc, "insufficient_damping")
    assert c["kind"] == "spurious_in_simulation" and c["recommended"]
    assert set(c["components"]) == {"main_shaft_4p", "main_shaft_6p"}
    assert "missing_effect" not in recommended_kinds(doc)
    for other in doc["causes"]:
        if other["kind"] == "missing_effect" and other["evidence"] > 0:
            assert not set(other["components"]) & {"main_shaft_4p", "main_shaft_6p"}
    rows = [
        w for w in doc["where"] if w["component"] == "main_shaft_4p" and w["whirl"] == "forward"
    ]
    assert {w["status"] for w in rows} == {"spurious_in_simulation"}
    assert all(w["phase_error_rad"] is None for w in rows)  # absent: no phase error


# -- scaling with the operating point -----------------------------------------


def _flex_lines(load_kN: float) -> dict:
    """A 1p from main-shaft deflection: 0.1 µm per kN, backward, on top of the base lines."""
    out = dict(BASE_LINES)
    f, b = out[1.0]
    out[1.0] = (f, b + 0.1e-6 * load_kN * np.exp(0.9j))
    return out


def test_two_loads_separate_structural_flexibility_from_carrier_runout():
    m = lines_run(_flex_lines(-200.0), load_kN=-200.0)
    s = lines_run(BASE_LINES, sigma=0, load_kN=-200.0)
    alone = gap(m, s).to_dict()  # split in time: one operating point
    flex = cause(alone, "structural_flexibility")
    assert "carrier_runout" in flex["indistinguishable_from"]
    assert any("another non-torque load" in t for t in flex["separated_by"])
    mh = lines_run(_flex_lines(200.0), rpm=14.7, seconds=180, seed=1, load_kN=200.0)
    sh = lines_run(BASE_LINES, rpm=14.7, seconds=180, sigma=0, load_kN=200.0)
    result = gap(m, s, heldout=(mh, sh))
    doc = result.to_dict()
    assert result.first_missing_effect == "structural_flexibility"
    assert "carrier_runout" not in cause(doc, "structural_flexibility")["indistinguishable_from"]
    p = cause(doc, "structural_flexibility")["parameters"]
    assert p["compliance_m_per_kN"]["value"] == pytest.approx(0.1e-6, rel=0.02)
    assert doc["gap"]["heldout_shrink"] > 0.95
    assert doc["baseline"]["heldout_after_m"] > 5 * doc["gap"]["heldout_after_m"]
    assert [r["operating_point"]["non_torque_load_kN"] for r in doc["runs"]] == [
        -200.0,
        -200.0,
        200.0,
        200.0,
    ]


def test_deflection_proportional_to_load_is_found_with_moment_data_too():
    """The issue's case: the model lacks a 1p ∝ the non-torque load; both runs carry the
    measured moments (rotor weight 60 kN·m minus F·0.5 m, a space-fixed moment: backward 1p)."""

    def moments(load_kN: float) -> dict:
        return {1.0: (0j, 1j * (60e3 - 500.0 * load_kN)), 2.0: (2e3 + 0j, 0j)}

    m = lines_run(_flex_lines(-200.0), load_kN=-200.0, moments=moments(-200.0))
    s = lines_run(BASE_LINES, sigma=0, load_kN=-200.0, moments=moments(-200.0))
    mh = lines_run(
        _flex_lines(200.0), rpm=14.7, seconds=180, seed=1, load_kN=200.0, moments=moments(200.0)
    )
    sh = lines_run(
        BASE_LINES, rpm=14.7, seconds=180, sigma=0, load_kN=200.0, moments=moments(200.0)
    )
    result = gap(m, s, heldout=(mh, sh))
    assert result.first_missing_effect == "structural_flexibility"
    assert result.to_dict()["gap"]["heldout_shrink"] > 0.9


# -- honest figures ------------------------------------------------------------


def test_shrink_is_negative_when_the_absolute_gap_grows():
    assert _shrink(2e-6, 3e-6) == pytest.approx(-0.5)
    assert _shrink(2e-6, 1e-6) == pytest.approx(0.5)


def test_standard_errors_hold_under_coloured_noise():
    """HAC errors match the scatter over seeds; the white-noise formula does not."""
    from orbitsr.diagnose.decompose import decompose
    from orbitsr.library.kinematic import make_term

    fs, n, rho = 100.0, 6000, 0.97
    kin = Kinematics(GRC, 22.1 * RPM, fs, n)
    terms = [make_term(kin, "carrier", 1), make_term(kin, "carrier", 2)]
    est, ses = [], []
    for seed in range(24):
        rng = np.random.default_rng(seed)
        e = rng.standard_normal((2, n))
        ar = np.zeros((2, n))
        for k in range(1, n):  # AR(1): correlated over ~0.3 s, like structural noise
            ar[:, k] = rho * ar[:, k - 1] + e[:, k]
        w = 20e-6 * np.exp(-1j * kin.carrier_angle) + 1e-6 * (ar[0] + 1j * ar[1])
        run = Run(
            gearbox=GRC,
            sample_rate_hz=fs,
            data={"/sun/y": w.imag, "/sun/z": w.real, "/speed/main_shaft": 22.1 * RPM},
        )
        d = decompose(run, terms)
        est.append(d.phasor[0, 1])
        ses.append(math.sqrt(d.var[0, 1]))
    scatter = float(np.sqrt(np.mean(np.abs(np.array(est) - np.mean(est)) ** 2) / 2))
    assert np.median(ses) == pytest.approx(scatter, rel=0.35)
    white = 1e-6 * math.sqrt(1 / (1 - rho**2)) / math.sqrt(n)  # σ/√N with the AR's variance
    assert scatter > 2 * white


# -- the other generators ------------------------------------------------------


def _phasorgen_case(tmp_path: Path, withheld: str | None, kind: str = "withheld", seed: int = 0):
    case = pg.make_case(
        kind,
        withheld,
        seed,
        tmp_path,
        train=[pg.OperatingPoint(22.1, -200.0)],
        heldout=[pg.OperatingPoint(14.7, 200.0)],
        seconds=150.0,
    )
    tr = [(open_run(p.measured), open_run(p.simulated)) for p in case.train]
    ho = [(open_run(p.measured), open_run(p.simulated)) for p in case.heldout]
    return case, gap(*tr[0], heldout=ho)


@pytest.mark.parametrize(
    ("withheld", "min_shrink", "beats_baseline"),
    [
        # planet runout is constant: the naive transfer carries it as well, and the
        # 1p's load-dependent bending part leaves ~5 µm of per-pair model error
        ("planet_runout", 0.3, False),
        ("structural_flexibility", 0.8, True),  # flips sign from -200 to +200 kN
        ("sun_spline_coupling", 0.5, False),
    ],
)
def test_independent_generator_withheld_effect_first(
    tmp_path, withheld, min_shrink, beats_baseline
):
    _case, result = _phasorgen_case(tmp_path, withheld)
    doc = result.to_dict()
    assert result.first_missing_effect == withheld
    g = doc["gap"]
    assert g["heldout_shrink"] > min_shrink
    if beats_baseline:
        assert g["heldout_after_m"] < 0.5 * doc["baseline"]["heldout_after_m"]


def test_independent_generator_offset_only_is_named(tmp_path):
    case, result = _phasorgen_case(tmp_path, None, kind="offset_only")
    doc = result.to_dict()
    assert "angle_offset" in doc["recommended"]
    assert "missing_effect" not in recommended_kinds(doc)
    got = cause(doc, "angle_offset")["parameters"]["shaft_angle_rad"]["value"]
    assert got == pytest.approx(case.truth["delta_rad"], abs=0.02)


def test_quasi_static_simulator_withheld_planet_runout():
    def runs(case_name, rpm, seed, noise):
        c = load_case(case_name)
        c.operating.rpm = rpm
        return simulate(c, seconds=150.0 * 22.1 / rpm, seed=seed, probe_noise_um=noise).run

    m, s = runs("grc-rated", 22.1, 1, 2.0), runs("withheld-planet_runout", 22.1, 0, 0.0)
    mh, sh = runs("grc-rated", 14.7, 2, 2.0), runs("withheld-planet_runout", 14.7, 0, 0.0)
    result = gap(m, s, heldout=(mh, sh))
    assert result.first_missing_effect == "planet_runout"
    g = result.to_dict()["gap"]
    assert g["heldout_shrink"] > 0.9


# -- contract, refusals, CLI, report ---------------------------------------------


def test_json_contract(tmp_path):
    m, mh = lines_run(BASE_LINES), lines_run(BASE_LINES, rpm=14.7, seconds=180, seed=1)
    lacking = {q: v for q, v in BASE_LINES.items() if q != SUN_2P}
    s, sh = lines_run(lacking, sigma=0), lines_run(lacking, rpm=14.7, seconds=180, sigma=0)
    doc = json.loads(gap(m, s, heldout=[(mh, sh)]).to_json(tmp_path / "g.json"))
    assert doc["schema"] == "orbitsr.gap/2"
    for w in doc["where"]:
        assert set(w) >= {
            "component",
            "frequency_hz",
            "whirl",
            "channel",
            "measured_m",
            "simulated_m",
            "difference_m",
            "difference_se_m",
            "phase_error_rad",
            "z",
            "status",
        }
        assert w["status"] in (
            "missing_in_simulation",
            "spurious_in_simulation",
            "mismatched",
            "agrees",
        )
    for c in doc["causes"]:
        assert set(c) >= {
            "effect",
            "kind",
            "score",
            "parameters",
            "components",
            "indistinguishable_from",
            "heldout_after_m",
        }
        assert c["kind"] in (
            "angle_offset",
            "parameter_error",
            "missing_effect",
            "spurious_in_simulation",
        )
        for p in c["parameters"].values():
            assert set(p) == {"value", "se", "units"}
    assert set(doc["gap"]) >= {
        "train_before_m",
        "train_after_m",
        "heldout_before_m",
        "heldout_after_m",
        "noise_floor_m",
        "heldout_shrink",
    }
    g = doc["gap"]
    assert g["heldout_shrink"] == pytest.approx(1 - g["heldout_after_m"] / g["heldout_before_m"])
    assert doc["recommended"][0] == "sun_spline_coupling"
    assert len(doc["runs"]) == 4 and {r["role"] for r in doc["runs"]} == {"train", "heldout"}


def test_other_gearbox_rate_or_speed_is_refused():
    m = lines_run(BASE_LINES, seconds=40)
    with pytest.raises(GapError, match="same operating point"):
        gap(m, lines_run(BASE_LINES, rpm=22.1 * 1.02, seconds=40))
    other = lines_run(BASE_LINES, seconds=40)
    other = other.with_data(sample_rate_hz=200.0)
    with pytest.raises(GapError, match="200 Hz"):
        gap(m, other)


def test_gap_cli_with_two_heldout_pairs(tmp_path):
    lacking = {q: v for q, v in BASE_LINES.items() if q != R_P}
    files = {}
    for tag, run in {
        "m": lines_run(BASE_LINES, seconds=80),
        "s": lines_run(lacking, seconds=80, sigma=0),
        "m2": lines_run(BASE_LINES, rpm=14.7, seconds=120, seed=1, load_kN=200.0),
        "s2": lines_run(lacking, rpm=14.7, seconds=120, sigma=0, load_kN=200.0),
        "m3": lines_run(BASE_LINES, rpm=18.0, seconds=100, seed=2, load_kN=-200.0),
        "s3": lines_run(lacking, rpm=18.0, seconds=100, sigma=0, load_kN=-200.0),
    }.items():
        files[tag] = str(write_run(run, tmp_path / f"{tag}.h5"))
    out = tmp_path / "g.json"
    result = CliRunner().invoke(
        main,
        [
            "gap",
            files["m"],
            files["s"],
            "--heldout",
            files["m2"],
            files["s2"],
            "--heldout",
            files["m3"],
            files["s3"],
            "--json",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    assert "held-out orbit gap" in result.output and "naive baseline" in result.output
    doc = json.loads(out.read_text())
    assert doc["recommended"][0] == "planet_runout"
    assert len(doc["gap"]["heldout_per_pair"]) == 2


def test_gap_report_section(tmp_path):
    from orbitsr.report import write_report

    m, mh = lines_run(BASE_LINES, seconds=60), lines_run(BASE_LINES, rpm=14.7, seconds=90)
    lacking = {q: v for q, v in BASE_LINES.items() if q != R_P}
    s, sh = (
        lines_run(lacking, seconds=60, sigma=0),
        lines_run(lacking, rpm=14.7, seconds=90, sigma=0),
    )
    html = write_report(tmp_path, m, gap=gap(m, s, heldout=(mh, sh))).read_text()
    assert '<section id="gap">' in html and "planet_runout" in html
    assert "held-out orbit before and after" in html
    assert "(measured) vs" in html and "(simulated)" in html


def two_point_runs(scenario: str, seed: int) -> dict[tuple[str, int], Run]:
    """An independent examiner's pairs (rewritten here): measured and simulated runs at
    22.1 rpm / 325 kN·m (op1) and 16.6 rpm / 200 kN·m (op2), σ = 2 µm. The simulation
    lacks the planet runout (``missing_planet``) or has the sun 2p 30 % too small
    (``small_sun2p``: the same size at both points, so missing and mis-sized fit alike)."""
    fs, n, sigma = 100.0, 30000, 2e-6
    ops = {"op1": (22.1, 325e3), "op2": (16.6, 200e3)}

    def lines(op: str, sim: bool) -> dict[str, tuple[float, complex]]:
        torque = ops[op][1]
        out = {
            "1p": (1.0, 10e-6 * np.exp(0.3j)),
            "runout": (-1.0, 3e-6 * np.exp(-1.2j)),
            "2p": (2.0, 6e-6 * (torque / 325e3) * np.exp(1.0j)),
            "sun": (SUN_2P, 4e-6 * np.exp(-2.0j)),
            "planet_b": (-R_P, 5e-6 * np.exp(2.2j)),
            "planet_f": (R_P, 1.5e-6 * np.exp(-0.7j)),
            "mesh": (99.0, 1.0e-6 * np.exp(0.7j)),
        }
        if sim and scenario == "missing_planet":
            out.pop("planet_b")
            out.pop("planet_f")
        elif sim and scenario == "small_sun2p":
            out["sun"] = (SUN_2P, 0.7 * out["sun"][1])
        return out

    def make(op: str, sim: bool, run_seed: int) -> Run:
        rng = np.random.default_rng(run_seed)
        w0 = ops[op][0] * RPM
        theta = w0 * np.arange(n) / fs
        w = 40e-6 + 10e-6j + sum(p * np.exp(1j * q * theta) for q, p in lines(op, sim).values())
        return Run(
            GRC,
            fs,
            {
                "/sun/z": w.real + sigma * rng.standard_normal(n),
                "/sun/y": w.imag + sigma * rng.standard_normal(n),
                "/speed/main_shaft": np.array(w0),
                "/loads/torque": np.full(n, ops[op][1]),
            },
            source="simulated" if sim else "measured",
            non_torque_load_kN=0.0,
            test_case=op,
            name=f"{'sim' if sim else 'meas'}_{op}",
        )

    # the examiner's run ids: 1000·seed + 10·op + sim
    return {
        (op, sim): make(op, bool(sim), 1000 * seed + 10 * i + sim)
        for i, op in enumerate(ops)
        for sim in (0, 1)
    }


def two_point_gap(scenario: str, seed: int) -> dict:
    runs = two_point_runs(scenario, seed)
    held = [(runs[("op2", 0)], runs[("op2", 1)])]
    return gap(runs[("op1", 0)], runs[("op1", 1)], heldout=held).to_dict()


def test_a_gain_within_noise_of_one_is_never_recommended():
    """Found by an independent examiner: the simulation lacks only the planet runout; in
    one noise seed of eight (seed 1) the recommendation added a mis-sized 2p of gain
    0.997 ± 0.003 (1.1 SE from 1), which the tie-break preferred for the 0.002 µm of
    held-out gap it fitted from noise. A gain that stands fewer than 2 SE from 1 now
    changes nothing and is never recommended."""
    doc = two_point_gap("missing_planet", seed=1)
    assert doc["recommended"] == ["planet_runout"], doc["recommended"]
    # the planet runout's 5.2 µm held-out gap closes to the noise floor
    assert doc["gap"]["heldout_before_m"] == pytest.approx(math.hypot(5e-6, 1.5e-6), rel=0.02)
    assert doc["gap"]["heldout_after_m"] < 3 * doc["gap"]["noise_floor_m"]
    planet = next(c for c in doc["causes"] if c["recommended"])
    assert planet["other_kind_fits"] is None  # the model has no planet runout to resize


@pytest.mark.parametrize("seed", [0, 1])
def test_missing_or_mis_sized_is_said_to_be_undecided_when_the_runs_cannot_tell(seed):
    """The sun 2p 30 % too small at both points: 'missing' and 'mis-sized' fit alike and
    noise chose between them unannounced (seeds 0 and 1 chose differently). The
    effect and the shrink are right either way; now the other kind is named, with the
    run that would separate them."""
    doc = two_point_gap("small_sun2p", seed)
    assert doc["recommended"] == ["sun_spline_coupling"], doc["recommended"]
    sun = next(c for c in doc["causes"] if c["recommended"])
    assert {sun["kind"], sun["other_kind_fits"]} == {"missing_effect", "parameter_error"}
    assert any("missing or mis-sized sun_spline_coupling" in s for s in sun["separated_by"])
    # the held-out gap: 1.2 µm (30 % of 4 µm) closes to the noise floor
    assert doc["gap"]["heldout_before_m"] == pytest.approx(1.2e-6, rel=0.05)
    assert doc["gap"]["heldout_after_m"] < 3 * doc["gap"]["noise_floor_m"]
