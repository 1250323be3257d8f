"""The hostile-input attack of issue 29, one test per failure class, through the CLI.

Crashes and hangs run in a subprocess with a timeout (a segfault or a blocked
open must fail the test, not take pytest with it); the rest use click's
runner. Every test asserts the exit code and the exact ``Error:`` line.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from orbitsr.cli import main
from tests.conftest import write_raw

FIFO = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="POSIX FIFOs")


def cli_subprocess(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "orbitsr.cli", *args],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=cwd,
    )


def one_error(out: subprocess.CompletedProcess | object) -> str:
    """The single ``Error:`` line of a failed command, checked to be alone and exit 2."""
    code = getattr(out, "returncode", getattr(out, "exit_code", None))
    stderr = out.stderr
    assert code == 2, (code, stderr)
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error: "), stderr
    return lines[0]


def virtual(target: str, source_file: str, n: int = 200):
    def edit(f: h5py.File) -> None:
        del f["sun/y"]
        layout = h5py.VirtualLayout(shape=(n,), dtype="f8")
        layout[:] = h5py.VirtualSource(source_file, target, shape=(n,))
        f.create_virtual_dataset("sun/y", layout, fillvalue=0.0)

    return edit


# -- crashes: a virtual dataset whose source is itself (item 3) ------------------------------

SELF = (
    "/sun/y is a virtual dataset whose source is itself (HDF5 crashes reading it): write the "
    "values into the run file"
)
LOOP = (
    "/sun/y is reached through more than 16 links (soft, external or virtual) in a chain: they "
    "loop. Fix the links, or write the values into the file"
)


@pytest.mark.parametrize("source_file", [".", "self.h5"])
def test_a_virtual_dataset_that_is_its_own_source_is_refused_not_a_segfault(tmp_path, source_file):
    path = write_raw(tmp_path / "self.h5", virtual("sun/y", source_file))
    for command in ("inspect", "discover"):
        out = cli_subprocess(command, str(path))
        assert one_error(out) == f"Error: {path}: {SELF}"


def test_a_ring_of_virtual_datasets_is_called_a_loop(tmp_path):
    def ring(f: h5py.File) -> None:
        virtual("w", ".")(f)
        layout = h5py.VirtualLayout(shape=(200,), dtype="f8")
        layout[:] = h5py.VirtualSource(".", "sun/y", shape=(200,))
        f.create_virtual_dataset("w", layout, fillvalue=0.0)

    path = write_raw(tmp_path / "ring.h5", ring)
    assert one_error(cli_subprocess("inspect", str(path))) == f"Error: {path}: {LOOP}"


def test_a_mat_v73_whose_variable_is_its_own_virtual_source_is_refused(tmp_path):
    mat = tmp_path / "self.mat"
    with h5py.File(mat, "w", userblock_size=512) as f:
        f["z"] = np.zeros(100)
        layout = h5py.VirtualLayout(shape=(100,), dtype="f8")
        layout[:] = h5py.VirtualSource(".", "y", shape=(100,))
        f.create_virtual_dataset("y", layout, fillvalue=0.0)
    want = (
        f"Error: {mat}: variable 'y' is a virtual dataset whose source is itself (HDF5 "
        "crashes reading it): write the values into the run file"
    )
    assert one_error(cli_subprocess("convert", str(mat), "--suggest")) == want


def test_a_mat_v73_virtual_source_that_is_missing_is_refused_not_zeros(tmp_path):
    """Item 13: convert used to write zeros for /sun/y."""
    mat = tmp_path / "v.mat"
    with h5py.File(mat, "w", userblock_size=512) as f:
        f["z"] = np.zeros(100)
        layout = h5py.VirtualLayout(shape=(100,), dtype="f8")
        layout[:] = h5py.VirtualSource("gone.h5", "y", shape=(100,))
        f.create_virtual_dataset("y", layout, fillvalue=0.0)
    result = CliRunner().invoke(main, ["convert", str(mat), "--suggest"])
    assert one_error(result) == (
        f"Error: {mat}: variable 'y' is a virtual dataset whose source file 'gone.h5' does not "
        "exist (HDF5 would read zeros): put it beside the run file, or write the values into "
        "the run file (h5repack -l CONTI)"
    )


# -- hangs: links and case files that are FIFOs or devices (items 6, 7) ------------------------


@FIFO
def test_an_external_link_to_a_fifo_is_refused_at_once(tmp_path):
    os.mkfifo(tmp_path / "pipe.h5")

    def link(f: h5py.File) -> None:
        del f["sun/y"]
        f["sun/y"] = h5py.ExternalLink("pipe.h5", "/y")

    path = write_raw(tmp_path / "ext.h5", link)
    want = (
        f"{path}: /sun/y is an external link to the file 'pipe.h5', which is a FIFO "
        "(named pipe), not a regular file: HDF5 cannot read it safely; write the values into "
        "the run file"
    )
    for command in ("inspect", "discover", "batch"):
        out = cli_subprocess(command, str(path), cwd=tmp_path)
        text = out.stderr.strip().splitlines()
        assert out.returncode == 2 and want in text[-1], (command, out.stderr)


@FIFO
def test_external_raw_storage_in_a_fifo_is_named_as_a_fifo_not_missing(tmp_path):
    os.mkfifo(tmp_path / "z.bin")

    def external(f: h5py.File) -> None:
        del f["sun/z"]
        f.create_dataset("sun/z", shape=(200,), dtype="f8", external=[("z.bin", 0, 1600)])

    path = write_raw(tmp_path / "raw.h5", external)
    assert one_error(cli_subprocess("inspect", str(path), cwd=tmp_path)) == (
        f"Error: {path}: /sun/z keeps its values in the external file 'z.bin', which is a FIFO "
        "(named pipe), not a regular file: HDF5 cannot read it safely; write the values into "
        "the run file"
    )


def test_a_soft_link_loop_is_called_a_loop_not_corrupt(tmp_path):
    def loop(f: h5py.File) -> None:
        del f["sun/y"]
        f["sun/y"] = h5py.SoftLink("/sun/w")
        f["sun/w"] = h5py.SoftLink("/sun/y")

    path = write_raw(tmp_path / "soft.h5", loop)
    assert one_error(CliRunner().invoke(main, ["inspect", str(path)])) == f"Error: {path}: {LOOP}"


def test_a_symlink_loop_and_a_dangling_symlink_as_the_input(tmp_path):
    loop = tmp_path / "loop.h5"
    loop.symlink_to(loop.name)
    dangling = tmp_path / "dangling.h5"
    dangling.symlink_to("nothere.h5")
    cli = CliRunner()
    assert one_error(cli.invoke(main, ["inspect", str(loop)])) == (
        f"Error: {loop}: is a symbolic link that loops (a link to itself, or a ring of links): "
        "fix or remove the link"
    )
    assert one_error(cli.invoke(main, ["discover", str(dangling)])) == (
        f"Error: {dangling}: is a symbolic link to 'nothere.h5', which does not exist: fix the "
        "link or give the file it should point to"
    )


def test_a_missing_file_is_never_told_to_try_its_own_name(tmp_path):
    path = tmp_path / "gone.h5"
    assert one_error(CliRunner().invoke(main, ["inspect", str(path)])) == (
        f"Error: {path}: does not exist."
    )


@FIFO
@pytest.mark.parametrize("kind", ["fifo", "dev-zero"])
def test_a_case_file_that_is_a_fifo_or_a_device_is_refused_at_once(tmp_path, kind):
    if kind == "fifo":
        case = tmp_path / "cases.toml"
        os.mkfifo(case)
        what = "a FIFO (named pipe)"
    else:
        case = Path("/dev/zero")
        what = "a character device"
    out = cli_subprocess("synth", "x", "-o", str(tmp_path / "o.h5"), "--case-file", str(case))
    assert one_error(out) == (
        f"Error: {case}: is {what}, not a regular file: expected a TOML case file"
    )
    assert not (tmp_path / "o.h5").exists()


# -- outputs: never special files, never inputs, report folders included (items 1, 2, 16) ------


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    from orbitsr.io import write_run
    from orbitsr.sim import load_case, simulate

    folder = tmp_path_factory.mktemp("attack")
    return write_run(simulate(load_case("grc-rated"), seconds=30.0).run, folder / "good.h5")


@pytest.mark.parametrize("name", ["discover.html", "index.html"])
def test_a_report_folder_never_overwrites_an_input(tmp_path, good, name):
    folder = tmp_path / "rep"
    folder.mkdir()
    inp = folder / name
    inp.write_bytes(good.read_bytes())
    before = inp.read_bytes()
    cli = CliRunner()
    for args in (
        ["discover", str(inp), "--report", str(folder)],
        ["report", str(inp), "-o", str(folder)],
    ):
        result = cli.invoke(main, args)
        assert result.exit_code == 2, result.output
        assert (
            f"the report would write {inp}, which is an input of this command ({inp}): "
            "refusing to overwrite it. Write the report to another folder, or rename the input"
        ) in result.stderr
    assert inp.read_bytes() == before
    assert sorted(p.name for p in folder.iterdir()) == [name]


@FIFO
def test_an_output_that_is_a_fifo_is_refused_not_replaced(tmp_path, good):
    out = tmp_path / "out.json"
    os.mkfifo(out)
    result = CliRunner().invoke(main, ["inspect", str(good), "--json", str(out)])
    assert one_error(result) == (
        f"Error: {out} is a FIFO (named pipe), not a regular file: orbitsr writes an output as "
        "a new regular file and would replace it; give the name of a file to write"
    )
    assert Path(out).is_fifo()


@pytest.mark.skipif(not Path("/dev/null").exists(), reason="needs /dev/null")
def test_an_output_that_is_a_device_is_refused_not_replaced(good):
    result = CliRunner().invoke(main, ["inspect", str(good), "--json", "/dev/null"])
    assert one_error(result) == (
        "Error: /dev/null is a character device, not a regular file: orbitsr writes an output "
        "as a new regular file and would replace it; give the name of a file to write"
    )
    assert Path("/dev/null").is_char_device()


def test_one_file_as_two_outputs_is_refused(tmp_path, good):
    out = tmp_path / "x"
    result = CliRunner().invoke(
        main, ["batch", str(good), "--workers", "1", "--json", str(out), "--csv", str(out)]
    )
    assert result.exit_code == 2
    assert f"{out} is given as two outputs ({out}): one would replace the other" in result.stderr
    assert not out.exists()


# -- extreme values in run files (item 21) ---------------------------------------------------


def _speed(value: float):
    def edit(f: h5py.File) -> None:
        del f["speed/main_shaft"]
        f["speed/main_shaft"] = np.full(200, value)
        f["speed/main_shaft"].attrs["units"] = "rad/s"

    return edit


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda f: f.attrs.__setitem__("sample_rate_hz", 1e300),
            "sample_rate_hz is 1e+300 Hz: expected 0.001 to 1e+07 Hz (no probe samples slower "
            "or faster): check the writer's units",
        ),
        (
            lambda f: f.attrs.__setitem__("sample_rate_hz", 1e-300),
            "sample_rate_hz is 1e-300 Hz: expected 0.001 to 1e+07 Hz (no probe samples slower "
            "or faster): check the writer's units",
        ),
        (
            _speed(1e30),
            "/speed/main_shaft holds 1e+30 rad/s (first at index 0): no main-shaft speed is "
            "beyond 10000 rad/s; check the units attribute and the writer",
        ),
        (
            lambda f: f["sun/y"].__setitem__(slice(3, 4), 1e300),
            "/sun/y holds 1e+300 m (first at index 3): no sun radial displacement, horizontal "
            "is beyond 1000 m; check the units attribute and the writer",
        ),
    ],
)
def test_extreme_values_are_refused_with_the_value_and_the_limit(tmp_path, edit, message):
    path = write_raw(tmp_path / "x.h5", edit)
    cli = CliRunner()
    for command in ("inspect", "discover"):
        assert one_error(cli.invoke(main, [command, str(path)])) == f"Error: {path}: {message}"
    result = cli.invoke(main, ["batch", str(path), "--workers", "1"])
    assert result.exit_code == 2
    assert f"the first: {path}: {message}" in result.stderr
    assert "Traceback" not in result.stderr and "File " not in result.stderr


# -- the windowed path refuses an absurd length (item 8) -------------------------------------


def test_a_window_plan_over_a_claimed_2_40_samples_is_refused_at_once(tmp_path):
    path = tmp_path / "huge.h5"
    with h5py.File(path, "w") as f:
        f.attrs.update(format="orbitsr-run", format_version=1, sample_rate_hz=100.0)
        f.create_group("gearbox").attrs.update(
            ring_teeth=99, planet_teeth=39, sun_teeth=21, n_planets=3, pressure_angle_deg=20.0
        )
        for name in ("sun/y", "sun/z"):
            f.create_dataset(name, shape=(2**40,), dtype="f8", chunks=(1 << 16,))
        f["speed/main_shaft"] = 22.1
    assert path.stat().st_size < 100_000
    out = cli_subprocess("batch", str(path), "--window", "600", "--workers", "1")
    assert out.returncode == 2
    assert (
        f"{path} claims 1099511627776 samples (1.27e+05 days at 100 Hz): --window 600 s cuts "
        "it into 18325193 windows, more than the 100000 a batch takes"
    ) in out.stderr
