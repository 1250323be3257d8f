"""CSV, MATLAB v5 / v7.3 and TDMS to run files, and back to the same values."""

from __future__ import annotations

import hashlib
import importlib.util
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest
import scipy.io
from click.testing import CliRunner

from orbitsr import open_run
from orbitsr.cli import main
from orbitsr.convert import ConvertError, convert
from orbitsr.io.sources import SourceTable
from orbitsr.sim import load_case, simulate
from orbitsr.suggest import suggest_map, unit_from_name

RPM = 2 * np.pi / 60
GEARBOX = {
    "ring_teeth": 99,
    "planet_teeth": 39,
    "sun_teeth": 21,
    "n_planets": 3,
    "pressure_angle_deg": 20.0,
}


@pytest.fixture(scope="module")
def original():
    case = load_case("grc-rated")
    case.operating.speed_variation = 0.01
    return simulate(case, seconds=20.0).run


def columns(run) -> dict[str, np.ndarray]:
    g = run["/planet_bearing/tangential"].reshape(run.n_samples, -1)
    out = {
        "Time_s": run.time + 100.0,
        "SunProxY_um": run.sun_y * 1e6,
        "SunProxZ_um": run.sun_z * 1e6,
        "LSS_rpm": run["/speed/main_shaft"] / RPM,
        "Torque_kNm": run["/loads/torque"] / 1e3,
    }
    for j in range(g.shape[1]):
        out[f"PB_{j:02d}"] = g[:, j] / 1e3  # kN
    return out


def mapping(time: str = "Time_s") -> dict:
    return {
        "run": {"time": time, "source": "measured", "test_case": "rig"},
        "gearbox": GEARBOX,
        "channels": {
            "/sun/y": {"column": "SunProxY_um", "units": "um"},
            "/sun/z": {"column": "SunProxZ_um", "units": "um"},
            "/speed/main_shaft": {"column": "LSS_rpm", "units": "rpm"},
            "/loads/torque": {"column": "Torque_kNm", "units": "N·m", "scale": 1000.0},
            "/planet_bearing/tangential": {
                "columns": [f"PB_{j:02d}" for j in range(36)],
                "shape": [3, 2, 6],
                "units": "kN",
            },
        },
    }


def assert_same(run, original):
    assert run.n_samples == original.n_samples
    assert run.sample_rate_hz == pytest.approx(original.sample_rate_hz, rel=1e-9)
    for path in (
        "/sun/y",
        "/sun/z",
        "/speed/main_shaft",
        "/loads/torque",
        "/planet_bearing/tangential",
    ):
        np.testing.assert_allclose(run[path], original[path], rtol=1e-9, atol=1e-15)


def test_csv_round_trip(tmp_path, original):
    path = tmp_path / "rig.csv"
    pd.DataFrame(columns(original)).to_csv(path, index=False, float_format="%.17g")
    run, notes = convert(path, mapping())
    assert_same(run, original)
    assert notes == []


def test_semicolon_csv_with_decimal_comma(tmp_path, original):
    path = tmp_path / "rig.csv"
    pd.DataFrame(columns(original)).to_csv(
        path, index=False, sep=";", decimal=",", float_format="%.17g"
    )
    run, _ = convert(path, mapping())
    assert_same(run, original)


def test_mat_v5_round_trip(tmp_path, original):
    path = tmp_path / "rig.mat"
    scipy.io.savemat(path, columns(original))
    run, _ = convert(path, mapping())
    assert_same(run, original)


def test_mat_v73_round_trip(tmp_path, original):
    path = tmp_path / "rig73.mat"
    with h5py.File(path, "w") as f:  # v7.3 files are HDF5; MATLAB's userblock is optional
        for k, v in columns(original).items():
            f[k] = v
    run, _ = convert(path, mapping())
    assert_same(run, original)


