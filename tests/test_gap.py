"""Gap diagnosis (orbitsr.gap/3) against known answers.

Campaigns are built here from line phasors (``lines_run``: the answer is what the test
typed), at several operating points, each measured (with noise) and simulated; the
campaign-wide benchmarks on generators written apart from orbitsr are in
``bench/gap.py`` (``tests/independent/forcegen.py``, ``chaingen.py``).

Tolerances: a recovered parameter within 5 of its standard errors or the stated
relative figure; the test gap after (each point predicted by a model it neither fitted
nor selected) within a few noise floors.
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
from orbitsr.io import write_run
from tests.conftest import GRC, RPM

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
    ripple: float = 0.0,
    torque_kNm: float | None = None,
) -> Run:
    """A run whose orbit is the given lines (order: forward, backward) plus white noise.

    ``moments``: main-shaft moment lines (N·m, rotating frame) written to /loads.
    """
    fs = 100.0
    n = round(seconds * fs)
    t = np.arange(n) / fs
    speed = rpm * RPM * (1 + ripple * np.sin(2 * np.pi * t / 37.0))
    # the contract's angle: the trapezoidal integral of the written speed from 0
    theta = np.concatenate([[0.0], np.cumsum((speed[1:] + speed[:-1]) / 2) / fs])
    w = np.zeros(n, complex)
    for q, (f, b) in lines.items():
        e = np.exp(1j * q * theta)
        w += f * e + b * np.conj(e)
    if sigma:
        rng = np.random.default_rng(seed)
        w += sigma * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    data = {
        "/sun/y": w.imag,
        "/sun/z": w.real,
        "/speed/main_shaft": speed if ripple else rpm * RPM,
    }
    if torque_kNm is not None:
        data["/loads/torque"] = np.full(n, torque_kNm * 1e3)
    if moments is not None:
        m = np.zeros(n, complex)
        for q, (f, b) in moments.items():
            e = np.exp(1j * q * theta)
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


def recommended_missing(doc: dict) -> list[str]:
    return [m["effect"] for m in doc["answer"]["missing_effects"]]


# Four operating points: speed and non-torque load both vary (enough to separate what
# scales with the load from what does not, and to hold each point out of a selection).
POINTS = ((22.1, -200.0), (18.4, -70.0), (14.7, 70.0), (22.1, 200.0))


def campaign(
    measured_lines,
    simulated_lines,
    *,
    seconds: float = 40.0,
    sigma: float = 1e-6,
    points=POINTS,
    seed: int = 0,
    **kw,
) -> list[tuple[Run, Run]]:
    """(measured, simulated) per point; ``*_lines(rpm, load_kN)`` give each side's lines."""
    out = []
    for k, (rpm, load) in enumerate(points):
        m = lines_run(
            measured_lines(rpm, load),
            rpm=rpm,
            seconds=seconds,
            sigma=sigma,
            seed=seed + k,
            load_kN=load,
            name=f"m{k}.h5",
            **kw,
        )
        s = lines_run(
            simulated_lines(rpm, load),
            rpm=rpm,
            seconds=seconds,
            sigma=0.0,
            load_kN=load,
            name=f"s{k}.h5",
            **kw,
        )
        out.append((m, s))
    return out


def constant(lines):
    return lambda rpm, load: lines


# -- the answer on campaigns with a known cause ------------------------------------


def test_missing_planet_runout_is_recommended_with_its_phasors_and_a_test_gap():
    lacking = {q: v for q, v in BASE_LINES.items() if q != R_P}
    result = gap(pairs=campaign(constant(BASE_LINES), constant(lacking)))
    doc = result.to_dict()
    assert doc["schema"] == "orbitsr.gap/3"
    assert recommended_missing(doc) == ["planet_runout"]
    assert result.probabilities["planet_runout"] >= 0.9
    assert result.probabilities["none"] < 0.01
    p = cause(doc, "planet_runout", "missing_effect")["parameters"]
    fwd, bwd = BASE_LINES[R_P]
    assert p["planet_runout_forward_m"]["value"] == pytest.approx(abs(fwd), abs=0.05e-6)
    assert p["planet_runout_backward_m"]["value"] == pytest.approx(abs(bwd), abs=0.05e-6)
    assert p["planet_runout_forward_phase_rad"]["value"] == pytest.approx(2.0, abs=0.02)
    assert "µm" in p["planet_runout_forward_m"]["display"]
    a = doc["answer"]
    assert a["figure"] == "test" and doc["design"]["kind"] == "leave-one-operating-point-out"
    assert a["after_m"] < 3 * a["noise_floor_m"] < 0.1 * a["before_m"]
    assert a["after_se_m"] is not None and a["after_se_m"] < a["after_m"]
    # the budget adds up, and its planet-runout line is explained by the cause
    t = doc["budget"]["total"]
    parts = sum(
        t[k]
        for k in (
            "explained_by_nuisances_m",
            "explained_by_causes_m",
            "explained_below_threshold_m",
            "model_form_residual_m",
            "noise_floor_m",
        )
    )
    assert parts == pytest.approx(t["before_m"], rel=1e-9)
    line = next(r for r in doc["budget"]["lines"] if r["line"] == "planet_runout")
    assert line["explained_by_causes_m"] > 0.9 * line["before_m"]


