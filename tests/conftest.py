"""Shared fixtures: a GRC gearbox, runs with known content, raw run files.

``raw_run_file`` writes files with h5py directly (not through orbitsr), the way
another tool would, so the reader is tested against the contract and not
against our own writer.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

from orbitsr.run import Gearbox, Run

RPM = 2.0 * math.pi / 60.0
GRC = Gearbox(ring_teeth=99, planet_teeth=39, sun_teeth=21, n_planets=3, pressure_angle_deg=20.0)


@pytest.fixture
def grc() -> Gearbox:
    return GRC


def known_run(
    seconds: float = 20.0,
    fs: float = 100.0,
    rpm: float = 22.1,
    *,
    bearings: bool = True,
    name: str = "<memory>",
) -> Run:
    """A run whose every value is a closed-form function of time."""
    n = round(seconds * fs)
    t = np.arange(n) / fs
    wc = rpm * RPM
    y = 50e-6 * np.sin(wc * t + 0.3) + 10e-6 * np.sin(2 * wc * t)
    z = 50e-6 * np.cos(wc * t + 0.3) + 10e-6 * np.cos(2 * wc * t)
    data: dict[str, Any] = {
        "/sun/y": y,
        "/sun/z": z,
        "/speed/main_shaft": np.full(n, wc),
        "/loads/torque": np.full(n, 325e3),
        "/time": t + 1000.0,
    }
    if bearings:
        k = 1.0 + 0.05 * np.cos(wc * t[:, None] - GRC.planet_angles_rad[None, :])
        rows = np.array([1.15, 0.85])
        data["/planet_bearing/tangential"] = (
            1e4 * k[:, :, None, None] * rows[None, None, :, None] * np.ones((1, 1, 1, 6))
        )
    return Run(
        gearbox=GRC,
        sample_rate_hz=fs,
        data=data,
        source="synthetic",
        test_case="rated torque",
        non_torque_load_kN=0.0,
        name=name,
    )


@pytest.fixture
def run() -> Run:
    return known_run()


Mutator = Callable[[h5py.File], None]


def write_raw(path: Path, mutate: Mutator | None = None, n: int = 200, fs: float = 100.0) -> Path:
    """Write a minimal valid run file with h5py, then let ``mutate`` break it."""
    t = np.arange(n) / fs
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "orbitsr-run"
        f.attrs["format_version"] = 1
        f.attrs["sample_rate_hz"] = fs
        g = f.create_group("gearbox")
        g.attrs["ring_teeth"] = 99
        g.attrs["planet_teeth"] = 39
        g.attrs["sun_teeth"] = 21
        g.attrs["n_planets"] = 3
        g.attrs["pressure_angle_deg"] = 20.0
        f["sun/y"] = 1e-5 * np.sin(2 * np.pi * 0.37 * t)
        f["sun/z"] = 1e-5 * np.cos(2 * np.pi * 0.37 * t)
        f["speed/main_shaft"] = np.full(n, 22.1)  # rpm, the contract's default unit
        if mutate is not None:
            mutate(f)
    return path


@pytest.fixture
def raw_run_file(tmp_path: Path) -> Callable[..., Path]:
    def make(mutate: Mutator | None = None, name: str = "run.h5", **kwargs: Any) -> Path:
        return write_raw(tmp_path / name, mutate, **kwargs)

    return make
