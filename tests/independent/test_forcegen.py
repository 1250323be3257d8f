"""Known-answer tests of the forcegen campaign generator, reading its files with h5py only.

The generator is judged against run-format.md (the contract other tools read), against
the answers its physics must give (the withheld line present on the rig and absent in the
model at the RMS truth.json states, the pinhole load excess ∝ 1/torque, the GRC's 30 %
upwind row excess, the angle offset at the mesh order), and against determinism by seed.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import h5py
import numpy as np
import pytest

from tests.independent import forcegen as fg

REQUIRED_TRUTH = {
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


def _read(path: Path) -> dict[str, np.ndarray]:
    with h5py.File(path, "r") as h:
        out = {
            k: h[k][()]
            for k in (
                "sun/y",
                "sun/z",
                "speed/main_shaft",
                "time",
                "loads/torque",
                "planet_bearing/tangential",
            )
        }
    return out


def _theta(rpm: np.ndarray, fs: float) -> np.ndarray:
    """Carrier angle: the trapezoidal integral of the written speed from t = 0 (run-format)."""
    om = rpm * 2.0 * math.pi / 60.0
    return np.concatenate(([0.0], np.cumsum(0.5 * (om[1:] + om[:-1]) / fs)))


def _line(sig: np.ndarray, theta: np.ndarray, order: float, others: tuple[float, ...]) -> complex:
    """Complex amplitude of ``sig`` at a carrier ``order``, fitted jointly with ``others``."""
    orders = (order, *others)
    cols = [np.ones_like(theta)]
    for o in orders:
        cols += [np.cos(o * theta), np.sin(o * theta)]
    coef = np.linalg.lstsq(np.stack(cols, axis=1), sig, rcond=None)[0]
    return complex(coef[1], -coef[2])  # a·cos + b·sin = Re((a − ib)·e^{iθ})


ORDERS = (
    1.0,
    2.0,
    2 * fg.RATIO,
    fg.RING / fg.PLANET,
    float(fg.RING),
    0.56 * fg.RING / fg.PLANET,
    3.0 * fg.RING / fg.SUN,
    17.86,
    4.0,
    6.0,
)


@pytest.fixture(scope="module")
def control(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return fg.make_case(tmp_path_factory.mktemp("fg"), "control", seed=3, seconds=60.0, points=2)


def test_case_list_covers_every_kind_and_catalogue_name() -> None:
    kinds = {fg._case_setup(c)["kind"] for c in fg.CASES}
    assert kinds == {
        "missing_effect",
        "parameter_error",
        "offset_only",
        "spurious_only",
        "control",
        "out_of_catalogue",
    }
    withheld = {fg._case_setup(c)["withheld"] for c in fg.CASES if c.startswith("missing_")}
    assert withheld == set(fg.CATALOGUE)
    assert len(fg.CATALOGUE) == 10
    assert sum(c.startswith("ooc_") for c in fg.CASES) == 5
    assert sum(c.startswith("param_") for c in fg.CASES) == 2


def test_plan_has_two_torques_loads_and_speeds_from_two_points() -> None:
    for n in (2, 9, 12):
        pts = fg.plan(n)
        assert len(pts) == n
        assert len({p.torque_knm for p in pts}) >= 2
        assert len({p.load_kn for p in pts}) >= 2
        assert len({p.rpm for p in pts}) >= 2
    assert [(p.torque_knm, p.load_kn, p.rpm) for p in fg.plan(2)] == [
        (120.0, -200.0, 14.7),
        (325.0, 200.0, 22.1),
    ]
    with pytest.raises(ValueError, match="points"):
        fg.plan(1)


def test_files_obey_run_format(control: Path) -> None:
    for side in ("measured", "simulated"):
        names = sorted(p.name for p in (control / side).iterdir())
        assert names == ["p0.h5", "p1.h5"]
        with h5py.File(control / side / "p0.h5", "r") as h:
            assert h.attrs["format"] == "orbitsr-run"
            assert int(h.attrs["format_version"]) == 1
            fs = float(h.attrs["sample_rate_hz"])
            assert fs == 100.0
            assert h.attrs["source"] == side
            assert float(h.attrs["non_torque_load_kN"]) == -200.0
            gb = h["gearbox"].attrs
            assert (int(gb["ring_teeth"]), int(gb["planet_teeth"]), int(gb["sun_teeth"])) == (
                99,
                39,
                21,
            )
            assert int(gb["ring_teeth"]) == int(gb["sun_teeth"]) + 2 * int(gb["planet_teeth"])
            assert int(gb["n_planets"]) == 3
            assert float(gb["pressure_angle_deg"]) == 20.0
            np.testing.assert_allclose(gb["planet_angles_deg"], [0.0, 120.0, 240.0])
            assert [x.decode() if isinstance(x, bytes) else x for x in gb["planet_names"]] == [
                "A",
                "B",
                "C",
            ]
            assert h["sun"].attrs["frame"] == "carrier"
            assert h["loads"].attrs["bending_frame"] == "rotating"
            units = {
                "sun/y": "m",
                "sun/z": "m",
                "speed/main_shaft": "rpm",
                "time": "s",
                "loads/torque": "N·m",
                "loads/bending_y": "N·m",
                "loads/bending_z": "N·m",
                "planet_bearing/tangential": "N",
            }
            for key, unit in units.items():
                assert h[key].attrs["units"] == unit, key
                assert np.all(np.isfinite(h[key][()])), key
            n = h["sun/y"].shape[0]
            assert n == 6000
            for key in ("sun/z", "speed/main_shaft", "time", "loads/torque", "loads/bending_y"):
                assert h[key].shape == (n,), key
            assert h["planet_bearing/tangential"].shape == (n, 3, 2, 2)
            t = h["time"][()]
            np.testing.assert_allclose(t, np.arange(n) / fs, rtol=0, atol=1e-12)
            rpm = h["speed/main_shaft"][()]
            assert 14.0 < rpm.mean() < 15.4  # 14.7 rpm at 120 kN·m
            assert 0.8 < float(np.median(np.abs(h["sun/y"][()]))) * 1e6 < 100.0  # µm-sized


def test_truth_has_the_contract_keys(control: Path) -> None:
    tr = json.loads((control / "truth.json").read_text())
    assert tr.keys() >= REQUIRED_TRUTH
    assert (tr["generator"], tr["case"], tr["kind"]) == ("forcegen", "control", "control")
    assert tr["withheld"] is None and tr["mis_sized"] is None and tr["offset_rad"] == 0.0
    assert tr["catalogued"] is True
    assert [p["file"] for p in tr["points"]] == ["p0.h5", "p1.h5"]
    assert tr["points"][1] == {
        "file": "p1.h5",
        "torque_kNm": 325.0,
        "non_torque_load_kN": 200.0,
        "carrier_rpm": 22.1,
    }
    assert tr["withheld_rms_um"] == [0.0, 0.0]
    assert tr["noise_rms_um"] == pytest.approx(math.sqrt(0.5**2 + 0.3**2))


def test_control_difference_is_model_form_plus_noise(control: Path) -> None:
    tr = json.loads((control / "truth.json").read_text())
    for j, name in enumerate(("p0.h5", "p1.h5")):
        m, s = _read(control / "measured" / name), _read(control / "simulated" / name)
        got = fg.rms(m["sun/y"] - s["sun/y"], m["sun/z"] - s["sun/z"])
        want = math.hypot(tr["model_form_rms_um"][j], tr["noise_rms_um"])
        assert got == pytest.approx(want, rel=0.12)
        assert 0.3 < tr["model_form_rms_um"][j] < 2.5  # ordinary errors, not a cause


def test_withheld_spline_line_present_on_rig_absent_in_model(tmp_path: Path) -> None:
    d = fg.make_case(tmp_path, "missing_sun_spline_coupling", seed=1, seconds=60.0, points=2)
    tr = json.loads((d / "truth.json").read_text())
    assert tr["withheld"] == "sun_spline_coupling" and tr["kind"] == "missing_effect"
    for j, name in enumerate(("p0.h5", "p1.h5")):
        amps = {}
        for side in ("measured", "simulated"):
            r = _read(d / side / name)
            th = _theta(r["speed/main_shaft"], 100.0)
            others = tuple(o for o in ORDERS if o != 2 * fg.RATIO)
            ay = _line(r["sun/y"], th, 2 * fg.RATIO, others)
            az = _line(r["sun/z"], th, 2 * fg.RATIO, others)
            amps[side] = math.sqrt((abs(ay) ** 2 + abs(az) ** 2) / 4.0) * 1e6  # RMS, µm
        assert amps["measured"] == pytest.approx(tr["withheld_rms_um"][j], rel=0.1)
        assert amps["simulated"] < 0.05 * amps["measured"]
        assert tr["withheld_rms_um"][j] > 2.0 * tr["model_form_rms_um"][j]


def test_pinhole_excess_is_inverse_in_torque_and_absent_in_model(tmp_path: Path) -> None:
    d = fg.make_case(tmp_path, "missing_planet_position_error", seed=0, seconds=30.0, points=2)
    excess = {}
    for side in ("measured", "simulated"):
        vals = []
        for name, torque in (("p0.h5", 120.0), ("p1.h5", 325.0)):
            load = _read(d / side / name)["planet_bearing/tangential"].sum(axis=(2, 3)).mean(0)
            vals.append((load[2] / load.mean() - 1.0, torque))  # planet C's Kγ − 1 (eq. 6)
        excess[side] = vals
    (lo, t_lo), (hi, t_hi) = excess["measured"]
    (lo_s, _), (hi_s, _) = excess["simulated"]
    assert lo - lo_s > 0.03 and hi - hi_s > 0.01
    # a constant excess force on C: Kγ_C − 1 ∝ 1/T (the model's own Kγ is the baseline)
    assert (lo - lo_s) * t_lo == pytest.approx((hi - hi_s) * t_hi, rel=0.15)
    assert abs(lo_s) < 0.3 * (lo - lo_s) and abs(hi_s) < 0.3 * (hi - hi_s)


def test_rows_split_thirty_percent_upwind_at_rated_and_equal_without(tmp_path: Path) -> None:
    d = fg.make_case(tmp_path, "missing_row_load_asymmetry", seed=2, seconds=30.0, points=2)
    for side, want in (("measured", 1.30), ("simulated", 1.0)):
        tang = _read(d / side / "p1.h5")["planet_bearing/tangential"]  # 325 kN·m
        ratio = tang[:, :, 0, :].sum() / tang[:, :, 1, :].sum()
        assert ratio == pytest.approx(want, abs=0.02)


def test_offset_moves_the_mesh_line_by_99_times_the_offset(tmp_path: Path) -> None:
    d = fg.make_case(tmp_path, "offset_angle_5deg", seed=4, seconds=60.0, points=2)
    tr = json.loads((d / "truth.json").read_text())
    assert tr["offset_rad"] == pytest.approx(math.radians(5.0))
    m, s = _read(d / "measured" / "p1.h5"), _read(d / "simulated" / "p1.h5")
    th = _theta(m["speed/main_shaft"], 100.0)
    others = tuple(o for o in ORDERS if o != fg.RING)
    shift = np.angle(
        _line(s["sun/y"], th, fg.RING, others) / _line(m["sun/y"], th, fg.RING, others)
    )
    want = (fg.RING * tr["offset_rad"] + math.pi) % (2 * math.pi) - math.pi
    assert abs((shift - want + math.pi) % (2 * math.pi) - math.pi) < 0.25


def test_out_of_catalogue_line_sits_off_the_catalogue(tmp_path: Path) -> None:
    d = fg.make_case(tmp_path, "ooc_probe_target_three_lobe", seed=0, seconds=60.0, points=2)
    tr = json.loads((d / "truth.json").read_text())
    assert tr["catalogued"] is False and tr["withheld"] == "probe_target_three_lobe"
    order = 3.0 * fg.RING / fg.SUN
    catalogue_orders = set(tr["line_orders"].values())
    assert all(abs(order - o) > 0.5 for o in catalogue_orders)
    m, s = _read(d / "measured" / "p0.h5"), _read(d / "simulated" / "p0.h5")
    th = _theta(m["speed/main_shaft"], 100.0)
    others = tuple(o for o in ORDERS if o != order)
    dy = _line(m["sun/y"] - s["sun/y"], th, order, others)
    dz = _line(m["sun/z"] - s["sun/z"], th, order, others)
    assert math.sqrt((abs(dy) ** 2 + abs(dz) ** 2) / 4.0) * 1e6 == pytest.approx(
        tr["withheld_rms_um"][0], rel=0.1
    )


def test_speed_ripples_by_one_to_three_percent(control: Path) -> None:
    rpm = _read(control / "measured" / "p1.h5")["speed/main_shaft"]
    dev = np.abs(rpm / rpm.mean() - 1.0).max()
    assert 0.003 < dev < 0.035


def test_same_seed_same_files_other_seed_other_files(tmp_path: Path) -> None:
    a = fg.make_case(tmp_path / "a", "missing_gravity", seed=5, seconds=5.0, points=2)
    b = fg.make_case(tmp_path / "b", "missing_gravity", seed=5, seconds=5.0, points=2)
    c = fg.make_case(tmp_path / "c", "missing_gravity", seed=6, seconds=5.0, points=2)
    for side in ("measured", "simulated"):
        ra, rb, rc = (_read(x / side / "p1.h5") for x in (a, b, c))
        for key in ra:
            np.testing.assert_array_equal(ra[key], rb[key])
        assert not np.array_equal(ra["sun/y"], rc["sun/y"])
    assert (a / "truth.json").read_text() == (b / "truth.json").read_text()


def test_unknown_case_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="missing_gravity"):
        fg.make_case(tmp_path, "missing_gravitas", seed=0, seconds=1.0, points=2)


def test_model_form_errors_stay_ordinary() -> None:
    """Per effect: size within ±6 %, phase within ±0.05 rad (the contract allows 10–15 %, 0.1)."""
    for seed in range(20):
        rng = np.random.default_rng(seed)
        rig = fg.draw_rig(rng)
        sim = fg.model_form(rig, rng)
        for name in ("cr_amp", "g_sag", "sf_amp", "gc_k", "sp_f0", "pin_err", "row_a1"):
            assert 0.94 <= getattr(sim, name) / getattr(rig, name) <= 1.06, name
        for name in ("cr_phase", "sf_phase", "gc_chi", "sp_psi0", "k_phase", "row_phase"):
            assert abs(getattr(sim, name) - getattr(rig, name)) <= 0.05 + 1e-12, name
        for a, b in zip(sim.pr_amp + sim.te_amp, rig.pr_amp + rig.te_amp, strict=True):
            assert 0.94 <= a / b <= 1.06
        assert 0.96 <= sim.k0 / rig.k0 <= 1.04
        assert sim.ooc == rig.ooc  # the model never holds an out-of-catalogue effect


@pytest.mark.slow
def test_every_withheld_catalogued_effect_stands_clear_of_model_form(tmp_path: Path) -> None:
    for effect in fg.CATALOGUE:
        d = fg.make_case(tmp_path, f"missing_{effect}", seed=0, seconds=20.0, points=9)
        tr = json.loads((d / "truth.json").read_text())
        assert tr["campaign_ratio"] > 2.5, (effect, tr["campaign_ratio"])
        assert max(tr["model_form_rms_um"]) < 2.5, effect