def test_of_two_missing_effects_the_answer_leads_with_the_larger():
    """Both near p 1, so the probabilities do not order them: a 5 µm planet runout leads
    a 1.5 µm spline line (the one that costs the most evidence to leave out), and the
    first missing effect is the answer's first (the dynamic rig's main-shaft bending
    used to lose to a tied gravity by the effects' order in the catalogue)."""
    rig = {**BASE_LINES, SUN_2P: (1.5e-6 * np.exp(-2.2j), 0j)}
    lacking = {q: v for q, v in BASE_LINES.items() if q not in (R_P, SUN_2P)}
    result = gap(pairs=campaign(constant(rig), constant(lacking)))
    assert sorted(result.recommended) == ["planet_runout", "sun_spline_coupling"]
    assert result.recommended[0] == "planet_runout" == result.first_missing_effect
    ev = {c["effect"]: c["evidence"] for c in result.to_dict()["causes"] if c["recommended"]}
    assert ev["planet_runout"] > ev["sun_spline_coupling"] > 0


def mirrored(lines: dict[float, tuple[complex, complex]]) -> dict:
    """The same lines with the carrier turning the other way (Y to Z): y → −y.

    w = z + i y becomes its conjugate, so a line's forward and backward swap,
    conjugated. The run-file contract leaves the sense open; tools differ.
    """
    return {q: (np.conj(b), np.conj(f)) for q, (f, b) in lines.items()}


@pytest.mark.parametrize("sense", ["orbitsr's (Z to Y)", "the paper's (Y to Z)"])
def test_gravity_is_found_whichever_way_the_carrier_turns(sense):
    """The sun's weight (6 µm down, housing-fixed) missing from the model, under a 1p
    carrier runout of 60 µm: found first and sized, in either rotation sense."""
    flip = mirrored if sense.startswith("the paper") else (lambda lines: lines)
    sag = 6e-6
    measured = dict(BASE_LINES)
    f, b = measured[1.0]
    measured[1.0] = (f, b - sag)  # down (−Z) at θ_C = 0, turning backwards in orbitsr's sense
    result = gap(pairs=campaign(constant(flip(measured)), constant(flip(BASE_LINES))))
    doc = result.to_dict()
    # a constant 6 µm on a constant 60 µm line is also a resize of the runout (a free
    # complex gain): only gravity's fixed direction, one parameter fewer, tells them
    # apart, so it is the most probable without the certainty to be recommended
    assert result.first_missing_effect == "gravity"
    assert result.probabilities["gravity"] > 0.5
    assert recommended_missing(doc) in ([], ["gravity"])
    c = cause(doc, "gravity", "missing_effect")
    assert ("forward" in c["variant"]) == sense.startswith("the paper")
    value, se = c["parameters"]["sun_sag_m"]["value"], c["parameters"]["sun_sag_m"]["se"]
    assert value == pytest.approx(sag, abs=max(5 * se, 0.1e-6))


def test_nested_selections_in_two_processes_give_the_same_diagnosis():
    lacking = {q: v for q, v in BASE_LINES.items() if q != R_P}
    pairs = campaign(constant(BASE_LINES), constant(lacking))
    one, two = (gap(pairs=pairs, n_jobs=n) for n in (1, 2))
    assert one.answer["missing_effects"] == two.answer["missing_effects"]
    assert one.probabilities == two.probabilities
    for key in ("after_m", "after_se_m", "baseline_after_m", "noise_floor_m"):
        assert two.answer[key] == one.answer[key]
    # known: the weighted-average figure differs by ~1e-4 of itself (the order the
    # nested selections run in reaches it through a cache, not found yet)
    a, b = (r.budget["total"]["after_averaged_m"] for r in (one, two))
    assert b == pytest.approx(a, rel=1e-3)


def test_an_angle_offset_is_found_and_sized_and_no_missing_effect_is_named():
    delta = math.radians(15.0)
    lagged = {
        q: (f * np.exp(-1j * q * delta), b * np.exp(1j * q * delta))
        for q, (f, b) in BASE_LINES.items()
    }
    doc = gap(pairs=campaign(constant(BASE_LINES), constant(lagged))).to_dict()
    assert recommended_missing(doc) == []
    c = cause(doc, "angle_offset")
    assert c["recommended"] and c["probability"] > 0.9
    assert c["parameters"]["shaft_angle_deg"]["value"] == pytest.approx(15.0, abs=0.3)
    a = doc["answer"]
    assert a["after_m"] < 3 * a["noise_floor_m"] < 0.05 * a["before_m"]


