"""The command line: help, version, inspect, and errors as one line with exit 2."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

import orbitsr
from orbitsr.cli import main
from orbitsr.io import write_run
from tests.conftest import known_run

DATASETS = Path(__file__).resolve().parents[1] / "datasets"


@pytest.fixture
def cli():
    return CliRunner()


@pytest.fixture
def run_file(tmp_path):
    return write_run(known_run(seconds=30.0), tmp_path / "rated.h5")


def test_help_teaches_where_to_start(cli):
    result = cli.invoke(main, ["--help"])
    assert result.exit_code == 0
    assert "orbitsr inspect" in result.output
    assert "inspect" in result.output


def test_version(cli):
    result = cli.invoke(main, ["--version"])
    assert result.exit_code == 0
    assert orbitsr.__version__ in result.output


def test_inspect_prints_channels_and_kinematics(cli, run_file):
    result = cli.invoke(main, ["inspect", str(run_file)])
    assert result.exit_code == 0, result.output
    out = result.output
    assert "3000 samples at 100 Hz" in out
    assert "/planet_bearing/tangential" in out
    assert "36.4650" in out  # mesh at 22.1 rpm
    assert "0.3683" in out  # carrier
    assert "rated torque" in out


def test_inspect_json_contract(cli, run_file, tmp_path):
    out = tmp_path / "out" / "inspect.json"
    result = cli.invoke(main, ["inspect", str(run_file), "--json", str(out)])
    assert result.exit_code == 0, result.output
    doc = json.loads(out.read_text())
    assert doc["schema"] == "orbitsr.inspect/1"
    assert doc["sample_rate_hz"] == 100.0
    assert doc["n_samples"] == 3000
    kin = doc["kinematics"]
    assert kin["carrier_hz"] == pytest.approx(0.36833, abs=1e-5)
    assert kin["sun_hz"] == pytest.approx(2.1048, abs=1e-4)
    assert kin["sun_rel_carrier_hz"] == pytest.approx(1.7365, abs=1e-4)
    assert kin["planet_rel_carrier_hz"] == pytest.approx(0.9350, abs=1e-4)
    assert kin["mesh_hz"] == pytest.approx(36.465, abs=1e-6)
    assert doc["speed"]["mean_rpm"] == pytest.approx(22.1)
    dropouts = {c["path"]: c["dropouts"] for c in doc["channels"]}
    assert dropouts["/sun/y"] == 0


def test_inspect_reports_dropouts(cli, tmp_path):
    base = known_run(seconds=10.0)
    y = base.sun_y.copy()
    y[10:15] = float("nan")
    path = write_run(base.with_data(data={"/sun/y": y}), tmp_path / "gappy.h5")
    out = tmp_path / "i.json"
    result = cli.invoke(main, ["inspect", str(path), "--json", str(out)])
    assert result.exit_code == 0
    dropouts = {c["path"]: c["dropouts"] for c in json.loads(out.read_text())["channels"]}
    assert dropouts["/sun/y"] == 5


def test_library_error_is_one_line_and_exit_2(cli, tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_text("not hdf5")
    result = cli.invoke(main, ["inspect", str(bad)])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(f"Error: {bad}: is not an HDF5 file")
    assert "Traceback" not in result.output
    assert result.stdout == ""


def test_missing_file_is_an_error_not_a_traceback(cli, tmp_path):
    result = cli.invoke(main, ["inspect", str(tmp_path / "none.h5")])
    assert result.exit_code == 2
    assert result.stderr.startswith("Error: ")
    assert "does not exist" in result.stderr


def test_failed_inspect_writes_no_json(cli, tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_text("x")
    out = tmp_path / "i.json"
    result = cli.invoke(main, ["inspect", str(bad), "--json", str(out)])
    assert result.exit_code == 2
    assert not out.exists()


def test_debug_shows_the_traceback(cli, tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_text("x")
    result = cli.invoke(main, ["--debug", "inspect", str(bad)])
    assert result.exit_code == 2
    assert "Traceback" in result.stderr
    assert "Error: " in result.stderr


def test_usage_errors_exit_2(cli):
    assert cli.invoke(main, ["inspect"]).exit_code == 2
    assert cli.invoke(main, ["inspekt"]).exit_code == 2


def test_the_library_prints_nothing_itself():
    """Warnings of orbitsr's loggers reach no terminal unless the caller configures logging."""
    import subprocess
    import sys

    code = "import logging, orbitsr; logging.getLogger('orbitsr.sim.dynamic').warning('w')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0 and out.stderr == ""


