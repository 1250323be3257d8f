"""The hostile-input attack of issue 29: values, pairs, names and batch waits, through the CLI.

Case files, convert maps and sources, synth's pair of outputs, gap's and laws'
refusals, rich markup in names, and what batch does when its workers or its
cluster fail. Each test asserts the exit code and the exact message.
"""

from __future__ import annotations

import errno
import math
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from orbitsr.cli import main
from orbitsr.io import write_run
from orbitsr.sim import load_case, simulate
from tests.conftest import write_raw
from tests.test_hostile_attack import one_error


def _case_file(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "cases.toml"
    path.write_text(f'[x]\nextends = "grc-rated"\n{body}\n', encoding="utf-8")
    return path


# -- case files: type, finiteness and range, one line naming the key (items 15, 23) ---------


@pytest.mark.parametrize(
    ("body", "message"),
    [
        (
            "[x.sensors]\nprobe_noise_um = nan",
            "case 'x' [sensors]: probe_noise_um = nan: expected a finite number",
        ),
        (
            "[x.operating]\ntorque_kNm = nan",
            "case 'x' [operating]: torque_kNm = nan: expected a finite number",
        ),
        (
            "[x.sources.carrier_runout]\neccentricity_um = nan",
            "case 'x' [sources.carrier_runout]: eccentricity_um = nan: expected a finite number",
        ),
        (
            "[x.sensors]\nprobe_noise_um = -5",
            "case 'x' [sensors]: probe_noise_um = -5: expected a number >= 0",
        ),
        (
            "[x.sensors]\ndropout_fraction = 2",
            "case 'x' [sensors]: dropout_fraction = 2: expected a fraction from 0 to below 1",
        ),
        ("seconds = -5", "case 'x': seconds = -5: expected a number > 0"),
        ("seconds = nan", "case 'x': seconds = nan: expected a finite number"),
        (
            'seconds = "60"',
            "case 'x': seconds = '60' is a string: expected a number; write it without quotes "
            "(seconds = 60)",
        ),
        ("seed = -1", "case 'x': seed = -1: expected a number >= 0"),
        ("seed = 1.5", "case 'x': seed = 1.5 is a float: expected an integer"),
        (
            "[x.sensors]\nsample_rate_hz = 0",
            "case 'x' [sensors]: sample_rate_hz = 0: expected a number > 0",
        ),
        (
            "[x.sensors]\nsample_rate_hz = -100",
            "case 'x' [sensors]: sample_rate_hz = -100: expected a number > 0",
        ),
        (
            "[x.sensors]\nsample_rate_hz = nan",
            "case 'x' [sensors]: sample_rate_hz = nan: expected a finite number",
        ),
        (
            '[x.sensors]\nsample_rate_hz = "100"',
            "case 'x' [sensors]: sample_rate_hz = '100' is a string: expected a number; write it "
            "without quotes (sample_rate_hz = 100)",
        ),
        (
            "[x.stage]\nsun_mesh_N_per_m = 0",
            "case 'x' [stage]: sun_mesh_N_per_m = 0: expected a number > 0",
        ),
        (
            "[x.structure]\nnatural_frequency_hz = 0",
            "case 'x' [structure]: natural_frequency_hz = 0: expected a number > 0",
        ),
        (
            "[x.dynamic]\ncoupling_teeth = 0",
            "case 'x' [dynamic]: coupling_teeth = 0: expected a number > 0",
        ),
    ],
)
def test_a_bad_case_value_is_one_error_naming_the_key(tmp_path, body, message):
    case = _case_file(tmp_path, body)
    out = tmp_path / "o.h5"
    result = CliRunner().invoke(main, ["synth", "x", "-o", str(out), "--case-file", str(case)])
    assert one_error(result) == f"Error: {message}"
    assert not out.exists() and not (tmp_path / "o.truth.json").exists()


def test_case_files_that_are_not_utf8_or_nested_too_deep(tmp_path):
    cli = CliRunner()
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"\xff\xfe[x]\n")
    result = cli.invoke(
        main, ["synth", "x", "-o", str(tmp_path / "o.h5"), "--case-file", str(bad)]
    )
    assert (
        one_error(result) == f"Error: {bad}: is not UTF-8 text (byte 0 is 0xff): save it as UTF-8"
    )
    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "[" * 200_000 + "]" * 200_000 + "\n")
    result = cli.invoke(
        main, ["synth", "x", "-o", str(tmp_path / "o.h5"), "--case-file", str(deep)]
    )
    assert one_error(result) == f"Error: {deep}: is nested too deeply to be a TOML case file"