def test_a_line_many_times_the_models_is_a_missing_effect_not_a_gain():
    """The README's example: the flexible model's 1p is its 1 µm of gravity, the rig's a
    44 µm carrier runout. Scaling the model's line by 45 is no mis-size: the carrier
    runout is missing (at one load, as probable as a structural flexibility)."""
    data = Path(__file__).resolve().parents[1] / "datasets"
    result = gap(open_run(data / "grc-rated.h5"), open_run(data / "grc-flexible-model.h5"))
    doc = result.to_dict()
    gains = [c for c in doc["causes"] if c["kind"] == "parameter_error"]
    assert gains and not any(g["recommended"] for g in gains)
    assert result.probabilities["carrier_runout"] >= 0.45
    assert {"planet_runout", "sun_spline_coupling", "planet_position_error"} <= set(
        result.recommended
    )


def test_a_line_two_tied_causes_explain_is_undecided_not_unexplained():
    """The README's example again: its 44 µm 1p is carrier runout or the model's 1p
    rotor moment not turned into sun motion (main-shaft bending), which one load cannot
    tell apart. The line is the catalogue's, not
    'no catalogued cause'; each cause alone would leave the noise floor; one of the two
    is missing with p ≈ 1; the 4p, which no catalogued cause carries in this form, stays
    unexplained."""
    data = Path(__file__).resolve().parents[1] / "datasets"
    doc = gap(open_run(data / "grc-rated.h5"), open_run(data / "grc-flexible-model.h5")).to_dict()
    lines = {u["line"]: u for u in doc["unexplained"]}
    one_p = lines["carrier_1p"]
    assert one_p["status"] == "undecided"
    assert one_p["remaining_m"] > 40e-6
    by = {c["effect"]: c for c in one_p["accounted_for_by"]}
    assert {"carrier_runout", "main_shaft_bending"} <= set(by)
    for effect in ("carrier_runout", "main_shaft_bending"):
        assert by[effect]["kind"] == "missing_effect"
        assert by[effect]["remaining_m"] < 0.5e-6  # the floor is 0.08 µm on this line
    assert "carrier_1p" in doc["answer"]["undecided"]
    assert "carrier_1p" not in doc["answer"]["no_catalogued_cause"]
    assert lines["main_shaft_4p"]["status"] == "no catalogued cause"
    assert "main_shaft_4p" in doc["answer"]["no_catalogued_cause"]
    pair = next(
        r for r in doc["next_runs"] if set(r["causes"]) == {"carrier_runout", "main_shaft_bending"}
    )
    assert pair["either_probability"] > 0.99
    best = doc["answer"]["best_scored"]
    (added,) = best["adds"]
    assert added.split(":")[0] in {"carrier_runout", "main_shaft_bending"}
    # adding the undecided cause takes the 1p out: the gap falls from 45.8 µm to the
    # 2p/4p/6p model-form part (about 9.7 µm), a validation figure
    assert best["figure"] == "validation"
    assert best["after_m"] < 0.25 * doc["answer"]["after_m"]


def test_every_part_of_the_budget_is_shown_and_the_parts_add_up():
    """The README pair's 1p read 43.8 µm before with parts summing to 0.08 µm: the part
    the tied causes explain (weighted by their p) was computed but not shown."""
    data = Path(__file__).resolve().parents[1] / "datasets"
    args = ["gap", str(data / "grc-rated.h5"), str(data / "grc-flexible-model.h5")]
    result = CliRunner().invoke(main, args, env={"COLUMNS": "100"})
    assert result.exit_code == 0, result.output
    head = next(
        line for line in result.output.splitlines() if line.split()[:2] == ["line", "before"]
    )
    cols = head.split()
    row = next(line for line in result.output.splitlines() if line.split()[:1] == ["carrier_1p"])
    cells = dict(zip(cols, row.split(), strict=True))
    parts = ("nuis.", "causes", "undec.", "form", "floor")
    assert float(cells["before"]) == pytest.approx(sum(float(cells[c]) for c in parts), abs=0.15)
    assert float(cells["undec."]) > 40  # the 43.8 µm 1p: carrier runout or flexibility


