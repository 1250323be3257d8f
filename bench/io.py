"""Reading cost: ``open_run`` against a bare h5py read of the same datasets.

Usage: ``python bench/io.py [--repeats N]``. Prints the median wall time of
each and their ratio (the price of validation and unit conversion), for a
10-minute and a 1-hour run at 100 Hz with bearing gauges.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from orbitsr import Gearbox, Run, open_run, write_run


def make(path: Path, seconds: float) -> Path:
    fs, n = 100.0, int(seconds * 100)
    rng = np.random.default_rng(0)
    data = {
        "/sun/y": rng.normal(size=n) * 1e-5,
        "/sun/z": rng.normal(size=n) * 1e-5,
        "/speed/main_shaft": 22.1 * 2 * np.pi / 60 + rng.normal(size=n) * 1e-3,
        "/loads/torque": np.full(n, 3.25e5),
        "/planet_bearing/tangential": 1e4 + rng.normal(size=(n, 3, 2, 6)),
    }
    return write_run(Run(Gearbox(99, 39, 21, 3, 20.0), fs, data), path)


def bare(path: Path) -> None:
    with h5py.File(path, "r") as f:
        for name in (
            "sun/y",
            "sun/z",
            "speed/main_shaft",
            "loads/torque",
            "planet_bearing/tangential",
        ):
            f[name][()]


def median_time(fn, path: Path, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(path)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        print(f"{'run':>8} {'bare h5py s':>12} {'open_run s':>11} {'ratio':>6}")
        for label, seconds in (("10 min", 600), ("1 h", 3600)):
            path = make(Path(tmp) / f"{seconds}.h5", seconds)
            base = median_time(bare, path, args.repeats)
            ours = median_time(open_run, path, args.repeats)
            print(f"{label:>8} {base:12.4f} {ours:11.4f} {ours / base:6.2f}")


if __name__ == "__main__":
    main()
