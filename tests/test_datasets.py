"""The bundled examples load, and regenerate to the same content."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from orbitsr import Kinematics, open_run

DATASETS = Path(__file__).resolve().parents[1] / "datasets"


def _maker():
    spec = importlib.util.spec_from_file_location("make_examples", DATASETS / "make_examples.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_example_regenerates_identically():
    committed = open_run(DATASETS / "grc-rated.h5")
    fresh = _maker().grc_rated()
    assert committed.gearbox == fresh.gearbox
    for path, values in fresh.data.items():
        np.testing.assert_array_equal(committed[path], values)


def test_example_is_the_grc_at_rated_speed():
    run = open_run(DATASETS / "grc-rated.h5")
    kin = Kinematics.from_run(run)
    assert kin.carrier_rpm == pytest.approx(22.1, rel=1e-12)
    assert run.duration_s == 60.0
    assert run["/planet_bearing/tangential"].shape == (6000, 3, 2, 6)


def test_datasets_folder_stays_small():
    total = sum(p.stat().st_size for p in DATASETS.rglob("*") if p.is_file())
    assert total < 5 * 2**20
