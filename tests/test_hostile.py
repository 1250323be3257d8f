"""Hostile input: contract-valid files in every shape load right; broken ones never crash.

Every command (inspect, discover, loadshare, compare, gap, batch, report) must
answer a broken file with exit code 2 and one ``Error:`` line, never a
traceback or a hang; no command modifies its input; outputs are all-or-nothing.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from orbitsr import open_run
from orbitsr.cli import main
from orbitsr.exceptions import RunFileError
from orbitsr.io import write_run
from orbitsr.sim import load_case, simulate

RPM = 2 * math.pi / 60


@pytest.fixture(scope="module")
def valid(tmp_path_factory):
    folder = tmp_path_factory.mktemp("hostile")
    run = simulate(load_case("grc-rated"), seconds=30.0).run
    return write_run(run, folder / "valid.h5"), folder


def commands(bad: Path, good: Path) -> list[list[str]]:
    return [
        ["inspect", str(bad)],
        ["discover", str(bad)],
        ["loadshare", str(bad)],
        ["compare", str(good), str(bad)],
        ["gap", str(good), str(bad)],
        ["batch", str(bad), "--workers", "1"],
        ["report", str(bad), "-o", str(bad.parent / "rep")],
    ]


def assert_clean_failure(result) -> None:
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error: "), result.stderr
    assert "Traceback" not in result.output


def _copy(src: Path, dst: Path) -> Path:
    dst.write_bytes(src.read_bytes())
    return dst


def _edit(path: Path, fn) -> Path:
    with h5py.File(path, "r+") as f:
        fn(f)
    return path


CORRUPTIONS = {
    "missing dataset": lambda f: f.__delitem__("sun/z"),
    "renamed attribute": lambda f: (
        f.attrs.__setitem__("formatt", f.attrs["format"]),
        f.attrs.__delitem__("format"),
    ),
    "wrong dtype": lambda f: (
        f.__delitem__("sun/y"),
        f.create_dataset("sun/y", data=np.zeros(3000, "i4")),
    ),
    "wrong shape": lambda f: (
        f.__delitem__("sun/y"),
        f.create_dataset("sun/y", data=np.zeros((3000, 2))),
    ),
    "inf burst": lambda f: f["sun/y"].__setitem__(slice(100, 110), np.inf),
    "bad gearbox": lambda f: f["gearbox"].attrs.__setitem__("ring_teeth", 100),
    "short channel": lambda f: (
        f.__delitem__("sun/z"),
        f.create_dataset("sun/z", data=np.zeros(10)),
    ),
}


@pytest.mark.parametrize("kind", sorted(CORRUPTIONS))
def test_every_command_fails_cleanly_on_a_corrupt_file(valid, tmp_path, kind):
    good, _ = valid
    bad = _edit(_copy(good, tmp_path / "bad.h5"), CORRUPTIONS[kind])
    cli = CliRunner()
    for args in commands(bad, good):
        assert_clean_failure(cli.invoke(main, args))


def test_an_all_nan_orbit_fails_cleanly_where_the_orbit_is_needed(valid, tmp_path):
    good, _ = valid
    bad = _edit(
        _copy(good, tmp_path / "bad.h5"), lambda f: f["sun/y"].__setitem__(slice(None), np.nan)
    )
    cli = CliRunner()
    for args in commands(bad, good):
        result = cli.invoke(main, args)
        if args[0] in ("inspect", "loadshare"):  # NaN is a dropout: the file is valid
            assert result.exit_code == 0, result.output
        else:
            assert_clean_failure(result)


@pytest.mark.parametrize("kind", ["empty", "directory", "truncated", "text", "missing"])
def test_every_command_fails_cleanly_on_a_non_run_file(valid, tmp_path, kind):
    good, _ = valid
    bad = tmp_path / "bad.h5"
    if kind == "empty":
        bad.write_bytes(b"")
    elif kind == "directory":
        bad.mkdir()
    elif kind == "truncated":
        data = good.read_bytes()
        bad.write_bytes(data[: len(data) // 3])
    elif kind == "text":
        bad.write_text("time,y,z\n0,1,2\n")
    cli = CliRunner()
    for args in commands(bad, good):
        assert_clean_failure(cli.invoke(main, args))


def test_random_byte_flips_never_crash_or_trace(valid, tmp_path):
    """Run in subprocesses: a flip that crashed the HDF5 library must not take pytest with it."""
    good, _ = valid
    data = bytearray(good.read_bytes())
    rng = np.random.default_rng(7)
    for k in range(8):
        flipped = bytearray(data)
        for pos in rng.integers(0, len(data), size=16):
            flipped[pos] ^= 1 << int(rng.integers(0, 8))
        bad = tmp_path / f"flip{k}.h5"
        bad.write_bytes(bytes(flipped))
        for args in (["inspect", str(bad)], ["discover", str(bad)]):
            out = subprocess.run(
                [sys.executable, "-m", "orbitsr.cli", *args],
                capture_output=True,
                text=True,
                timeout=120,
            )
            assert out.returncode in (0, 2), (args, out.returncode, out.stderr[-500:])
            assert "Traceback" not in out.stderr
            if out.returncode == 2:
                assert out.stderr.strip().startswith("Error: ")


def test_a_huge_claimed_length_is_refused_without_reading(tmp_path):
    path = tmp_path / "huge.h5"
    with h5py.File(path, "w") as f:
        f.attrs.update(format="orbitsr-run", format_version=1, sample_rate_hz=100.0)
        f.create_group("gearbox").attrs.update(
            ring_teeth=99, planet_teeth=39, sun_teeth=21, n_planets=3, pressure_angle_deg=20.0
        )
        for name in ("sun/y", "sun/z"):
            f.create_dataset(name, shape=(10**11,), dtype="f8", chunks=(1 << 16,))
        f["speed/main_shaft"] = 22.1
    assert path.stat().st_size < 10**6
    with pytest.raises(RunFileError, match="GiB of samples"):
        open_run(path)
    result = CliRunner().invoke(main, ["discover", str(path)])
    assert_clean_failure(result)
    assert "orbitsr batch" in result.stderr


def test_no_command_modifies_its_input(valid, tmp_path):
    good, _ = valid
    other = write_run(
        simulate(load_case("grc-flexible-model"), seconds=30.0).run, tmp_path / "m.h5"
    )
    before = {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in (good, other)}
    stamp = {p: os.stat(p).st_mtime_ns for p in (good, other)}
    cli = CliRunner()
    for args in (
        ["inspect", str(good)],
        ["discover", str(good), "--json", str(tmp_path / "d.json")],
        ["loadshare", str(good)],
        ["compare", str(good), str(other)],
        ["gap", str(good), str(other)],
        ["batch", str(good), "--workers", "1"],
        ["report", str(good), "-o", str(tmp_path / "r")],
    ):
        assert cli.invoke(main, args).exit_code == 0, args
    for p in (good, other):
        assert hashlib.sha256(p.read_bytes()).hexdigest() == before[p]
        assert os.stat(p).st_mtime_ns == stamp[p]


def test_a_failed_command_keeps_the_previous_output(valid, tmp_path):
    good, _ = valid
    out = tmp_path / "d.json"
    assert CliRunner().invoke(main, ["discover", str(good), "--json", str(out)]).exit_code == 0
    before = out.read_bytes()
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"x")
    assert CliRunner().invoke(main, ["discover", str(bad), "--json", str(out)]).exit_code == 2
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.h5", "d.json"]


def test_json_is_byte_identical_for_the_same_input(valid, tmp_path):
    good, _ = valid
    other = write_run(simulate(load_case("grc-p200kN"), seconds=30.0).run, tmp_path / "p.h5")
    cli = CliRunner()
    for name, args in (
        ("discover", ["discover", str(good)]),
        ("loadshare", ["loadshare", str(good)]),
        ("compare", ["compare", str(good), str(other)]),
        ("gap", ["gap", str(good), str(other)]),
    ):
        texts = []
        for k in range(2):
            out = tmp_path / f"{name}{k}.json"
            assert cli.invoke(main, [*args, "--json", str(out)]).exit_code == 0
            doc = json.loads(out.read_text())
            doc.pop("provenance", None)  # wall time
            texts.append(json.dumps(doc, sort_keys=True))
        assert texts[0] == texts[1], name


files = st.fixed_dictionaries(
    {
        "sun_unit": st.sampled_from([None, "m", "um", "mm"]),
        "speed_unit": st.sampled_from([None, "rpm", "rad/s", "Hz"]),
        "scalar_speed": st.booleans(),
        "bytes_strings": st.booleans(),
        "with_time": st.booleans(),
        "bearing_unit": st.sampled_from([None, "N", "kN", "microstrain"]),
        "float32": st.booleans(),
        "n": st.integers(min_value=2, max_value=400),
        "fs": st.sampled_from([50.0, 100.0, 1000.0]),
    }
)
FACTOR = {None: 1.0, "m": 1.0, "um": 1e-6, "mm": 1e-3}
SPEED = {None: RPM, "rpm": RPM, "rad/s": 1.0, "Hz": 2 * math.pi}


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(spec=files)
def test_any_file_the_contract_allows_loads_to_the_same_physical_values(tmp_path, spec):
    path = tmp_path / "p.h5"
    n, fs = spec["n"], spec["fs"]
    rng = np.random.default_rng(n)
    y, z = rng.normal(size=n), rng.normal(size=n)
    speed = 20.0 if spec["scalar_speed"] else 20.0 + rng.normal(size=n) * 0.1
    dtype = np.float32 if spec["float32"] else np.float64
    text = (lambda s: np.bytes_(s.encode())) if spec["bytes_strings"] else (lambda s: s)
    with h5py.File(path, "w") as f:
        f.attrs["format"] = text("orbitsr-run")
        f.attrs["format_version"] = 1
        f.attrs["sample_rate_hz"] = fs
        f.attrs["source"] = text("measured")
        g = f.create_group("gearbox")
        g.attrs.update(
            ring_teeth=99, planet_teeth=39, sun_teeth=21, n_planets=3, pressure_angle_deg=20.0
        )
        for name, values in (("sun/y", y), ("sun/z", z)):
            f.create_dataset(name, data=values.astype(dtype))
            if spec["sun_unit"]:
                f[name].attrs["units"] = text(spec["sun_unit"])
        f.create_dataset("speed/main_shaft", data=np.asarray(speed, dtype=dtype))
        if spec["speed_unit"]:
            f["speed/main_shaft"].attrs["units"] = text(spec["speed_unit"])
        if spec["with_time"]:
            f["time"] = 50.0 + np.arange(n) / fs
        gauges = np.abs(rng.normal(size=(n, 3, 2, 6))) + 1.0
        f.create_dataset("planet_bearing/tangential", data=gauges.astype(dtype))
        if spec["bearing_unit"]:
            f["planet_bearing/tangential"].attrs["units"] = text(spec["bearing_unit"])
    run = open_run(path)
    rtol = 1e-6 if spec["float32"] else 1e-12

    def cast(a):
        return np.asarray(a, dtype=dtype).astype(float)

    np.testing.assert_allclose(run.sun_y, cast(y) * FACTOR[spec["sun_unit"]], rtol=rtol)
    np.testing.assert_allclose(
        run.carrier_speed,
        np.broadcast_to(cast(speed), (n,)) * SPEED[spec["speed_unit"]],
        rtol=rtol,
    )
    bearing_factor = {None: 1.0, "N": 1.0, "kN": 1e3, "microstrain": 1.0}[spec["bearing_unit"]]
    np.testing.assert_allclose(
        run["/planet_bearing/tangential"], cast(gauges) * bearing_factor, rtol=rtol
    )
    assert run.source == "measured" and run.n_samples == n


# -- files that are not what they claim (issue 19 items 12-14) -------------------------------


def _cli_subprocess(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "orbitsr.cli", *args], capture_output=True, text=True, timeout=60
    )


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="POSIX FIFOs")
def test_a_fifo_as_a_run_file_is_refused_at_once(tmp_path):
    fifo = tmp_path / "pipe.h5"
    os.mkfifo(fifo)
    for command in ("inspect", "discover"):
        out = _cli_subprocess(command, str(fifo))  # a blocking open would time out
        assert out.returncode == 2, out.stderr
        assert out.stderr.strip() == (
            f"Error: {fifo}: is a FIFO (named pipe), not a regular file: expected a run file"
        )


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="needs /dev/zero")
def test_dev_zero_is_a_device_not_an_empty_file():
    out = _cli_subprocess("inspect", "/dev/zero")
    assert out.returncode == 2
    assert "a character device, not a regular file" in out.stderr
    assert "empty" not in out.stderr


def _gearbox_file(path: Path, edit) -> Path:
    from tests.conftest import write_raw

    return write_raw(path, edit)


def test_a_virtual_dataset_whose_source_is_missing_is_refused_not_read_as_zeros(tmp_path):
    source = tmp_path / "sun_y_source.h5"
    with h5py.File(source, "w") as f:
        f["y"] = 1e-5 * np.sin(np.arange(200) / 10)

    def virtual(f):
        del f["sun/y"]
        layout = h5py.VirtualLayout(shape=(200,), dtype="f8")
        layout[:] = h5py.VirtualSource(source.name, "y", shape=(200,))
        f.create_virtual_dataset("sun/y", layout, fillvalue=0.0)

    path = _gearbox_file(tmp_path / "vds.h5", virtual)
    np.testing.assert_allclose(open_run(path).sun_y, 1e-5 * np.sin(np.arange(200) / 10))
    source.unlink()
    with pytest.raises(RunFileError, match=r"source file 'sun_y_source\.h5' does not exist"):
        open_run(path)
    result = CliRunner().invoke(main, ["inspect", str(path)])
    assert_clean_failure(result)
    assert "/sun/y is a virtual dataset" in result.stderr


def test_a_missing_external_file_is_named(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # HDF5 makes an external file relative to the working folder

    def external(f):
        del f["sun/z"]
        f.create_dataset("sun/z", shape=(200,), dtype="f8", external=[("z.bin", 0, 1600)])
        f["sun/z"][:] = np.zeros(200)

    path = _gearbox_file(tmp_path / "ext.h5", external)
    (path.parent / "z.bin").unlink()
    result = CliRunner().invoke(main, ["inspect", str(path)])
    assert_clean_failure(result)
    assert "external file 'z.bin', which does not exist" in result.stderr


@pytest.mark.parametrize(
    ("key", "value"),
    [("n_planets", 10**8), ("sun_teeth", 10**6), ("n_planets", 0)],
)
def test_an_absurd_gearbox_in_a_run_file_is_refused_with_the_range(tmp_path, key, value):
    import tracemalloc

    path = _gearbox_file(tmp_path / "g.h5", lambda f: f["gearbox"].attrs.__setitem__(key, value))
    # refused before anything sized by the value is built: traced memory, not wall time
    tracemalloc.start()
    try:
        result = CliRunner().invoke(main, ["inspect", str(path)])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert_clean_failure(result)
    assert f"{key} = {value} is outside the accepted range" in result.stderr
    assert peak < 16e6, peak


def test_a_file_open_for_writing_is_called_locked_not_corrupt(tmp_path):
    path = tmp_path / "busy.h5"
    writer = h5py.File(path, "w")  # HDF5 locks a file it writes
    try:
        writer["x"] = np.zeros(3)
        writer.flush()
        out = _cli_subprocess("inspect", str(path))
    finally:
        writer.close()
    if "corrupt" in out.stderr and os.environ.get("HDF5_USE_FILE_LOCKING") == "FALSE":
        pytest.skip("file locking is switched off here")
    assert out.returncode == 2
    assert "is locked: another program has it open for writing" in out.stderr
    assert "corrupt" not in out.stderr


def test_a_finite_value_that_overflows_in_conversion_is_not_called_inf(tmp_path):
    def huge(f):
        gauges = np.ones((200, 3, 2, 6))
        gauges[5, 0, 0, 0] = 1e308
        f["planet_bearing/tangential"] = gauges
        f["planet_bearing/tangential"].attrs["units"] = "kN"

    path = _gearbox_file(tmp_path / "huge.h5", huge)
    result = CliRunner().invoke(main, ["loadshare", str(path)])
    assert_clean_failure(result)
    assert "holds 1e+308 kN (first at flat index 180), which is too large" in result.stderr
    assert "Inf" not in result.stderr and "dropout" not in result.stderr