@pytest.mark.skipif(
    importlib.util.find_spec("nptdms") is None,
    reason="requires npTDMS (pip install 'orbitsr[tdms]')",
)
def test_tdms_round_trip(tmp_path, original):
    from nptdms import ChannelObject, TdmsWriter

    path = tmp_path / "rig.tdms"
    with TdmsWriter(path) as writer:
        writer.write_segment([ChannelObject("rig", k, v) for k, v in columns(original).items()])
    m = mapping("rig/Time_s")
    for spec in m["channels"].values():
        if "column" in spec:
            spec["column"] = "rig/" + spec["column"]
        else:
            spec["columns"] = ["rig/" + c for c in spec["columns"]]
    run, _ = convert(path, m)
    assert_same(run, original)


def _csv(tmp_path, cols):
    path = tmp_path / "x.csv"
    pd.DataFrame(cols).to_csv(path, index=False)
    return path


def test_a_missing_channel_lists_the_channels_and_suggests(tmp_path, original):
    path = _csv(tmp_path, columns(original))
    m = mapping()
    m["channels"]["/sun/y"]["column"] = "SunProxY_mu"
    with pytest.raises(ConvertError) as info:
        convert(path, m)
    msg = str(info.value)
    assert "no channel 'SunProxY_mu'" in msg and "LSS_rpm" in msg
    assert "Did you mean 'SunProxY_um'?" in msg


def test_unknown_units_and_paths_in_the_map(tmp_path, original):
    path = _csv(tmp_path, columns(original))
    m = mapping()
    m["channels"]["/sun/y"]["units"] = "inch"
    with pytest.raises(ConvertError, match="'inch'"):
        convert(path, m)
    m = mapping()
    m["channels"]["/sun/x"] = {"column": "SunProxY_um"}
    with pytest.raises(ConvertError, match="Did you mean"):
        convert(path, m)


def test_time_units_are_read_or_refused_never_guessed(tmp_path, original):
    cols = columns(original)
    cols["Time_ms"] = cols.pop("Time_s") * 1e3
    path = _csv(tmp_path, cols)
    m = mapping("Time_ms")
    m["run"]["time_units"] = "ms"
    run, _ = convert(path, m)
    assert run.sample_rate_hz == pytest.approx(original.sample_rate_hz)
    m["run"]["time_units"] = "msec"
    with pytest.raises(ConvertError, match="time_units = 'msec'"):
        convert(path, m)


def test_lengths_that_differ_are_refused(tmp_path, original):
    cols = columns(original)
    path = tmp_path / "x.mat"
    cols["LSS_rpm"] = cols["LSS_rpm"][:-3]
    scipy.io.savemat(path, cols)
    with pytest.raises(ConvertError, match="same length"):
        convert(path, mapping())


def test_jitter_is_refused_unless_resampled(tmp_path, original):
    cols = columns(original)
    rng = np.random.default_rng(0)
    cols["Time_s"] = cols["Time_s"] + rng.uniform(-1e-4, 1e-4, cols["Time_s"].size)
    path = _csv(tmp_path, cols)
    with pytest.raises(ConvertError, match=r"not uniform.*--resample"):
        convert(path, mapping())
    run, notes = convert(path, mapping(), resample_hz=100.0)
    assert run.sample_rate_hz == 100.0
    assert any("resampled" in n for n in notes)
    # 0.1 ms of jitter in 10 ms steps: interpolation moves each sample by at most 1 % of
    # the step-to-step change (2 µm noise: ~0.1 µm), far less on average
    n = min(run.n_samples, original.n_samples)
    err = run.sun_z[5 : n - 5] - original.sun_z[5 : n - 5]
    assert np.abs(err).max() < 3e-7
    assert np.sqrt(np.mean(err**2)) < 5e-8


def test_gaps_become_dropouts(tmp_path, original):
    cols = columns(original)
    keep = np.ones(original.n_samples, bool)
    keep[500:520] = False
    path = _csv(tmp_path, {k: v[keep] for k, v in cols.items()})
    run, notes = convert(path, mapping())
    assert run.n_samples == original.n_samples
    assert run.dropout_counts["/sun/y"] == 20
    assert any("gaps" in n for n in notes)
    good = ~np.isnan(run.sun_y)
    np.testing.assert_allclose(run.sun_y[good], original.sun_y[good], atol=1e-15)