def test_one_points_gap_has_the_se_of_its_noise_and_it_is_calibrated():
    """One pair split in time: the judged point has no scatter over points, so the gap's
    SE is its phasors' noise. The model lacks a 10 µm 3p (no catalogued cause acts
    there): over ten noise draws the gap after stays within 5 SEs of 10 µm and its
    spread matches the stated SE (the 95 % range of sd/σ for ten draws is 0.55-1.45)."""
    measured = {**BASE_LINES, 3.0: (0j, 10e-6 * np.exp(0.3j))}
    afters, ses = [], []
    for seed in range(10):
        m = lines_run(measured, seconds=120, seed=seed, name="m.h5")
        s = lines_run(BASE_LINES, seconds=120, sigma=0.0, name="s.h5")
        a = gap(m, s).to_dict()["answer"]
        assert a["se_from"] == "noise" and a["missing_effects"] == []
        assert abs(a["after_m"] - 10e-6) < 5 * a["after_se_m"]
        afters.append(a["after_m"])
        ses.append(a["after_se_m"])
    assert 0.5 < np.std(afters, ddof=1) / np.mean(ses) < 1.6


def test_a_mis_sized_effect_is_no_missing_effect_and_every_probability_is_stated():
    """The model's planet runout is 0.8 of the rig's, its carrier runout 10 % off: resizes,
    whichever cause carries them (a gain, or a free phasor read as the model's own lines
    resized), each with a stated probability."""
    f, b = BASE_LINES[R_P]
    smaller = {**BASE_LINES, R_P: (0.8 * f, 0.8 * b)}
    # and the rig's runout 6 µm off the model's on the backward 1p only (not down)
    f1, b1 = BASE_LINES[1.0]
    rig = {**BASE_LINES, 1.0: (f1, b1 + 6e-6 * np.exp(1j))}
    doc = gap(pairs=campaign(constant(rig), constant(smaller))).to_dict()
    assert recommended_missing(doc) == []
    resize = [c for c in doc["causes"] if c["recommended"] and c["effect"] == "planet_runout"]
    assert resize and all(c["kind"] == "parameter_error" for c in resize)
    assert all(math.isfinite(c["probability"]) for c in doc["causes"])
    a = doc["answer"]
    assert a["after_m"] < 0.2 * a["before_m"]


def coupling_campaign(sim_moment) -> list[tuple[Run, Run]]:
    """The rig's 2p is its gear coupling's moment through a compliance (both whirls, growing
    with the non-torque load); ``sim_moment(load)`` is the model's (forward, backward) 2p
    moment, its orbit 2p through the same compliance."""
    c = 1e-10 * np.exp(0.3j)  # m per N·m
    lines = {q: v for q, v in BASE_LINES.items() if q != 2.0}
    out = []
    for k, (rpm, load) in enumerate(POINTS):
        rig = ((2e5 + 400 * load) * np.exp(0.2j), (6e4 + 200 * load) * np.exp(-1j))
        pair = []
        for side, mom in (("m", rig), ("s", sim_moment(load))):
            orbit = {**lines, 2.0: (c * mom[0], c * mom[1])}
            sigma, seed = (1e-6, k) if side == "m" else (0.0, 0)
            pair.append(
                lines_run(
                    orbit,
                    rpm=rpm,
                    seconds=40.0,
                    sigma=sigma,
                    seed=seed,
                    load_kN=load,
                    name=f"{side}{k}.h5",
                    moments={2.0: mom},
                )
            )
        out.append((pair[0], pair[1]))
    return out


def test_a_coupling_moment_the_model_carries_in_another_form_is_no_missing_effect():
    """The dynamic model against the quasi-static one (2026-12-20): the model's coupling
    moment is forward only and 1.5 times the rig's; the rig's has a backward part. The
    moment the model lacks is the model's own moment resized and reshaped, not a missing
    gear coupling, which the same rig against a model without any coupling moment is."""
    reshaped = coupling_campaign(lambda load: (3e5 * np.exp(0.9j), 0j))
    doc = gap(pairs=reshaped).to_dict()
    assert "gear_coupling_misalignment" not in recommended_missing(doc)
    assert all(
        c["kind"] != "missing_effect"
        for c in doc["causes"]
        if c["effect"] == "gear_coupling_misalignment" and c["recommended"]
    )
    lacking = gap(pairs=coupling_campaign(lambda load: (0j, 0j)))
    assert lacking.recommended == ["gear_coupling_misalignment"]
    assert lacking.probabilities["gear_coupling_misalignment"] >= 0.9


def point_pair(k: int, rpm: float, load: float, rig: dict, sim: dict, rig_moments, sim_moments):
    """Point ``k`` of a campaign: the rig's lines with noise, the model's without, each
    with its own gauges' moment lines (None: no /loads)."""
    m = lines_run(
        rig, rpm=rpm, seconds=40.0, seed=k, load_kN=load, name=f"m{k}.h5", moments=rig_moments
    )
    s = lines_run(
        sim, rpm=rpm, seconds=40.0, sigma=0.0, load_kN=load, name=f"s{k}.h5", moments=sim_moments
    )
    return m, s


