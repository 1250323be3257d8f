"""Every rule of shared/run-format.md, one test each, on files written by h5py directly.

A refusal test asserts that the message names the file, the HDF5 path and the
rule, so it fails if the rule were not enforced or the message lost its
address.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import h5py
import numpy as np
import pytest

from orbitsr import RunFileError, open_run
from orbitsr.io import write_run
from tests.conftest import RPM, known_run


def check_refused(path: Path, *fragments: str) -> str:
    with pytest.raises(RunFileError) as info:
        open_run(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: "), msg
    for fragment in fragments:
        assert fragment in msg, f"{fragment!r} not in {msg!r}"
    return msg


# -- what the contract allows ----------------------------------------------


def test_minimal_file_loads_with_contract_defaults(raw_run_file):
    run = open_run(raw_run_file())
    assert run.n_samples == 200
    assert run.sample_rate_hz == 100.0
    assert run.gearbox.planet_angles_deg == (0.0, 120.0, 240.0)  # Eq. 3
    assert run.gearbox.planet_names == ("A", "B", "C")
    assert run.sun_frame == "carrier"
    assert run.source is None and run.test_case is None
    # rpm is the default unit of speed; stored as rad/s
    np.testing.assert_allclose(run.carrier_speed, 22.1 * RPM)
    assert run.units["/speed/main_shaft"] == "rad/s"
    assert run.units["/sun/y"] == "m"


def test_round_trip_through_writer_keeps_every_value(tmp_path):
    original = known_run()
    path = write_run(original, tmp_path / "run.h5")
    back = open_run(path)
    assert back.gearbox == original.gearbox
    assert set(back.data) == set(original.data)
    for channel, values in original.data.items():
        np.testing.assert_array_equal(back[channel], values)
    for attr in ("sample_rate_hz", "source", "test_case", "non_torque_load_kN", "sun_frame"):
        assert getattr(back, attr) == getattr(original, attr)
    assert back.time_offset_s == 1000.0


@pytest.mark.parametrize(
    ("units", "factor"), [(None, 1.0), ("m", 1.0), ("mm", 1e-3), ("um", 1e-6)]
)
def test_displacement_units_convert_to_metres(raw_run_file, units, factor):
    def mutate(f):
        del f["sun/y"]
        f["sun/y"] = np.full(200, 7.0)
        if units:
            f["sun/y"].attrs["units"] = units

    run = open_run(raw_run_file(mutate))
    np.testing.assert_allclose(run.sun_y, 7.0 * factor)


@pytest.mark.parametrize(
    ("units", "value", "rad_s"),
    [("rpm", 22.1, 22.1 * RPM), ("rad/s", 2.3, 2.3), ("Hz", 0.5, math.pi)],
)
def test_speed_units_convert_to_rad_per_s(raw_run_file, units, value, rad_s):
    def mutate(f):
        f["speed/main_shaft"][...] = value
        f["speed/main_shaft"].attrs["units"] = units

    run = open_run(raw_run_file(mutate))
    np.testing.assert_allclose(run.carrier_speed, rad_s)


def test_scalar_speed_means_constant_speed(raw_run_file):
    def mutate(f):
        del f["speed/main_shaft"]
        f["speed/main_shaft"] = 22.1

    run = open_run(raw_run_file(mutate))
    assert run.constant_speed
    assert run.carrier_speed.shape == (200,)
    np.testing.assert_allclose(run.carrier_speed, 22.1 * RPM)


@pytest.mark.parametrize(("units", "factor"), [(None, 1.0), ("N", 1.0), ("kN", 1e3)])
def test_bearing_loads_convert_to_newtons(raw_run_file, units, factor):
    def mutate(f):
        f["planet_bearing/tangential"] = np.full((200, 3, 2, 6), 4.0)
        if units:
            f["planet_bearing/tangential"].attrs["units"] = units

    run = open_run(raw_run_file(mutate))
    np.testing.assert_allclose(run["/planet_bearing/tangential"], 4.0 * factor)
    assert run.units["/planet_bearing/tangential"] == "N"


def test_bearing_microstrain_is_kept_as_microstrain(raw_run_file):
    def mutate(f):
        f["planet_bearing/tangential"] = np.full((200, 3, 2, 6), 120.0)
        f["planet_bearing/tangential"].attrs["units"] = "microstrain"

    run = open_run(raw_run_file(mutate))
    np.testing.assert_allclose(run["/planet_bearing/tangential"], 120.0)
    assert run.units["/planet_bearing/tangential"] == "microstrain"


def test_strings_as_fixed_length_bytes_or_variable_utf8(raw_run_file):
    def mutate(f):
        f.attrs["format"] = np.bytes_(b"orbitsr-run")  # fixed-length
        f.attrs["test_case"] = "rated torque, +200 kN"  # variable-length UTF-8
        f.attrs["description"] = "Prüfstand, 22.1 U/min"
        f.attrs["source"] = np.bytes_(b"measured")
        f["gearbox"].attrs["planet_names"] = np.array([b"A", b"B", b"C"], dtype="S1")
        f["sun"].attrs["frame"] = np.bytes_(b"fixed")

    run = open_run(raw_run_file(mutate))
    assert run.test_case == "rated torque, +200 kN"
    assert run.description == "Prüfstand, 22.1 U/min"
    assert run.source == "measured"
    assert run.gearbox.planet_names == ("A", "B", "C")
    assert run.sun_frame == "fixed"


def test_optional_gearbox_attributes_are_used(raw_run_file):
    def mutate(f):
        f["gearbox"].attrs["planet_angles_deg"] = [0.0, 121.0, 240.5]
        f["gearbox"].attrs["planet_names"] = ["P1", "P2", "P3"]

    gb = open_run(raw_run_file(mutate)).gearbox
    assert gb.planet_angles_deg == (0.0, 121.0, 240.5)
    assert gb.planet_names == ("P1", "P2", "P3")


def test_optional_channels_and_root_attributes_load(raw_run_file):
    def mutate(f):
        f["speed/sun"] = np.full(200, 126.3)
        for key in ("torque", "bending_y", "bending_z"):
            f[f"loads/{key}"] = np.full(200, 1.5e5)
        f.attrs["non_torque_load_kN"] = -200.0

    run = open_run(raw_run_file(mutate))
    np.testing.assert_allclose(run["/speed/sun"], 126.3 * RPM)
    np.testing.assert_allclose(run["/loads/bending_z"], 1.5e5)
    assert run.non_torque_load_kN == -200.0


def test_anything_not_in_the_contract_is_ignored(raw_run_file):
    def mutate(f):
        f.attrs["operator"] = "night shift"
        f["truth/json"] = np.arange(3)
        f["sun/x"] = np.zeros(5)  # not a contract channel: ignored, any length
        f["extra/deep/thing"] = "text"
        f["sun/y"].attrs["calibration"] = 1.01

    run = open_run(raw_run_file(mutate))
    assert "/sun/x" not in run
    assert run.n_samples == 200


def test_nan_dropouts_are_kept_and_counted(raw_run_file):
    def mutate(f):
        y = f["sun/y"][...]
        y[[3, 4, 50]] = np.nan
        f["sun/y"][...] = y

    run = open_run(raw_run_file(mutate))
    assert run.dropout_counts["/sun/y"] == 3
    assert run.dropout_counts["/sun/z"] == 0
    assert np.flatnonzero(run.dropouts["/sun/y"]).tolist() == [3, 4, 50]
    assert np.isnan(run.sun_y[[3, 4, 50]]).all()


def test_time_consistent_with_rate_is_accepted_and_offset_kept(raw_run_file):
    def mutate(f):
        f["time"] = 1.7e3 + np.arange(200) / 100.0

    run = open_run(raw_run_file(mutate))
    assert run.time_offset_s == pytest.approx(1.7e3)
    assert run.time[0] == 0.0  # the contract's phase origin


def test_one_element_attribute_arrays_read_as_scalars(raw_run_file):
    # MATLAB's h5writeatt writes scalars this way.
    def mutate(f):
        f.attrs["sample_rate_hz"] = np.array([100.0])
        f["gearbox"].attrs["ring_teeth"] = np.array([99], dtype=np.int32)

    assert open_run(raw_run_file(mutate)).sample_rate_hz == 100.0


def test_single_precision_data_is_accepted(raw_run_file):
    def mutate(f):
        y = f["sun/y"][...]
        del f["sun/y"]
        f.create_dataset("sun/y", data=y.astype(np.float32))

    run = open_run(raw_run_file(mutate))
    assert run.sun_y.dtype == np.float64


# -- root attributes ---------------------------------------------------------


@pytest.mark.parametrize("key", ["format", "format_version", "sample_rate_hz"])
def test_required_root_attribute_missing(raw_run_file, key):
    check_refused(
        raw_run_file(lambda f: f.attrs.__delitem__(key)),
        key,
        "required" if key == "sample_rate_hz" else key,
    )


def test_wrong_format_string(raw_run_file):
    check_refused(
        raw_run_file(lambda f: f.attrs.__setitem__("format", "orbit-run")),
        "format",
        "'orbitsr-run'",
    )


def test_unsupported_format_version(raw_run_file):
    check_refused(
        raw_run_file(lambda f: f.attrs.__setitem__("format_version", 2)),
        "format_version",
        "version 1",
    )


def test_format_version_must_be_an_integer(raw_run_file):
    check_refused(
        raw_run_file(lambda f: f.attrs.__setitem__("format_version", 1.5)),
        "format_version",
        "integer",
    )


@pytest.mark.parametrize("value", [0.0, -100.0, float("nan"), float("inf")])
def test_sample_rate_must_be_positive_and_finite(raw_run_file, value):
    check_refused(
        raw_run_file(lambda f: f.attrs.__setitem__("sample_rate_hz", value)), "sample_rate_hz"
    )


def test_sample_rate_must_be_a_number(raw_run_file):
    check_refused(
        raw_run_file(lambda f: f.attrs.__setitem__("sample_rate_hz", "100 Hz")),
        "sample_rate_hz",
        "real number",
    )


def test_source_must_be_one_of_the_listed(raw_run_file):
    msg = check_refused(
        raw_run_file(lambda f: f.attrs.__setitem__("source", "simulation")), "source"
    )
    assert "Did you mean 'simulated'?" in msg


def test_non_torque_load_must_be_a_number(raw_run_file):
    check_refused(
        raw_run_file(lambda f: f.attrs.__setitem__("non_torque_load_kN", "200")),
        "non_torque_load_kN",
        "real number",
    )


def test_invalid_utf8_string(raw_run_file):
    check_refused(
        raw_run_file(lambda f: f.attrs.__setitem__("test_case", np.bytes_(b"\xff\xfe"))),
        "test_case",
        "UTF-8",
    )


# -- /gearbox -----------------------------------------------------------------


def test_gearbox_group_missing(raw_run_file):
    check_refused(raw_run_file(lambda f: f.__delitem__("gearbox")), "/gearbox", "missing")


def test_gearbox_empty_group(raw_run_file):
    def mutate(f):
        del f["gearbox"]
        f.create_group("gearbox")

    check_refused(raw_run_file(mutate), "/gearbox", "ring_teeth")


@pytest.mark.parametrize(
    "key", ["ring_teeth", "planet_teeth", "sun_teeth", "n_planets", "pressure_angle_deg"]
)
def test_gearbox_required_attribute_missing(raw_run_file, key):
    check_refused(
        raw_run_file(lambda f: f["gearbox"].attrs.__delitem__(key)), "/gearbox", f"'{key}'"
    )


def test_tooth_count_must_be_an_integer(raw_run_file):
    check_refused(
        raw_run_file(lambda f: f["gearbox"].attrs.__setitem__("ring_teeth", 99.0)),
        "/gearbox/ring_teeth",
        "integer",
    )


def test_teeth_that_cannot_mesh_are_refused(raw_run_file):
    msg = check_refused(
        raw_run_file(lambda f: f["gearbox"].attrs.__setitem__("ring_teeth", 100)),
        "/gearbox",
        "mesh",
    )
    assert "21 + 2*39 = 99" in msg


@pytest.mark.parametrize("alpha", [0.0, 90.0, -20.0])
def test_pressure_angle_must_be_between_0_and_90(raw_run_file, alpha):
    check_refused(
        raw_run_file(lambda f: f["gearbox"].attrs.__setitem__("pressure_angle_deg", alpha)),
        "/gearbox",
        "pressure_angle_deg",
    )


def test_planet_angles_need_one_per_planet(raw_run_file):
    check_refused(
        raw_run_file(lambda f: f["gearbox"].attrs.__setitem__("planet_angles_deg", [0.0, 120.0])),
        "/gearbox",
        "planet_angles_deg",
        "n_planets=3",
    )


def test_planet_names_need_one_per_planet_and_unique(raw_run_file):
    check_refused(
        raw_run_file(lambda f: f["gearbox"].attrs.__setitem__("planet_names", ["A", "B"])),
        "/gearbox",
        "planet_names",
    )
    check_refused(
        raw_run_file(
            lambda f: f["gearbox"].attrs.__setitem__("planet_names", ["A", "A", "B"]),
            name="dup.h5",
        ),
        "/gearbox",
        "unique",
    )


# -- datasets -------------------------------------------------------------------


@pytest.mark.parametrize("path", ["/sun/y", "/sun/z", "/speed/main_shaft"])
def test_required_dataset_missing(raw_run_file, path):
    check_refused(raw_run_file(lambda f: f.__delitem__(path)), path, "missing")


def test_empty_sun_group(raw_run_file):
    def mutate(f):
        del f["sun"]
        f.create_group("sun")

    check_refused(raw_run_file(mutate), "/sun/y", "missing")


def test_dataset_that_is_a_group(raw_run_file):
    def mutate(f):
        del f["sun/y"]
        f.create_group("sun/y")

    check_refused(raw_run_file(mutate), "/sun/y", "expected a dataset")


def test_time_series_of_different_lengths(raw_run_file):
    def mutate(f):
        del f["sun/z"]
        f["sun/z"] = np.zeros(199)

    path = raw_run_file(mutate)
    msg = check_refused(
        path, "/sun/z has 199 samples, /sun/y has 200: every time series must have the same length"
    )
    rule = "every time series must have the same length"
    assert msg == f"{path}: /sun/z has 199 samples, /sun/y has 200: {rule}"


@pytest.mark.parametrize(
    "path", ["/speed/main_shaft", "/loads/torque", "/planet_bearing/tangential"]
)
def test_every_time_series_shares_the_length(raw_run_file, path):
    shape = (150, 3, 2, 6) if path.startswith("/planet") else (150,)

    def mutate(f):
        if path in f:
            del f[path]
        f[path] = np.ones(shape)

    check_refused(raw_run_file(mutate), path, "150 samples", "same length")


@pytest.mark.parametrize("n", [0, 1])
def test_time_series_need_at_least_two_samples(raw_run_file, n):
    check_refused(raw_run_file(n=n), "/sun/y", "at least 2")


def test_time_series_must_be_one_dimensional(raw_run_file):
    def mutate(f):
        del f["sun/y"]
        f["sun/y"] = np.zeros((200, 1))

    check_refused(raw_run_file(mutate), "/sun/y", "shape (200, 1)", "1-D")


def test_speed_may_be_scalar_but_not_2d(raw_run_file):
    def mutate(f):
        del f["speed/main_shaft"]
        f["speed/main_shaft"] = np.full((200, 2), 22.1)

    check_refused(raw_run_file(mutate), "/speed/main_shaft", "scalar")


@pytest.mark.parametrize("dtype", [np.int32, np.int64, np.uint16, np.bool_])
def test_integer_dtype_is_refused(raw_run_file, dtype):
    def mutate(f):
        del f["sun/y"]
        f["sun/y"] = np.zeros(200, dtype=dtype)

    check_refused(raw_run_file(mutate), "/sun/y", "dtype", "floating-point")


def test_complex_values_are_refused(raw_run_file):
    def mutate(f):
        del f["sun/z"]
        f["sun/z"] = np.zeros(200, dtype=np.complex128)

    check_refused(raw_run_file(mutate), "/sun/z", "complex")


def test_string_dataset_is_refused(raw_run_file):
    def mutate(f):
        del f["sun/z"]
        f["sun/z"] = np.array(["a"] * 200, dtype="S1")

    check_refused(raw_run_file(mutate), "/sun/z", "dtype")


@pytest.mark.parametrize(("path", "value"), [("sun/y", np.inf), ("speed/main_shaft", -np.inf)])
def test_inf_is_an_error(raw_run_file, path, value):
    def mutate(f):
        data = f[path][...]
        data[17] = value
        f[path][...] = data

    check_refused(raw_run_file(mutate), f"/{path}", "Inf", "index 17")


def test_nan_scalar_speed_is_refused(raw_run_file):
    def mutate(f):
        del f["speed/main_shaft"]
        f["speed/main_shaft"] = np.nan

    check_refused(raw_run_file(mutate), "/speed/main_shaft", "NaN")


@pytest.mark.parametrize(
    ("path", "units", "hint"),
    [
        ("sun/y", "inch", None),
        ("sun/y", "µm", "Did you mean 'um'?"),
        ("sun/z", "MM", "Did you mean 'mm'?"),
        ("speed/main_shaft", "RPM", "Did you mean 'rpm'?"),
        ("speed/main_shaft", "deg/s", None),
    ],
)
def test_unknown_units_are_refused(raw_run_file, path, units, hint):
    msg = check_refused(
        raw_run_file(lambda f: f[path].attrs.__setitem__("units", units)), f"/{path}", f"'{units}'"
    )
    if hint:
        assert hint in msg


def test_unknown_moment_and_bearing_units(raw_run_file):
    def moment(f):
        f["loads/torque"] = np.ones(200)
        f["loads/torque"].attrs["units"] = "lbf·ft"

    check_refused(raw_run_file(moment), "/loads/torque", "'lbf·ft'")

    def bearing(f):
        f["planet_bearing/tangential"] = np.ones((200, 3, 2, 6))
        f["planet_bearing/tangential"].attrs["units"] = "lbf"

    check_refused(raw_run_file(bearing, name="b.h5"), "/planet_bearing/tangential", "'lbf'")


def test_loads_in_kNm_and_the_bending_frame_are_read(raw_run_file):
    """The contract allows kN·m for /loads and names the bending gauges' frame."""

    def loads(f):
        f["loads/torque"] = np.full(200, 325.0)
        f["loads/torque"].attrs["units"] = "kN·m"
        f["loads/bending_y"] = np.zeros(200)
        f["loads/bending_z"] = np.full(200, 60.0)
        f["loads/bending_z"].attrs["units"] = "kN·m"
        f["loads"].attrs["bending_frame"] = "fixed"

    run = open_run(raw_run_file(loads))
    assert run["/loads/torque"][0] == pytest.approx(325e3)
    assert run["/loads/bending_z"][0] == pytest.approx(60e3)
    assert run.bending_frame == "fixed"
    assert open_run(raw_run_file(name="plain.h5")).bending_frame == "rotating"