def test_suggest_maps_the_usual_names(tmp_path, original):
    cols = columns(original)
    path = _csv(
        tmp_path,
        {
            "time": cols["Time_s"],
            "sun_y": cols["SunProxY_um"],
            "SunProxZ": cols["SunProxZ_um"],
            "LSS_rpm": cols["LSS_rpm"],
        },
    )
    text = suggest_map(path)
    assert 'time = "time"' in text
    assert '"/sun/y" = { column = "sun_y"' in text
    assert '"/sun/z" = { column = "SunProxZ"' in text
    assert '"/speed/main_shaft" = { column = "LSS_rpm", units = "rpm" }' in text


def test_cli_convert_then_discover(tmp_path, original):
    import tomllib  # noqa: F401  (the map is TOML)

    path = tmp_path / "rig.csv"
    pd.DataFrame(columns(original)).to_csv(path, index=False, float_format="%.17g")
    cli = CliRunner()
    suggested = cli.invoke(main, ["convert", str(path), "--suggest"])
    assert suggested.exit_code == 0 and "[channels]" in suggested.output
    map_path = tmp_path / "map.toml"
    m = mapping()
    lines = ["[run]", 'time = "Time_s"', "[gearbox]"]
    lines += [f"{k} = {v}" for k, v in GEARBOX.items()]
    lines += ["[channels]"]
    for p, spec in m["channels"].items():
        inner = ", ".join(f"{k} = {v!r}".replace("'", '"') for k, v in spec.items())
        lines.append(f'"{p}" = {{ {inner} }}')
    map_path.write_text("\n".join(lines) + "\n")
    out = tmp_path / "rig.h5"
    result = cli.invoke(main, ["convert", str(path), "--map", str(map_path), "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert_same(open_run(out), original)
    again = cli.invoke(main, ["convert", str(path), "--map", str(map_path), "-o", str(out)])
    assert again.exit_code == 2 and "--force" in again.stderr
    assert cli.invoke(main, ["discover", str(out)]).exit_code == 0


# -- convert --suggest (issue 18 item 1) ---------------------------------------------------


class _Names(SourceTable):
    """An in-memory table: any channel names, for --suggest."""

    format_name = "memory"

    def __init__(self, names, path="rig.csv"):
        super().__init__(Path(path))
        self.names = list(names)

    @property
    def channels(self):
        return self.names

    def _read(self, name):
        return np.zeros(3)


def _channel_units(text: str) -> dict[str, tuple[str, str | None]]:
    doc = tomllib.loads(text)
    return {p: (s["column"], s.get("units")) for p, s in doc["channels"].items()}


@pytest.mark.parametrize(
    ("column", "path", "unit"),
    [
        ("Torque_kNm", "/loads/torque", "kN·m"),
        ("Torque_Nm", "/loads/torque", "N·m"),
        ("Torque [kN·m]", "/loads/torque", "kN·m"),
        ("Bending_Y_kNm", "/loads/bending_y", "kN·m"),
        ("SunProxY_mm", "/sun/y", "mm"),
        ("SunProxY_um", "/sun/y", "um"),
        ("LSS_rpm", "/speed/main_shaft", "rpm"),
        ("LSS_radps", "/speed/main_shaft", "rad/s"),
        ("LSS_rad_s", "/speed/main_shaft", "rad/s"),
        ("LSS_Hz", "/speed/main_shaft", "Hz"),
        ("Sun_speed_rpm", "/speed/sun", "rpm"),
    ],
)
def test_suggest_reads_the_unit_from_every_usual_suffix(column, path, unit):
    text = suggest_map(_Names(["Time_s", column]))
    got = _channel_units(text)
    assert got[path] == (column, unit)
    assert "CHECK" not in text.split(column)[1].splitlines()[0]


def test_unit_from_name_knows_forces_and_temperatures():
    assert unit_from_name("PB_A_up_N") == ("bearing_load", "N")
    assert unit_from_name("PB_A_up_kN") == ("bearing_load", "kN")
    assert unit_from_name("Oil_degC") == ("temperature", "degC")
    assert unit_from_name("Sun_nm") is None  # nanometres, or a careless N·m: never guessed
    assert unit_from_name("Speedometer") is None


def test_suggest_marks_a_load_without_a_unit_and_a_unit_of_the_wrong_quantity():
    text = suggest_map(_Names(["Time_s", "SunY_um", "SunZ_um", "LSS_rpm", "Torque", "bend_y_kN"]))
    lines = {ln.split(" = ")[0]: ln for ln in text.splitlines() if ln.startswith('"/')}
    assert "# CHECK: unit unknown" in lines['"/loads/torque"']
    assert 'units = "N·m"' in lines['"/loads/torque"']
    assert "# CHECK: the name says kN" in lines['"/loads/bending_y"']
    assert "CHECK" not in lines['"/sun/y"']


def test_suggest_does_not_list_the_time_column_as_not_mapped():
    text = suggest_map(_Names(["Time_ms", "SunY_um", "SunZ_um", "LSS_rpm", "Oil_degC"]))
    doc = tomllib.loads(text)
    assert doc["run"]["time"] == "Time_ms" and doc["run"]["time_units"] == "ms"
    not_mapped = [ln for ln in text.splitlines() if ln.startswith("# not mapped")]
    assert not_mapped == ["# not mapped: Oil_degC"]


def test_suggest_then_convert_with_the_map_unedited_stores_newton_metres(tmp_path):
    n = 500
    t = np.arange(n) / 100.0
    source = tmp_path / "rig.csv"
    pd.DataFrame(
        {
            "Time_s": t,
            "SunProxY_um": 50 * np.sin(t),
            "SunProxZ_um": 50 * np.cos(t),
            "LSS_rpm": np.full(n, 22.1),
            "Torque_kNm": np.full(n, 325.0),
        }
    ).to_csv(source, index=False)
    cli = CliRunner()
    suggested = cli.invoke(main, ["convert", str(source), "--suggest"])
    assert suggested.exit_code == 0, suggested.output
    map_path = tmp_path / "rig.map.toml"
    map_path.write_text(suggested.stdout, encoding="utf-8")
    out = tmp_path / "rig.h5"
    result = cli.invoke(main, ["convert", str(source), "--map", str(map_path), "-o", str(out)])
    assert result.exit_code == 0, result.output
    run = open_run(out)
    np.testing.assert_allclose(run["/loads/torque"], 325e3)
    np.testing.assert_allclose(run.sun_y, 50e-6 * np.sin(t), atol=1e-15)
    np.testing.assert_allclose(run["/speed/main_shaft"], 22.1 * RPM)


HOSTILE_NAMES = [
    'Sun"Y_um',
    "SunZ\\um",
    "LSS\nrpm",
    "Torque\t_kNm",
    "ünïcødé_sun_y",
    "名前",
    "a\x00b",
    "\x7f\x1b[31mred",
    "'''",
    '"""',
    "# not a comment",
    "x = 1",
    "[channels]",
    "\\u0041",
    "trailing\\",
    "\ud800lone",
    "",
    " ",
]


def test_suggest_always_emits_valid_toml_that_names_the_columns_as_they_are():
    for k in range(len(HOSTILE_NAMES)):
        names = HOSTILE_NAMES[k:] + HOSTILE_NAMES[:k]
        text = suggest_map(_Names(names, path='we"ird\nname.csv'))
        doc = tomllib.loads(text)  # never raises
        for spec in doc["channels"].values():
            assert spec["column"] in names
        if "time" in doc["run"]:
            assert doc["run"]["time"] in names


def test_suggest_on_a_csv_with_hostile_headers_round_trips(tmp_path):
    n = 300
    t = np.arange(n) / 100.0
    source = tmp_path / "rig.csv"
    pd.DataFrame(
        {
            "time": t,
            'sun "y" \\ µm_um': np.sin(t),
            "sun\nz_um": np.cos(t),
            "LSS, main_rpm": np.full(n, 22.1),
        }
    ).to_csv(source, index=False)
    cli = CliRunner()
    suggested = cli.invoke(main, ["convert", str(source), "--suggest"])
    assert suggested.exit_code == 0, suggested.output
    doc = tomllib.loads(suggested.stdout)
    assert doc["channels"]["/sun/y"]["column"] == 'sun "y" \\ µm_um'
    assert doc["channels"]["/sun/z"]["column"] == "sun\nz_um"
    map_path = tmp_path / "m.toml"
    map_path.write_text(suggested.stdout, encoding="utf-8")
    out = tmp_path / "r.h5"
    result = cli.invoke(main, ["convert", str(source), "--map", str(map_path), "-o", str(out)])
    assert result.exit_code == 0, result.output
    np.testing.assert_allclose(open_run(out).sun_z, 1e-6 * np.cos(t), atol=1e-15)


# -- what convert refuses (issue 19 items 12-14) --------------------------------------------

MAP_HEAD = """[run]
time = "time"
{run}
[gearbox]
ring_teeth = 99
planet_teeth = 39
sun_teeth = 21
n_planets = {n_planets}
pressure_angle_deg = 20.0
[channels]
"/sun/y" = {{ column = "y", units = "um"{scale} }}
"/sun/z" = {{ column = "z", units = "um" }}
"/speed/main_shaft" = {{ column = "rpm", units = "rpm" }}
"""


def _rig(tmp_path, y_cells=None, n=400) -> Path:
    """A small rig CSV; ``y_cells`` replaces cells of column y: {row: raw text}."""
    t = np.arange(n) / 100.0
    rows = ["time,y,z,rpm"]
    for k in range(n):
        y = (y_cells or {}).get(k, f"{50 * np.sin(t[k]):.6f}")
        rows.append(f"{t[k]:.2f},{y},{50 * np.cos(t[k]):.6f},22.1")
    path = tmp_path / "rig.csv"
    path.write_bytes(("\n".join(rows) + "\n").encode("utf-8"))
    return path


def _convert(tmp_path, source, run="", n_planets="3", scale="", extra=()):
    map_path = tmp_path / "rig.map.toml"
    map_path.write_text(MAP_HEAD.format(run=run, n_planets=n_planets, scale=scale))
    out = tmp_path / "rig.h5"
    digest = {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in (source, map_path)}
    result = CliRunner().invoke(
        main, ["convert", str(source), "--map", str(map_path), "-o", str(out), *extra]
    )
    assert digest == {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in digest}
    return result, out


def assert_refused(result, out, *words):
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error: "), result.stderr
    assert "unexpected" not in lines[0]
    for word in words:
        assert word in lines[0], (word, lines[0])
    assert not out.exists()
    assert not list(out.parent.glob(".*.part"))
    return lines[0]


@pytest.mark.parametrize(
    ("cells", "shown"),
    [
        ({7: "abc"}, "'abc'"),
        ({7: '"1,5"', 9: "x"}, "'1,5'"),
        ({7: "\x00"}, "'\\x00'"),
        ({7: "1.5.3", 100: "--", 200: "12abc"}, "'1.5.3'"),
    ],
)
def test_non_numeric_cells_are_refused_naming_the_column_count_and_first_row(
    tmp_path, cells, shown
):
    result, out = _convert(tmp_path, _rig(tmp_path, cells))
    line = assert_refused(result, out, "rig.csv", "column 'y'", "data row 8", shown)
    assert f"{len(cells)} cell" in line
    if "1,5" in shown:
        assert "decimal comma" in line
    assert "rig.h5" not in line  # the output is not to blame


def test_empty_and_nan_cells_are_dropouts(tmp_path):
    result, out = _convert(tmp_path, _rig(tmp_path, {7: "", 8: "NaN", 9: "nan"}))
    assert result.exit_code == 0, result.output
    assert open_run(out).dropout_counts["/sun/y"] == 3


def test_an_infinite_cell_blames_the_source_not_the_output(tmp_path):
    result, out = _convert(tmp_path, _rig(tmp_path, {7: "inf"}))
    line = assert_refused(result, out, "rig.csv", "/sun/y", "column 'y'")
    assert "rig.h5" not in line


@pytest.mark.parametrize(
    ("run", "scale", "words"),
    [
        ("", ", scale = nan", ["scale = nan", "finite"]),
        ("", ", scale = inf", ["scale = inf", "finite"]),
        ("", ", scale = 0", ["scale = 0", "other than 0"]),
        ("", ', scale = "1000"', ["scale = '1000'", "a string", "expected a number"]),
        ("test_case = 5", "", ["test_case = 5", "an integer", 'test_case = "5"']),
        ("description = [1, 2]", "", ["description", "expected a string"]),
        ("source = 3.5", "", ["source = 3.5", "expected a string"]),
        ('source = "measurd"', "", ["source = 'measurd'", "Did you mean 'measured'"]),
        ("sample_rate_hz = nan", "", ["sample_rate_hz = nan", "finite"]),
        ("non_torque_load_kN = inf", "", ["non_torque_load_kN = inf", "finite"]),
        ('time_units = "us"\ntime_units2 = 1', "", ["unknown key 'time_units2'"]),
    ],
)
def test_map_values_of_the_wrong_kind_are_refused(tmp_path, run, scale, words):
    result, out = _convert(tmp_path, _rig(tmp_path), run=run, scale=scale)
    line = assert_refused(result, out, "map", *words)
    assert "rig.h5" not in line


def test_a_string_test_case_is_written_and_read_back(tmp_path):
    result, out = _convert(tmp_path, _rig(tmp_path), run='test_case = "5"')
    assert result.exit_code == 0, result.output
    assert open_run(out).test_case == "5"


def test_time_units_us_is_read(tmp_path):
    source = _rig(tmp_path)
    text = source.read_text().splitlines()
    body = [f"{float(r.split(',')[0]) * 1e6:.0f}," + r.split(",", 1)[1] for r in text[1:]]
    source.write_text("\n".join([text[0], *body]) + "\n")
    result, out = _convert(tmp_path, source, run='time_units = "us"')
    assert result.exit_code == 0, result.output
    assert open_run(out).sample_rate_hz == 100.0


@pytest.mark.parametrize(
    ("n_planets", "words"),
    [
        ("100000000", ["n_planets = 100000000", "range 1 to 24"]),
        ("1e8", ["n_planets = 100000000.0", "a float", "expected an integer"]),
        ("0", ["n_planets = 0", "range 1 to 24"]),
        ("true", ["n_planets = True", "a boolean"]),
    ],
)
def test_absurd_gearbox_values_are_refused_at_once(tmp_path, n_planets, words):
    import tracemalloc

    # "at once": refused before anything sized by the absurd value is built (10^8
    # planets would be ~1 GB); traced memory, not wall time, which a loaded machine skews
    tracemalloc.start()
    try:
        result, out = _convert(tmp_path, _rig(tmp_path), n_planets=n_planets)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert_refused(result, out, "map [gearbox]", *words)
    assert peak < 16e6, peak


def test_a_resample_rate_that_would_make_a_huge_grid_is_refused(tmp_path):
    result, out = _convert(tmp_path, _rig(tmp_path), extra=("--resample", "1e9"))
    assert_refused(result, out, "rig.csv", "at most 10 per row", "--resample")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="POSIX FIFOs")
@pytest.mark.parametrize("which", ["source", "map"])
def test_a_fifo_is_refused_at_once_never_read(tmp_path, which):
    """A FIFO with no writer blocks whoever opens it: run in a subprocess with a timeout."""
    source = _rig(tmp_path)
    map_path = tmp_path / "m.toml"
    map_path.write_text(MAP_HEAD.format(run="", n_planets=3, scale=""))
    fifo = tmp_path / ("pipe.csv" if which == "source" else "pipe.toml")
    os.mkfifo(fifo)
    args = [str(fifo), "--suggest"] if which == "source" else [str(source), "--map", str(fifo)]
    out = subprocess.run(
        [sys.executable, "-m", "orbitsr.cli", "convert", *args, "-o", str(tmp_path / "o.h5")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip() == (
        f"Error: {fifo}: is a FIFO (named pipe), not a regular file: "
        + (
            "convert reads a CSV, .mat or .tdms file (save the stream to a file first)"
            if which == "source"
            else "expected a TOML map file"
        )
    )


def test_a_scale_that_overflows_is_refused_without_a_runtime_warning(tmp_path):
    result, target = _convert(tmp_path, _rig(tmp_path, {7: "1e300"}), scale=", scale = 1e20")
    assert_refused(result, target, "rig.csv", "'/sun/y' value 1e+300", "too large for a float")
    assert "RuntimeWarning" not in result.output
