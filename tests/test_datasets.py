"""The bundled examples regenerate to the same content with the commands listed."""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from orbitsr import open_run
from orbitsr.cli import main
from orbitsr.io import read_truth

DATASETS = Path(__file__).resolve().parents[1] / "datasets"


def commands() -> list[list[str]]:
    text = (DATASETS / "README.md").read_text()
    return [shlex.split(m) for m in re.findall(r"`(orbitsr synth [^`]+)`", text)]


def test_every_run_file_has_a_command():
    outputs = {Path(cmd[cmd.index("-o") + 1]).name for cmd in commands()}
    on_disk = {p.name for p in DATASETS.glob("*.h5")}
    assert on_disk and outputs == on_disk


@pytest.mark.parametrize("cmd", commands(), ids=lambda c: c[2])
def test_regenerating_gives_the_same_content(cmd, tmp_path):
    committed = DATASETS / Path(cmd[cmd.index("-o") + 1]).name
    cmd = list(cmd)
    cmd[cmd.index("-o") + 1] = str(tmp_path / committed.name)
    result = CliRunner().invoke(main, cmd[1:])
    assert result.exit_code == 0, result.output
    old, new = open_run(committed), open_run(tmp_path / committed.name)
    assert old.gearbox == new.gearbox
    assert set(old.data) == set(new.data)
    for path in old.data:
        np.testing.assert_array_equal(old[path], new[path])
    for attr in ("sample_rate_hz", "source", "test_case", "non_torque_load_kN"):
        assert getattr(old, attr) == getattr(new, attr)
    assert read_truth(committed) == read_truth(tmp_path / committed.name)
    beside = committed.with_name(committed.stem + ".truth.json")
    assert json.loads(beside.read_text()) == read_truth(committed)


def test_datasets_folder_stays_small():
    total = sum(p.stat().st_size for p in DATASETS.rglob("*") if p.is_file())
    assert total < 5 * 2**20


def test_csv_example_converts_with_its_map_and_regenerates():
    import importlib.util as iu

    from orbitsr.convert import convert, load_map

    run, notes = convert(DATASETS / "rig-example.csv", load_map(DATASETS / "rig-example.map.toml"))
    assert run.n_samples == 4000 and run.sample_rate_hz == 100.0
    assert notes == []
    spec = iu.spec_from_file_location("make_csv", DATASETS / "make_csv_example.py")
    module = iu.module_from_spec(spec)
    spec.loader.exec_module(module)
    before = (DATASETS / "rig-example.csv").read_bytes()
    module.main()
    assert (DATASETS / "rig-example.csv").read_bytes() == before