def test_unknown_bending_frame_is_refused(raw_run_file):
    def frame(f):
        f["loads/torque"] = np.ones(200)
        f["loads"].attrs["bending_frame"] = "rotatng"

    check_refused(raw_run_file(frame), "bending_frame", "'rotating'")


def test_bearing_planet_axis_must_match_n_planets(raw_run_file):
    check_refused(
        raw_run_file(
            lambda f: f.create_dataset("planet_bearing/tangential", data=np.ones((200, 4, 2, 6)))
        ),
        "/planet_bearing/tangential",
        "n_planets=3",
    )


def test_bearing_must_be_four_dimensional(raw_run_file):
    check_refused(
        raw_run_file(
            lambda f: f.create_dataset("planet_bearing/tangential", data=np.ones((200, 3, 2)))
        ),
        "/planet_bearing/tangential",
        "4-D",
    )


def test_time_going_backwards(raw_run_file):
    def mutate(f):
        t = np.arange(200) / 100.0
        t[100], t[101] = t[101], t[100]
        f["time"] = t

    check_refused(raw_run_file(mutate), "/time", "strictly increasing", "sample 101")


def test_time_inconsistent_with_sample_rate(raw_run_file):
    check_refused(
        raw_run_file(lambda f: f.__setitem__("time", np.arange(200) / 99.0)),
        "/time",
        "sample_rate_hz",
    )


