"""Known-answer tests of the chaingen campaign generator, read back with h5py only."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

h5py = pytest.importorskip("h5py", reason="chaingen writes HDF5 run files")
pytest.importorskip("scipy", reason="chaingen integrates the sun's float with scipy.signal")

sys.path.insert(0, str(Path(__file__).parent))
import chaingen as cg  # noqa: E402

SECONDS, POINTS = 20.0, 3
UNITS = {
    "sun/y": {"m", "um", "mm"},
    "sun/z": {"m", "um", "mm"},
    "speed/main_shaft": {"rpm", "rad/s", "Hz"},
    "time": {"s"},
    "loads/torque": {"N·m", "kN·m"},
    "loads/bending_y": {"N·m", "kN·m"},
    "loads/bending_z": {"N·m", "kN·m"},
    "planet_bearing/tangential": {"N", "kN", "microstrain"},
}
TO_SI = {
    "m": 1.0,
    "um": 1e-6,
    "mm": 1e-3,
    "N·m": 1.0,
    "kN·m": 1e3,
    "N": 1.0,
    "kN": 1e3,
    "rpm": 1.0,
    "s": 1.0,
}


@pytest.fixture(scope="module")
def suite(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("chaingen")
    return {d.name.rsplit("_s", 1)[0]: d for d in cg.make_suite(out, 1, SECONDS, POINTS)}


def _read(path: Path) -> dict:
    with h5py.File(path, "r") as h:

        def si(name):
            ds = h[name]
            return ds[()].astype(float) * TO_SI[ds.attrs["units"]]

        return {
            "w_um": (si("sun/y") + 1j * si("sun/z")) * 1e6,
            "rpm": si("speed/main_shaft"),
            "torque": si("loads/torque"),
            "f": si("planet_bearing/tangential"),
            "fs": float(h.attrs["sample_rate_hz"]),
        }


def _rms(w: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.abs(w) ** 2)))


def _theta(rpm: np.ndarray, fs: float) -> np.ndarray:
    """Carrier angle as run-format.md defines it: integral of the speed from t = 0."""
    om = rpm * 2 * np.pi / 60
    return np.concatenate(([0.0], np.cumsum(0.5 * (om[1:] + om[:-1]) / fs)))


def _truth(d: Path) -> dict:
    return json.loads((d / "truth.json").read_text())


def test_case_list_covers_every_kind_of_the_contract():
    kinds = [cg.case_kind(c) for c in cg.CASES]
    assert sorted(c[len("missing_") :] for c in cg.CASES if c.startswith("missing_")) == sorted(
        cg.EFFECTS
    )
    assert kinds.count("parameter_error") >= 2
    assert kinds.count("out_of_catalogue") >= 4
    for k in ("offset_only", "spurious_only", "control"):
        assert kinds.count(k) == 1
    assert len(cg.CASES) == 19


@pytest.mark.parametrize("points", [2, 3, 9, 12])
def test_plan_has_two_torques_two_loads_two_speeds(points):
    ops = cg.plan(points)
    assert len(ops) == points
    assert len({o["torque_kNm"] for o in ops}) >= 2
    assert len({o["non_torque_load_kN"] for o in ops}) >= 2
    assert len({o["carrier_rpm"] for o in ops}) >= 2
    assert len({(o["torque_kNm"], o["non_torque_load_kN"]) for o in ops}) == points
    assert all(14.7 <= o["carrier_rpm"] <= 22.1 for o in ops)


def test_plan_refuses_a_single_point():
    with pytest.raises(ValueError, match="points"):
        cg.plan(1)


def test_every_file_obeys_the_run_format(suite):
    n = int(SECONDS * cg.FS)
    for d in suite.values():
        for side in ("measured", "simulated"):
            files = sorted((d / side).glob("p*.h5"))
            assert [f.name for f in files] == sorted(f"p{k}.h5" for k in range(POINTS))
            for f in files:
                with h5py.File(f, "r") as h:
                    assert h.attrs["format"] == "orbitsr-run"
                    assert int(h.attrs["format_version"]) == 1
                    assert float(h.attrs["sample_rate_hz"]) == 100.0
                    assert h.attrs["source"] == side
                    g = h["gearbox"].attrs
                    assert (g["ring_teeth"], g["planet_teeth"], g["sun_teeth"]) == (99, 39, 21)
                    assert g["ring_teeth"] == g["sun_teeth"] + 2 * g["planet_teeth"]
                    assert g["n_planets"] == 3 and g["pressure_angle_deg"] == 20.0
                    assert list(g["planet_angles_deg"]) == [0.0, 120.0, 240.0]
                    assert h["sun"].attrs["frame"] == "carrier"
                    assert h["loads"].attrs["bending_frame"] == "rotating"
                    for name, allowed in UNITS.items():
                        ds = h[name]
                        assert ds.attrs["units"] in allowed, (f, name)
                        assert np.all(np.isfinite(ds[()])), (f, name)
                        assert ds.shape[0] == n, (f, name)
                    assert h["planet_bearing/tangential"].shape == (n, 3, 2, 2)
                    t = h["time"][()]
                    np.testing.assert_allclose(np.diff(t), 1 / cg.FS, rtol=1e-6)
                    assert t[0] == 0.0


def test_truth_has_the_contract_keys_and_one_value_per_point(suite):
    keys = {
        "generator",
        "case",
        "kind",
        "withheld",
        "catalogued",
        "mis_sized",
        "offset_rad",
        "points",
        "withheld_rms_um",
        "model_form_rms_um",
        "noise_rms_um",
        "description",
    }
    for case, d in suite.items():
        t = _truth(d)
        assert keys <= set(t)
        assert t["generator"] == "chaingen" and t["case"] == case
        assert t["kind"] == cg.case_kind(case)
        assert len(t["points"]) == len(t["withheld_rms_um"]) == len(t["model_form_rms_um"])
        assert [p["file"] for p in t["points"]] == [f"p{k}.h5" for k in range(POINTS)]
        if t["kind"] == "missing_effect":
            assert t["withheld"] in cg.EFFECTS and t["catalogued"] is True
        elif t["kind"] == "out_of_catalogue":
            assert t["withheld"] in cg.OOC and t["catalogued"] is False
        else:
            assert t["withheld"] is None
            assert t["withheld_rms_um"] == [0.0] * POINTS
        if t["kind"] == "parameter_error":
            assert t["mis_sized"]["factor"] in (1.4, 0.5)
        if t["kind"] == "offset_only":
            assert np.deg2rad(3) <= abs(t["offset_rad"]) <= np.deg2rad(6)
        else:
            assert t["offset_rad"] == 0.0


def test_root_attributes_state_the_operating_point(suite):
    t = _truth(suite["control"])
    for k, p in enumerate(t["points"]):
        with h5py.File(suite["control"] / "measured" / p["file"], "r") as h:
            assert h.attrs["non_torque_load_kN"] == p["non_torque_load_kN"]
        r = _read(suite["control"] / "measured" / p["file"])
        assert np.mean(r["rpm"]) == pytest.approx(p["carrier_rpm"], rel=0.01), k
        assert np.mean(r["torque"]) == pytest.approx(p["torque_kNm"] * 1e3, rel=0.01), k


def test_measured_side_is_the_same_rig_in_every_catalogue_case(suite):
    a = _read(suite["control"] / "measured" / "p2.h5")
    for case in ("missing_gravity", "offset_only", "param_planet_runout_x0.5"):
        b = _read(suite[case] / "measured" / "p2.h5")
        np.testing.assert_array_equal(a["w_um"], b["w_um"])


@pytest.mark.parametrize("effect", cg.EFFECTS)
def test_withheld_effect_is_absent_from_the_model_at_its_stated_size(suite, effect):
    """sim(control) - sim(missing) is the model's version of the effect: the rig's at the
    stated RMS, within the model-form size errors (2.5 % sigma, law differences)."""
    d = suite[f"missing_{effect}"]
    t = _truth(d)
    for k, p in enumerate(t["points"]):
        full = _read(suite["control"] / "simulated" / p["file"])["w_um"]
        miss = _read(d / "simulated" / p["file"])["w_um"]
        assert _rms(full - miss) == pytest.approx(t["withheld_rms_um"][k], rel=0.12), k
        meas = _read(d / "measured" / p["file"])["w_um"]
        expect = np.sqrt(
            t["withheld_rms_um"][k] ** 2
            + t["model_form_rms_um"][k] ** 2
            + t["noise_rms_per_point_um"][k] ** 2
        )
        assert _rms(meas - miss) == pytest.approx(expect, rel=0.15), k


def test_control_difference_equals_model_form_and_noise(suite):
    t = _truth(suite["control"])
    for k, p in enumerate(t["points"]):
        d = (
            _read(suite["control"] / "measured" / p["file"])["w_um"]
            - _read(suite["control"] / "simulated" / p["file"])["w_um"]
        )
        expect = np.hypot(t["model_form_rms_um"][k], t["noise_rms_per_point_um"][k])
        # 20 s records: the 1/f noise is not yet orthogonal to the 1p model-form lines
        assert _rms(d) == pytest.approx(expect, rel=0.1), k


def test_each_catalogued_gap_stands_clearly_above_the_model_form(suite):
    for case, d in suite.items():
        t = _truth(d)
        if t["kind"] == "missing_effect":
            ratio = np.array(t["withheld_rms_um"]) / np.array(t["model_form_rms_um"])
            assert ratio.min() > 2.0, case


def test_sizes_are_realistic(suite):
    t = _truth(suite["control"])
    assert 0.1 <= t["noise_rms_um"] <= 1.0
    for p in t["points"]:
        r = _read(suite["control"] / "measured" / p["file"])
        assert 1.0 < _rms(r["w_um"]) < 100.0
        ripple = np.max(np.abs(r["rpm"] / np.mean(r["rpm"]) - 1))
        assert 0.005 < ripple < 0.03


def test_planet_position_error_load_excess_falls_as_one_over_torque(suite):
    """K_gamma of the pin-error planet is a + b / T with b = (K_gamma - 1 at rated) x 360 kN m
    (the excess dF is fixed in N); a = 1 up to the gauges' 2 % calibration.  The model that
    lacks the error shares the load equally."""
    d = suite["missing_planet_position_error"]
    t = _truth(d)
    j = "ABC".index(t["pin_error_planet"])
    kg, inv_t = [], []
    for p in t["points"]:
        r = _read(d / "measured" / p["file"])
        th = _theta(r["rpm"], r["fs"])
        whole = th < 2 * np.pi * np.floor(th[-1] / (2 * np.pi))  # whole revolutions: no 1p bias
        f = r["f"][whole].mean(axis=0).sum(axis=(1, 2))
        kg.append(3 * f[j] / f.sum())
        inv_t.append(1 / p["torque_kNm"])
        fs = _read(d / "simulated" / p["file"])["f"].mean(axis=0).sum(axis=(1, 2))
        assert 3 * fs[j] / fs.sum() == pytest.approx(1.0, abs=0.01)
    b, a = np.polyfit(inv_t, kg, 1)
    assert b == pytest.approx(t["pin_error_kgamma_minus_1_at_rated"] * 360, rel=0.08)
    assert a == pytest.approx(1.0, abs=0.04)


def test_upwind_rows_carry_about_30_percent_more_at_rated(suite):
    t = _truth(suite["control"])
    k = max(range(POINTS), key=lambda i: t["points"][i]["torque_kNm"])
    f = _read(suite["control"] / "measured" / t["points"][k]["file"])["f"].mean(axis=0)
    rows = f.sum(axis=(0, 2))
    assert rows[0] / rows[1] == pytest.approx(0.565 / 0.435, rel=0.03)


def test_offset_turns_the_backward_1p_line_by_minus_the_offset(suite):
    """The backward 1p line (housing-fixed vectors) of the offset model lags by the offset,
    the angle taken from the file's speed as run-format.md defines it."""
    t = _truth(suite["offset_only"])
    p = t["points"][0]["file"]
    a = _read(suite["control"] / "simulated" / p)
    b = _read(suite["offset_only"] / "simulated" / p)
    th = _theta(a["rpm"], a["fs"])
    pa, pb = np.mean(a["w_um"] * np.exp(1j * th)), np.mean(b["w_um"] * np.exp(1j * th))
    assert np.angle(pb / pa) == pytest.approx(-t["offset_rad"], abs=0.01)