def test_synth_refuses_an_absurd_duration_and_a_stopped_dynamic_shaft(tmp_path):
    cli = CliRunner()
    result = cli.invoke(
        main, ["synth", "grc-rated", "-o", str(tmp_path / "o.h5"), "--seconds", "1e300"]
    )
    assert one_error(result) == (
        "Error: case 'grc-rated': 1e+300 s at 100 Hz is 1e+302 samples; synth builds a run in "
        "memory and writes at most 50,000,000 samples: give a shorter --seconds (at most "
        "500000 s here)"
    )
    case = _case_file(tmp_path, "[x.operating]\nrpm = 0")
    result = cli.invoke(
        main,
        [
            "synth",
            "x",
            "-o",
            str(tmp_path / "o.h5"),
            "--case-file",
            str(case),
            "--fidelity",
            "dynamic",
        ],
    )
    assert one_error(result) == (
        "Error: case 'x' [operating]: rpm = 0: the dynamic model drives the carrier at a speed "
        "and needs rpm > 0 (use --fidelity quasi-static for a stopped shaft)"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cases.toml"]


# -- synth writes the run and its truth as a pair (item 14) ---------------------------------


def test_a_stale_truth_file_is_refused_before_simulating_and_leaves_no_run(tmp_path):
    out = tmp_path / "s.h5"
    stale = tmp_path / "s.truth.json"
    stale.write_text("{}")
    result = CliRunner().invoke(main, ["synth", "grc-rated", "-o", str(out), "--seconds", "5"])
    assert one_error(result) == f"Error: {stale} exists; pass --force to overwrite it"
    assert not out.exists() and stale.read_text() == "{}"


def test_no_room_for_the_truth_leaves_no_run_file(tmp_path, monkeypatch):
    real = Path.write_text

    def full(self, *args, **kwargs):
        if ".truth.json" in self.name:
            raise OSError(errno.ENOSPC, "No space left on device", str(self))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", full)
    out = tmp_path / "s.h5"
    result = CliRunner().invoke(main, ["synth", "grc-rated", "-o", str(out), "--seconds", "5"])
    assert one_error(result) == (
        f"Error: cannot write {tmp_path / 's.truth.json'}: no space left on the disk holding "
        f"{tmp_path}: free some space or write elsewhere"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == []


# -- gap and laws refuse what would give a wrong answer with exit 0 (items 11, 12, 16) ----------


@pytest.fixture(scope="module")
def pair(tmp_path_factory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("pairs")
    measured = write_run(simulate(load_case("grc-rated"), seconds=30.0).run, folder / "m.h5")
    model = write_run(simulate(load_case("grc-flexible-model"), seconds=30.0).run, folder / "s.h5")
    return measured, model


def test_gap_refuses_a_heldout_or_train_pair_that_repeats_the_training_pair(pair, tmp_path):
    m, s = pair
    copy = tmp_path / "copy.h5"
    copy.write_bytes(m.read_bytes())
    cli = CliRunner()
    result = cli.invoke(main, ["gap", str(m), str(s), "--heldout", str(copy), str(s)])
    assert one_error(result) == (
        f"Error: --heldout pair 1 ({copy}, {s}) holds the same /sun samples as the training "
        f"pair ({m}, {s}): a held-out pair must be one the diagnosis was not fitted to, or its "
        "shrink is the training fit. Give a pair from another operating point, or leave it out"
    )
    result = cli.invoke(main, ["gap", str(m), str(s), "--train", str(m), str(s)])
    assert one_error(result) == (
        f"Error: --train pair 1 ({m}, {s}) holds the same /sun samples as the training pair "
        f"({m}, {s}): one operating point would count twice. Give a pair from another "
        "operating point, or leave it out"
    )


def _raw_runs(tmp_path: Path) -> list[Path]:
    def torque(value: float):
        def edit(f: h5py.File) -> None:
            f["loads/torque"] = np.full(3000, value)
            f["loads/torque"].attrs["units"] = "kN·m"

        return edit

    return [write_raw(tmp_path / f"r{k}.h5", torque(100.0 + 100 * k), n=3000) for k in range(3)]


def test_laws_refuses_a_stopped_shaft_and_a_window_longer_than_a_run(tmp_path):
    runs = _raw_runs(tmp_path)
    with h5py.File(runs[1], "r+") as f:
        f["speed/main_shaft"][...] = 0.0
    cli = CliRunner()
    result = cli.invoke(main, ["laws", *map(str, runs)])
    assert one_error(result) == (
        f"Error: {runs[1]}: the main shaft turns at 0 rpm; a law needs every run turning (at "
        "least 0.1 rpm), since a stopped shaft has no orbit components: leave the run out"
    )
    with h5py.File(runs[1], "r+") as f:
        f["speed/main_shaft"][...] = 22.1
    result = cli.invoke(main, ["laws", *map(str, runs), "--window", "1e300"])
    assert one_error(result) == (
        f"Error: {runs[0]} lasts 30 s: shorter than the --window of 1e+300 s; give a --window "
        "of at most 30 s"
    )


# -- rich markup in names (item 19) ------------------------------------------------------------


def test_markup_in_a_test_case_a_planet_name_or_a_path_is_printed_as_written(tmp_path, pair):
    m, _ = pair
    folder = tmp_path / "[" / "]"  # the path holds "[/]"
    folder.mkdir(parents=True)
    odd = folder / "r.h5"
    odd.write_bytes(m.read_bytes())
    with h5py.File(odd, "r+") as f:
        f.attrs["test_case"] = "[/bold] x"
        f["gearbox"].attrs["planet_names"] = np.array(["[/]", "b", "c"], dtype=h5py.string_dtype())
    cli = CliRunner()
    for command in ("inspect", "loadshare", "discover"):
        result = cli.invoke(main, [command, str(odd)])
        assert result.exit_code == 0, (command, result.stderr)
    shown = cli.invoke(main, ["inspect", str(odd)]).stdout
    assert "test case: [/bold] x" in shown and "3 planets ([/], b, c)" in shown
    assert str(odd) in shown


# -- convert edge cases (item 22) ---------------------------------------------------------------

MAP = """[run]
sample_rate_hz = 100
[gearbox]
ring_teeth = 99
planet_teeth = 39
sun_teeth = 21
n_planets = 3
pressure_angle_deg = 20
{extra}
[channels]
"/sun/y" = {{column = "y", units = "m"}}
"/sun/z" = {{column = "z", units = "m"}}
"/speed/main_shaft" = {{column = "rpm", units = "rpm"}}
"""


def _mat5(path: Path) -> Path:
    import scipy.io

    t = np.arange(1000) / 100
    scipy.io.savemat(
        path, {"y": np.sin(t), "z": np.cos(t), "rpm": np.full(1000, 22.1)}, do_compression=True
    )
    return path


def test_convert_refuses_a_corrupt_compressed_mat(tmp_path):
    mat = _mat5(tmp_path / "c.mat")
    data = bytearray(mat.read_bytes())
    for i in range(200, len(data) - 50, 37):
        data[i] ^= 0x55
    mat.write_bytes(bytes(data))
    line = one_error(CliRunner().invoke(main, ["convert", str(mat), "--suggest"]))
    assert line.startswith(
        f"Error: {mat}: not a readable MATLAB file (error: Error -3 while decompressing"
    )
    assert line.endswith("is it a .mat file, and whole? Save it again from MATLAB")


def test_convert_refuses_a_mat_that_declares_8_tib_before_allocating(tmp_path):
    mat = tmp_path / "huge.mat"
    with h5py.File(mat, "w", userblock_size=512) as f:
        f["z"] = np.zeros(10)
        f.create_dataset("y", shape=(2**40,), dtype="f8", chunks=(1 << 16,))
    size = mat.stat().st_size
    assert one_error(CliRunner().invoke(main, ["convert", str(mat), "--suggest"])) == (
        f"Error: {mat}: variable 'y' declares shape (1099511627776,), 8.19e+03 GiB, more than "
        f"orbitsr reads at once (4 GiB); the file is {size} bytes: is it corrupt? (a real "
        "array that large: split the recording)"
    )


def test_convert_refuses_string_planet_angles_and_a_time_span_that_overflows(tmp_path):
    mat = _mat5(tmp_path / "ok.mat")
    bad = tmp_path / "a.toml"
    bad.write_text(MAP.format(extra='planet_angles_deg = ["a", "120", "240"]'))
    cli = CliRunner()
    result = cli.invoke(
        main, ["convert", str(mat), "--map", str(bad), "-o", str(tmp_path / "o.h5")]
    )
    assert one_error(result) == (
        "Error: map [gearbox] planet_angles_deg = 'a' is a string: expected a number"
    )
    csv = tmp_path / "t.csv"
    rows = [
        f"{t!r},{math.sin(k)},{math.cos(k)},22.1" for k, t in enumerate([-1e308, 1.0, 2.0, 1e308])
    ]
    csv.write_text("time,y,z,rpm\n" + "\n".join(rows) + "\n")
    tmap = tmp_path / "t.toml"
    tmap.write_text(MAP.format(extra="").replace("sample_rate_hz = 100", 'time = "time"'))
    result = cli.invoke(
        main, ["convert", str(csv), "--map", str(tmap), "-o", str(tmp_path / "o.h5")]
    )
    assert one_error(result) == (
        "Error: the time column spans -1e+308 to 1e+308: a step between two rows is too large "
        "for a float; check the time column and its time_units"
    )


def test_a_map_that_is_not_utf8_is_one_error(tmp_path):
    mat = _mat5(tmp_path / "ok.mat")
    bad = tmp_path / "m.toml"
    bad.write_bytes(b'[run]\ntest_case = "\xe9"\n')
    result = CliRunner().invoke(
        main, ["convert", str(mat), "--map", str(bad), "-o", str(tmp_path / "o.h5")]
    )
    assert (
        one_error(result) == f"Error: {bad}: is not UTF-8 text (byte 19 is 0xe9): save it as UTF-8"
    )