def test_a_coupling_line_interfering_with_the_models_own_2p_is_a_missing_coupling():
    """forcegen's missing coupling (2026-12-20): the model has a structural 2p fixed in
    phase; the rig adds a coupling 2p whose phase turns with the non-torque load. Where
    the two cancel, the model's 2p is larger than the rig's, and one such point used to
    mark the line "in excess" for the whole campaign, which no missing effect may touch.
    Larger at some points only is interference; the coupling is found."""
    c = 1e-10  # m per N·m
    lines = dict(BASE_LINES)
    out = []
    for k, (rpm, load) in enumerate(POINTS):
        mom = (1.2e5 * np.exp(1j * (0.7 + math.pi + 0.006 * load)), 0j)
        f, b = lines[2.0]
        rig = {**lines, 2.0: (f + c * mom[0], b)}
        out.append(point_pair(k, rpm, load, rig, lines, {2.0: mom}, {2.0: (0j, 0j)}))
    # the model's 2p is over 1.5 times the rig's at the points where the two cancel
    ratios = [
        abs(lines[2.0][0])
        / abs(lines[2.0][0] + c * (1.2e5 * np.exp(1j * (0.7 + math.pi + 0.006 * load))))
        for _, load in POINTS
    ]
    assert max(ratios) > 1.5 > min(ratios)
    result = gap(pairs=out)
    assert result.recommended == ["gear_coupling_misalignment"]
    assert result.probabilities["gear_coupling_misalignment"] >= 0.9


def ovalised_campaign(with_gauges: bool) -> list[tuple[Run, Run]]:
    """Both sides carry the same coupling 2p moment (and its 2p orbit); the rig adds a
    3 µm forward 2p of its own, fixed in phase (forcegen's carrier ovalisation)."""
    c = 1e-10 * np.exp(0.3j)
    mom = (8e4 * np.exp(0.2j), 0j)
    f, b = BASE_LINES[2.0]
    sim = {**BASE_LINES, 2.0: (f + c * mom[0], b)}
    rig = {**sim, 2.0: (sim[2.0][0] + 3e-6 * np.exp(-1.0j), b)}
    out = []
    for k, (rpm, load) in enumerate(POINTS):
        gauges = {2.0: mom} if with_gauges else None
        out.append(point_pair(k, rpm, load, rig, sim, gauges, gauges))
    return out


def test_a_2p_on_a_coupling_moment_the_model_carries_is_no_missing_coupling():
    """forcegen's structural flexibility (2026-12-20): a 2p the rig has beside its coupling,
    whose moment the model's loads carry as the gauges measure it, was recommended as a
    missing coupling (a free shaft-fixed 2p). The gauges show the model has the coupling:
    no free coupling 2p is weighed, and the 2p (fixed in phase on a constant line: a
    complex gain) is the model's coupling resized. Without gauges the free 2p is weighed,
    as before."""

    def coupling_variants(doc: dict) -> set[str]:
        return {c["variant"] for c in doc["causes"] if c["effect"] == "gear_coupling_misalignment"}

    doc = gap(pairs=ovalised_campaign(with_gauges=True)).to_dict()
    assert "gear_coupling_misalignment" not in recommended_missing(doc)
    assert not any("shaft-fixed" in v for v in coupling_variants(doc))
    (resize,) = [c for c in doc["causes"] if c["recommended"]]
    assert (resize["effect"], resize["kind"]) == ("gear_coupling_misalignment", "parameter_error")
    assert doc["answer"]["after_m"] < 0.3 * doc["answer"]["before_m"]
    blind = gap(pairs=ovalised_campaign(with_gauges=False)).to_dict()
    assert any("shaft-fixed" in v for v in coupling_variants(blind))


def rotor_moment_campaign(sim_has_moment: bool, shaft_follows: bool = False, runout: float = 1.0):
    """The rig's sun follows its 1p rotor moment (M = 150 kN·m − 0.6 m × F, housing-fixed,
    backward) through a compliance of 0.04 µm per kN·m, on top of a 60 µm carrier runout
    (× ``runout``) that both sides have. ``sim_has_moment``: the model's gauges carry the
    rotor moment (its loads are the rig's) or lack it; ``shaft_follows``: the model's sun
    follows it too."""
    comp = 4e-11 * np.exp(0.5j)  # m per N·m
    out = []
    for k, (rpm, load) in enumerate(POINTS):
        mom = (0j, (150e3 - 600 * load) * np.exp(0.3j))
        f, b = (runout * x for x in BASE_LINES[1.0])
        base = {**BASE_LINES, 1.0: (f, b)}
        rig = {**BASE_LINES, 1.0: (f, b + comp * mom[1])}
        sim = rig if shaft_follows else base
        sim_mom = {1.0: mom if sim_has_moment else (0j, 0j)}
        out.append(point_pair(k, rpm, load, rig, sim, {1.0: mom}, sim_mom))
    return out