def test_time_jitter_beyond_tolerance(raw_run_file):
    def mutate(f):
        t = np.arange(200) / 100.0
        t[50] += 1e-6  # 1e-4 of a step: above the contract's 1e-6
        f["time"] = t

    check_refused(raw_run_file(mutate), "/time", "1e-06")


def test_time_cannot_have_nan(raw_run_file):
    def mutate(f):
        t = np.arange(200) / 100.0
        t[5] = np.nan
        f["time"] = t

    check_refused(raw_run_file(mutate), "/time", "NaN")


def test_sun_frame_must_be_carrier_or_fixed(raw_run_file):
    msg = check_refused(
        raw_run_file(lambda f: f["sun"].attrs.__setitem__("frame", "carier")), "frame"
    )
    assert "Did you mean 'carrier'?" in msg


# -- the file itself -------------------------------------------------------------


def test_missing_file(tmp_path):
    check_refused(tmp_path / "nothere.h5", "does not exist")


def test_missing_file_suggests_a_near_name(tmp_path, raw_run_file):
    raw_run_file(name="run.h5")
    assert "Did you mean 'run.h5'?" in check_refused(tmp_path / "rnu.h5", "does not exist")


def test_directory(tmp_path):
    check_refused(tmp_path, "is a directory")


def test_empty_file(tmp_path):
    path = tmp_path / "empty.h5"
    path.write_bytes(b"")
    check_refused(path, "empty")