def test_spurious_model_rings_at_4p_where_the_rig_is_quiet(suite):
    t = _truth(suite["spurious_only"])
    p = t["points"][0]["file"]
    s = _read(suite["spurious_only"] / "simulated" / p)
    m = _read(suite["spurious_only"] / "measured" / p)
    th = _theta(s["rpm"], s["fs"])
    line = abs(np.mean(s["w_um"] * np.exp(-4j * th)))
    assert line > 2.0
    assert abs(np.mean(m["w_um"] * np.exp(-4j * th))) < 0.25 * line


def test_generation_is_deterministic_by_seed(tmp_path):
    a = cg.make_case(tmp_path / "a", "ooc_housing_mode_19hz", 3, seconds=5, points=2)
    b = cg.make_case(tmp_path / "b", "ooc_housing_mode_19hz", 3, seconds=5, points=2)
    c = cg.make_case(tmp_path / "c", "ooc_housing_mode_19hz", 4, seconds=5, points=2)
    for side in ("measured", "simulated"):
        ra, rb = _read(a / side / "p1.h5"), _read(b / side / "p1.h5")
        rc = _read(c / side / "p1.h5")
        np.testing.assert_array_equal(ra["w_um"], rb["w_um"])
        np.testing.assert_array_equal(ra["f"], rb["f"])
        assert not np.allclose(ra["w_um"], rc["w_um"])
    assert (a / "truth.json").read_text() == (b / "truth.json").read_text()