def test_a_rotor_moment_the_models_loads_lack_is_missing_bending_on_a_larger_line():
    """The dynamic rig against a model without main-shaft bending (2026-12-20): the
    moment's 1p (up to 11 µm) rides on a 60 µm runout the model has. A correction under
    half the model's line used to count as a resize of it; the gauges show the model's
    loads lack the moment, so it is a missing effect whatever the line's size."""
    result = gap(pairs=rotor_moment_campaign(sim_has_moment=False))
    assert result.recommended == ["main_shaft_bending"]
    (c,) = [
        c
        for c in result.to_dict()["causes"]
        if c["recommended"] and c["effect"] == "main_shaft_bending"
    ]
    assert c["kind"] == "missing_effect" and "missing 1p moment" in c["variant"]


def test_a_rotor_moment_the_model_carries_but_its_sun_ignores_is_missing_bending():
    """chaingen's and forcegen's missing main-shaft bending: the model's loads carry the
    rig's rotor moment, its sun does not follow it. The catalogue names that response
    main_shaft_bending ("the rotor moment turned into sun motion"), sized as the
    compliance the rig has; with it the model matches the rig. The model's own 1p is a
    6 µm runout here: against a line twice the correction or more, a correction the model's
    loads carry counts as a resize of it (docs/gap.md, known limits)."""
    result = gap(pairs=rotor_moment_campaign(sim_has_moment=True, runout=0.1))
    assert result.recommended == ["main_shaft_bending"]
    doc = result.to_dict()
    (c,) = [c for c in doc["causes"] if c["recommended"] and c["effect"] == "main_shaft_bending"]
    assert "model's 1p moment" in c["variant"]
    p = c["parameters"]
    assert p["compliance_m_per_Nm"]["value"] == pytest.approx(4e-11, rel=0.05)
    # its SE is 1e-4 of it: shown by its size, not as "± 0.0000"
    assert "± 0.0000 " not in p["compliance_m_per_Nm"]["display"]
    assert p["compliance_m_per_Nm"]["display"].startswith("0.0400 ± ")
    assert p["compliance_m_per_Nm_phase_rad"]["value"] == pytest.approx(0.5, abs=0.05)
    # a model whose sun follows the moment as the rig's does has nothing missing
    same = gap(pairs=rotor_moment_campaign(True, shaft_follows=True, runout=0.1))
    assert same.recommended == []


def test_a_whirl_the_models_line_lacks_is_its_form_not_a_missing_effect():
    """The dynamic rig against the quasi-static model (2026-12-20): the model's coupling 2p
    is forward only and three times the rig's, whose 2p has a backward part. No missing
    effect acts where the model's line is in excess, so a correction can only add the
    backward whirl; under half the model's line (either whirl), it is the effect's form."""
    f, _ = BASE_LINES[2.0]
    rig = {**BASE_LINES, 2.0: (f / 3, 4e-6 * np.exp(-1j))}
    doc = gap(pairs=campaign(constant(rig), constant(BASE_LINES))).to_dict()
    assert recommended_missing(doc) == []
    assert doc["answer"]["p_none"] > 0.5


def test_a_line_turned_by_120_degrees_is_mis_phased_not_missing():
    """The model's planet runout has the rig's size, 120° off: the correction is 1.7 times
    the line, yet the model has the effect. A resize turns it; no missing effect."""
    f, b = BASE_LINES[R_P]
    turned = {**BASE_LINES, R_P: (f * np.exp(2.1j), b * np.exp(2.1j))}
    doc = gap(pairs=campaign(constant(BASE_LINES), constant(turned))).to_dict()
    assert recommended_missing(doc) == []
    resize = [c for c in doc["causes"] if c["recommended"] and c["effect"] == "planet_runout"]
    assert resize and all(c["kind"] == "parameter_error" for c in resize)


def test_spurious_model_lines_never_make_a_missing_effect():
    ringing = with_lines(BASE_LINES, q4=(3e-6 * np.exp(0.3j), 0j), q6=(2e-6, 1e-6 * np.exp(1j)))
    doc = gap(pairs=campaign(constant(BASE_LINES), constant(ringing))).to_dict()
    assert recommended_missing(doc) == []
    assert any(n["kind"] == "spurious_in_simulation" for n in doc["answer"]["nuisances"])
    a = doc["answer"]
    assert a["after_m"] < 0.2 * a["before_m"]


def test_nothing_withheld_names_nothing_and_says_so():
    result = gap(pairs=campaign(constant(BASE_LINES), constant(BASE_LINES)))
    doc = result.to_dict()
    assert recommended_missing(doc) == []
    # no effect reaches the listing threshold, so none is "the most probable" either
    assert doc["answer"]["below_threshold"] == []
    assert result.first_missing_effect is None
    assert doc["answer"]["p_none"] > 0.5
    assert doc["unexplained"] == []