def test_not_an_hdf5_file(tmp_path):
    path = tmp_path / "run.csv"
    path.write_text("t,y,z\n0,1,2\n")
    check_refused(path, "not an HDF5 file")


def test_truncated_file(raw_run_file):
    path = raw_run_file(n=20000)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    check_refused(path, "truncated or corrupt")


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads files whatever their permissions")
def test_unreadable_file(raw_run_file):
    path = raw_run_file()
    path.chmod(0)
    try:
        check_refused(path, "permission denied")
    finally:
        path.chmod(0o644)


def test_hdf5_file_that_is_not_a_run_file(tmp_path):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["x"] = np.arange(3)
    check_refused(path, "format", "is this a run file?")


def test_permission_denied_is_reported_even_as_root(raw_run_file, monkeypatch):
    # Root reads anything, so simulate the refusal the kernel gives other users.
    import orbitsr.io.hdf5 as hdf5

    def deny(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    path = raw_run_file()
    monkeypatch.setattr(hdf5, "open", deny, raising=False)
    check_refused(path, "permission denied")


def test_write_is_atomic_a_failed_write_keeps_the_old_file(tmp_path):
    path = write_run(known_run(seconds=5.0), tmp_path / "run.h5")
    before = path.read_bytes()
    # The truth is written last: failing there leaves a nearly complete temporary file.
    with pytest.raises(TypeError, match="not JSON serialisable"):
        write_run(known_run(seconds=10.0), path, truth={"bad": object()})
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["run.h5"]  # no temporary left


def test_written_file_has_ordinary_permissions(tmp_path):
    path = write_run(known_run(seconds=2.0), tmp_path / "run.h5")
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_truth_group_is_stored_and_ignored_by_the_reader(tmp_path):
    from orbitsr.io import read_truth

    path = write_run(known_run(seconds=2.0), tmp_path / "run.h5", truth={"E_C": 6e-5})
    assert read_truth(path) == {"E_C": 6e-5}
    assert open_run(path).n_samples == 200


def test_time_must_be_in_seconds(raw_run_file):
    def mutate(f):
        f["time"] = np.arange(200) * 10.0
        f["time"].attrs["units"] = "ms"

    check_refused(raw_run_file(mutate), "/time", "'ms'")


def test_sun_speed_units_are_checked_too(raw_run_file):
    def mutate(f):
        f["speed/sun"] = np.full(200, 126.0)
        f["speed/sun"].attrs["units"] = "rev/min"

    check_refused(raw_run_file(mutate), "/speed/sun", "'rev/min'")


def test_text_attributes_must_be_strings(raw_run_file):
    check_refused(
        raw_run_file(lambda f: f.attrs.__setitem__("test_case", 7)), "test_case", "string"
    )