def test_out_of_catalogue_lines_sit_off_every_catalogued_line():
    cat = cg.catalogued_orders()
    for name in cg.OOC:
        for op in cg.plan(9):
            rpm = op["carrier_rpm"]
            orders, hz = cg.ooc_lines(name, rpm)
            for o in orders:
                assert np.min(np.abs(cat - o)) > 0.2, (name, o)
            f1 = rpm / 60
            for f in hz:  # fixed lines vs shaft lines smeared by a 3 % speed ripple
                gap = np.min(np.abs(cat * f1 - f) - 0.03 * cat * f1)
                assert gap > 0.3, (name, f, rpm)


def test_out_of_catalogue_effect_is_in_measured_minus_simulated(suite):
    for name in cg.OOC:
        d = suite[f"ooc_{name}"]
        t = _truth(d)
        ctrl = _truth(suite["control"])
        for k, p in enumerate(t["points"]):
            diff = (
                _read(d / "measured" / p["file"])["w_um"]
                - _read(d / "simulated" / p["file"])["w_um"]
            )
            expect = np.sqrt(
                t["withheld_rms_um"][k] ** 2
                + ctrl["model_form_rms_um"][k] ** 2
                + t["noise_rms_per_point_um"][k] ** 2
            )
            assert _rms(diff) == pytest.approx(expect, rel=0.1), (name, k)


