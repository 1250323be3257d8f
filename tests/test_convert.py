"""CSV, MATLAB v5 / v7.3 and TDMS to run files, and back to the same values."""

from __future__ import annotations

import importlib.util

import h5py
import numpy as np
import pandas as pd
import pytest
import scipy.io
from click.testing import CliRunner

from orbitsr import open_run
from orbitsr.cli import main
from orbitsr.convert import ConvertError, convert, suggest_map
from orbitsr.sim import load_case, simulate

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