def test_an_effect_outside_the_catalogue_is_no_catalogued_cause_with_its_law():
    """A 3p line growing with the non-torque load: no catalogued cause acts at 3p."""

    def rig(rpm, load):
        return with_lines(BASE_LINES, q3=((2.0 + 0.01 * load) * 1e-6 + 0j, 0j))

    doc = gap(pairs=campaign(rig, constant(BASE_LINES))).to_dict()
    assert recommended_missing(doc) == []
    line = next(u for u in doc["unexplained"] if u["line"] == "main_shaft_3p")
    assert line["status"] == "no catalogued cause"
    assert "non_torque_load_kN" in line["law"]["expression_um"]
    assert "main_shaft_3p" in doc["answer"]["no_catalogued_cause"]


def test_a_rank_deficient_model_is_never_weighted_and_its_se_is_undetermined():
    """At one non-torque load a 1p in proportion to it is a constant 1p: the pair of
    them cannot be told apart, and the normal matrix is singular."""
    from orbitsr.diagnose.rows import display

    lacking = with_lines(BASE_LINES, q1=(0.5e-6, 0j))
    pts = ((22.1, 150.0), (18.4, 150.0), (14.7, 150.0))
    result = gap(pairs=campaign(constant(BASE_LINES), constant(lacking), points=pts))
    sel = result.selection
    both = [
        s
        for s in sel.scored.values()
        if {c.effect for c in s.model} >= {"carrier_runout", "structural_flexibility"}
        and all(c.kind == "missing_effect" for c in s.model)
        and len(s.model) == 2
    ]

    def whirls(c) -> set[str]:  # the 1p whirls a variant acts on
        v = c.variant
        return {"f", "b"} if "both" in v else {"f"} if "forward" in v else {"b"}

    collinear = [s for s in both if whirls(s.model[0]) & whirls(s.model[1])]
    assert collinear, "the collinear pair was never scored"
    for s in collinear:
        assert s.fit.rank_deficient and np.isnan(s.fit.theta_se).all()
        assert any("rank-deficient" in f for f in s.flags) and not s.usable
        assert s not in sel.hypotheses.values()
    for s in both:  # on different whirls they are two separate lines
        if s not in collinear:
            assert not s.fit.rank_deficient
    assert not {"carrier_runout", "structural_flexibility"} <= set(result.recommended)
    assert display(1.5e-6, float("nan"), "m") == "1.5 ± undetermined µm"


def test_a_shaft_locked_line_under_speed_ripple_is_kept_by_the_open_search():
    """An order-18.71 line under 2 % speed ripple: re-tested as a fixed frequency (as the
    open search once did) it smears and is dropped; re-tested as found, it stands."""
    from orbitsr.diagnose.gap import _stands_out
    from orbitsr.discovery import orbit_data
    from orbitsr.library.base import Term
    from orbitsr.library.custom import fixed_frequency_term

    run = lines_run({18.71: (1.24e-6 + 0j, 0j)}, seconds=300, sigma=0.3e-6, ripple=0.02)
    kin = Kinematics.from_run(run)
    data = orbit_data(run, kin)
    locked = Term(name="18.71*theta_C", component="unexplained", parts=(), order=18.71)
    assert _stands_out(data, locked)
    assert not _stands_out(data, fixed_frequency_term(locked.frequency_hz(kin)))


def test_the_special_case_of_held_out_pairs_nests_over_them():
    lacking = {q: v for q, v in BASE_LINES.items() if q != R_P}
    runs = campaign(constant(BASE_LINES), constant(lacking), points=POINTS[:3])
    result = gap(*runs[0], heldout=runs[1:])
    doc = result.to_dict()
    assert doc["design"]["kind"] == "train / held-out"
    assert doc["answer"]["figure"] == "test"
    assert recommended_missing(doc) == ["planet_runout"]
    one = gap(*runs[0]).to_dict()  # one pair: split in time, a validation figure
    assert one["answer"]["figure"] == "validation"
    assert any("validation figure" in n for n in one["notes"])


def test_threshold_moves_a_cause_between_recommended_and_below():
    lacking = {q: v for q, v in BASE_LINES.items() if q != R_P}
    pairs = campaign(constant(BASE_LINES), constant(lacking), points=POINTS[:3])
    with pytest.raises(GapError, match="threshold"):
        gap(pairs=pairs, threshold=1.5)
    r = gap(pairs=pairs, threshold=0.5)
    p = r.probabilities["planet_runout"]
    assert "planet_runout" in r.recommended and p >= 0.5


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


def test_other_gearbox_rate_or_speed_is_refused():
    m = lines_run(BASE_LINES, seconds=40)
    with pytest.raises(GapError, match="same operating point"):
        gap(m, lines_run(BASE_LINES, rpm=22.1 * 1.02, seconds=40))
    other = lines_run(BASE_LINES, seconds=40)
    other = other.with_data(sample_rate_hz=200.0)
    with pytest.raises(GapError, match="200 Hz"):
        gap(m, other)