def test_float_response_is_unity_static_and_1_over_2zeta_at_resonance():
    dyn = {"fy": 2.0, "fz": 2.0, "zy": 0.05, "zz": 0.05, "cross": 0.0, "coriolis": False}
    t = np.arange(6000) / cg.FS
    x = cg.float_response(np.full(t.size, 5 + 2j), dyn, 1.0, 20.0)
    assert x[-1] == pytest.approx(5 + 2j, abs=1e-9)
    x = cg.float_response(np.cos(2 * np.pi * 2.0 * t) + 0j, dyn, 1.0, 20.0)
    tail = slice(3000, None)
    ph = np.mean(x[tail].real * np.exp(-2j * np.pi * 2.0 * t[tail])) * 2
    assert abs(ph) == pytest.approx(1 / (2 * 0.05), rel=0.01)
    assert np.angle(ph) == pytest.approx(-np.pi / 2, abs=0.02)
    assert np.max(np.abs(x[tail].imag)) < 1e-9  # no cross term, no Coriolis: z stays still


def test_float_mode_sits_between_2p_and_mesh(suite):
    t = _truth(suite["control"])
    for p, (fy, fz) in zip(t["points"], t["float_mode_hz_rig"], strict=True):
        f1 = p["carrier_rpm"] / 60
        assert 2 * f1 < fy < fz < 99 * f1


def test_cli_writes_a_suite(tmp_path):
    assert cg.main(["--out", str(tmp_path), "--seconds", "2", "--points", "2"]) == 0
    assert len(list(tmp_path.glob("*/truth.json"))) == len(cg.CASES)