def test_no_output_may_overwrite_an_input(tmp_path):
    """--json, --csv or -o pointed at an input is refused before anything runs (issue 19)."""
    import hashlib
    import shutil

    run = tmp_path / "in.h5"
    shutil.copy(DATASETS / "grc-rated.h5", run)
    other = tmp_path / "model.h5"
    shutil.copy(DATASETS / "grc-flexible-model.h5", other)
    case = tmp_path / "mine.truth.json"
    case.write_text('[mine]\nextends = "grc-rated"\n')
    digest = {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in (run, other, case)}
    attempts = [
        ["inspect", str(run), "--json", str(tmp_path / "." / "in.h5")],
        ["discover", str(run), "--json", str(run)],
        ["gap", str(run), str(other), "--json", str(other)],
        ["compare", str(run), str(other), "--csv", str(run)],
        ["synth", "mine", "--case-file", str(case), "-o", str(tmp_path / "mine.h5"), "--force"],
    ]
    for args in attempts:
        result = CliRunner().invoke(main, args)
        assert result.exit_code == 2, (args, result.output)
        assert "refusing to overwrite" in result.output, result.output
    assert digest == {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in digest}


@pytest.mark.slow
@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_a_signal_during_a_long_write_leaves_nothing(tmp_path, sig):
    """SIGTERM or Ctrl-C while synth writes: one 'Interrupted' line, exit 130, no files."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "long.h5"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "orbitsr.cli",
            "synth",
            "grc-rated",
            "-o",
            str(out),
            "--seconds",
            "20000",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # a hang guard only: the write starts after ~11 s of simulation on an idle machine
    deadline = time.monotonic() + 300
    while not list(tmp_path.glob(".*.part")) and time.monotonic() < deadline:
        time.sleep(0.05)  # wait until the run file is being written
    assert list(tmp_path.glob(".*.part")), "the write never started"
    proc.send_signal(getattr(signal, sig))
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "Interrupted"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "args",
    [
        ["synth", "grc-rated", "-o", "x.h5", "--seconds", "nan"],
        ["synth", "grc-rated", "-o", "x.h5", "--seconds", "inf"],
        ["synth", "grc-rated", "-o", "x.h5", "--seed", "-1"],
        ["batch", "datasets/grc-rated.h5", "--window", "inf"],
        ["batch", "datasets/grc-rated.h5", "--window", "nan"],
        ["discover", "datasets/grc-rated.h5", "--max-seconds", "nan"],
    ],
)
def test_absurd_option_values_are_refused_plainly(args, tmp_path, monkeypatch):
    monkeypatch.chdir(Path(__file__).resolve().parents[1])
    args = [str(tmp_path / a) if a == "x.h5" else a for a in args]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 2
    assert "Invalid value" in result.output and "unexpected" not in result.output
    assert not (tmp_path / "x.h5").exists()


def test_percent_changes_never_read_minus_zero():
    from orbitsr.cli.app import _percent

    assert [_percent(x) for x in (-0.3, 0.4, 12.6, -27.2, float("nan"), None)] == [
        "0 %",
        "0 %",
        "+13 %",
        "-27 %",
        "n/a",
        "n/a",
    ]


def test_json_into_a_new_folder_creates_it(tmp_path):
    """The documented choice (docs/errors.md): the folder is made, as --report DIR does."""
    out = tmp_path / "new" / "deeper" / "i.json"
    result = CliRunner().invoke(
        main, ["inspect", str(DATASETS / "grc-rated.h5"), "--json", str(out)]
    )
    assert result.exit_code == 0, result.output
    assert json.loads(out.read_text())["schema"] == "orbitsr.inspect/1"


RATED_NAMES = [
    "carrier_1p",
    "main_shaft_2p",
    "planet_runout",
    "sun_2p",
    "main_shaft_4p",
    "mesh",
    "main_shaft_6p",
    "mesh_sideband_plus_1p",
    "mesh_sideband_minus_1p",
    "mesh_sideband_minus_2p",
]


def _whole(name: str, text: str) -> bool:
    import re

    return re.search(rf"(?<![\w…]){re.escape(name)}(?![\w…])", text) is not None


def test_discover_at_80_columns_keeps_every_name_whole_and_answers_first():
    """Issue 18 items 5 and 8: no 'carri…', two sideband names, the answer on top."""
    result = CliRunner().invoke(
        main, ["discover", str(DATASETS / "grc-rated.h5")], env={"COLUMNS": "80"}
    )
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert "…" not in out
    assert [n for n in RATED_NAMES if not _whole(n, out)] == []
    assert not _whole("mesh_sideband", out)  # only the distinct names
    assert max(len(line) for line in out.splitlines() if "│" in line) <= 80
    lines = out.splitlines()
    assert lines[0].startswith(f"{DATASETS / 'grc-rated.h5'}: the sun's orbit")
    assert lines[1].startswith("z = ") and lines[2].startswith("y = ")
    assert lines[3].startswith("R² = 0.997")
    at = {key: out.index(key) for key in ("against the paper's Eqs. 4-5", "Pareto front")}
    assert at["against the paper's Eqs. 4-5"] < at["Pareto front"]
    # E_C next to carrier_1p says where it comes from: the 1p amplitude of Eqs. 4-5 fitted on
    # the data (53.459 µm) / cos 20° = 56.890 µm
    assert "E_C is the carrier_1p amplitude / cos α" in out
    m = re.search(r"(\d+\.\d{3}) µm / cos 20° = (\d+\.\d{3}) µm", out)
    assert m and float(m[2]) == pytest.approx(float(m[1]) / math.cos(math.radians(20)), abs=2e-3)
    assert float(m[2]) == pytest.approx(56.89, abs=0.02)


def test_batch_and_compare_at_80_columns_keep_names_whole(tmp_path):
    cli = CliRunner()
    runs = [str(DATASETS / n) for n in ("grc-rated.h5", "grc-flexible-model.h5")]
    batch = cli.invoke(
        main, ["batch", *runs, "--window", "30", "--workers", "1"], env={"COLUMNS": "80"}
    )
    assert batch.exit_code == 0, batch.output
    assert "…" not in batch.stdout
    assert [n for n in RATED_NAMES[:7] if not _whole(n, batch.stdout)] == []
    assert "grc-flexible-model.h5 #1 (30 s)" in batch.stdout
    compared = cli.invoke(main, ["compare", *runs], env={"COLUMNS": "80"})
    assert compared.exit_code == 0, compared.output
    assert "…" not in compared.stdout
    assert [n for n in RATED_NAMES[:7] if not _whole(n, compared.stdout)] == []


def test_every_option_of_report_and_batch_has_help_text():
    """Issue 18 item 8: `report --seed` and `batch --engine` had none."""
    for command in ("report", "batch"):
        out = CliRunner().invoke(main, [command, "--help"], env={"COLUMNS": "100"}).output
        for param in main.commands[command].params:
            if isinstance(param, click.Option):
                assert param.help, f"{command} {param.opts[0]} has no help text"
                assert " ".join(param.help.split()[:3]) in " ".join(out.split())