def test_a_campaign_at_one_operating_point_is_refused():
    pairs = campaign(constant(BASE_LINES), constant(BASE_LINES), points=((22.1, 0.0),) * 2)
    with pytest.raises(GapError, match="one operating point"):
        gap(pairs=pairs)


def test_campaign_folders_match_by_name_then_by_operating_point(tmp_path):
    from orbitsr.diagnose import match_campaign

    lacking = {q: v for q, v in BASE_LINES.items() if q != R_P}
    pairs = campaign(constant(BASE_LINES), constant(lacking), points=POINTS[:3], seconds=40)
    (tmp_path / "m").mkdir()
    (tmp_path / "s").mkdir()
    for k, (m, s) in enumerate(pairs):
        write_run(m, tmp_path / "m" / f"p{k}.h5")
        write_run(s, tmp_path / "s" / ("p0.h5" if k == 0 else f"model-{k}.h5"))
    found = match_campaign(tmp_path / "m", tmp_path / "s", open_run)
    assert sorted((Path(a.name).name, Path(b.name).name) for a, b in found) == [
        ("p0.h5", "p0.h5"),
        ("p1.h5", "model-1.h5"),
        ("p2.h5", "model-2.h5"),
    ]
    write_run(pairs[0][0].with_data(non_torque_load_kN=555.0), tmp_path / "m" / "odd.h5")
    with pytest.raises(GapError, match=r"odd\.h5 .*\+555 kN"):
        match_campaign(tmp_path / "m", tmp_path / "s", open_run)


def test_gap_cli_campaign_answer_first_and_json(tmp_path):
    lacking = {q: v for q, v in BASE_LINES.items() if q != R_P}
    pairs = campaign(constant(BASE_LINES), constant(lacking), points=POINTS[:3], seconds=40)
    args = ["gap"]
    for k, (m, s) in enumerate(pairs):
        args += [
            "--pair",
            str(write_run(m, tmp_path / f"m{k}.h5")),
            str(write_run(s, tmp_path / f"s{k}.h5")),
        ]
    out = tmp_path / "g.json"
    result = CliRunner().invoke(main, [*args, "--json", str(out)], env={"COLUMNS": "80"})
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert lines[0].startswith("Gap diagnosis") and "test figure" in lines[0]
    assert "add planet_runout" in lines[1] and "µm" in lines[1]
    assert "…" not in result.output  # nothing cut at 80 columns
    doc = json.loads(out.read_text())
    assert doc["schema"] == "orbitsr.gap/3"
    assert [m["effect"] for m in doc["answer"]["missing_effects"]] == ["planet_runout"]
    bad = CliRunner().invoke(main, ["gap"])
    assert bad.exit_code != 0 and "nothing to diagnose" in bad.output


def test_gap_report_leads_with_the_answer(tmp_path):
    from orbitsr.report import write_report

    lacking = {q: v for q, v in BASE_LINES.items() if q != R_P}
    pairs = campaign(constant(BASE_LINES), constant(lacking), points=POINTS[:3], seconds=40)
    result = gap(pairs=pairs)
    html = write_report(tmp_path, pairs[0][0], gap=result).read_text()
    section = html[html.index('<section id="gap">') :]
    assert section.index("planet_runout") < section.index("budget")
    assert "orbit gap" in section[: section.index("budget")]


@pytest.mark.slow
def test_a_cause_that_resizes_the_recommended_models_line_is_no_missing_effect(tmp_path):
    """forcegen's 5° probe offset, seed 1 (2026-12-21): the recommended model (nothing
    missing at p ≥ 0.9) holds a free sun-2p phasor that resizes the model's own 2p there,
    while in its best model elsewhere it adds to it (p 0.73). The answer listed it as a
    recommended missing effect below the threshold. A recommended cause is now described
    as it stands in the recommended model: a resize, so nothing is missing."""
    from orbitsr.diagnose import match_campaign
    from tests.independent import forcegen

    d = forcegen.make_case(tmp_path, "offset_angle_5deg", 1, 300.0, 9)
    result = gap(pairs=match_campaign(d / "measured", d / "simulated", open_run))
    doc = result.to_dict()
    assert result.recommended == []
    # every listed missing effect is at the threshold or above (there are none here)
    assert all(m["probability"] >= 0.9 for m in doc["answer"]["missing_effects"])
    spline = [
        c for c in doc["causes"] if c["recommended"] and c["effect"] == "sun_spline_coupling"
    ]
    assert spline and all(c["kind"] == "parameter_error" for c in spline)
    # the resize still corrects the orbit: the test gap shrinks (16.4 µm before)
    a = doc["answer"]
    assert a["after_m"] < 0.25 * a["before_m"]
