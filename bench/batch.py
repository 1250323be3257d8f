"""Batch throughput and memory: run-minutes per second, worker scaling, 24 h in bounded memory.

Usage: ``python bench/batch.py [--hours 24]``.

1. Throughput: eight 10-minute ``grc-rated`` runs, discovered with 1 and with
   2 local workers (median of 3); run-minutes per second and the 2/1 ratio.
2. Cost against duration: one run of 5, 10 and 20 minutes (expect linear).
3. Memory: a run of ``--hours`` at 100 Hz (written in chunks, analytic orbit
   plus noise), discovered in 10-minute windows by one worker in a fresh
   process; its peak resident memory against the 1 GiB target.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from orbitsr.batch import batch
from orbitsr.discovery import discover
from orbitsr.io import open_run, write_run
from orbitsr.sim import load_case, simulate


def write_long(path: Path, hours: float, fs: float = 100.0) -> None:
    """A long run written chunk by chunk (the writer of a DAQ would do the same)."""
    n = int(hours * 3600 * fs)
    wc = 22.1 * 2 * np.pi / 60
    rng = np.random.default_rng(0)
    with h5py.File(path, "w") as f:
        f.attrs.update(format="orbitsr-run", format_version=1, sample_rate_hz=fs)
        g = f.create_group("gearbox")
        g.attrs.update(
            ring_teeth=99, planet_teeth=39, sun_teeth=21, n_planets=3, pressure_angle_deg=20.0
        )
        y = f.create_dataset("sun/y", (n,), "f8", chunks=(1 << 16,))
        z = f.create_dataset("sun/z", (n,), "f8", chunks=(1 << 16,))
        f["speed/main_shaft"] = 22.1
        step = 1 << 20
        for a in range(0, n, step):
            t = np.arange(a, min(n, a + step)) / fs
            w = 50e-6 * np.exp(-1j * wc * t) + 18e-6 * np.exp(2j * wc * t)
            w += 5e-6 * np.exp(2j * wc * (1 + 99 / 21) * t)
            w += 2e-6 * (rng.standard_normal(t.size) + 1j * rng.standard_normal(t.size))
            y[a : a + t.size], z[a : a + t.size] = w.imag, w.real


MEMORY_PROBE = """
import resource, sys
from orbitsr.batch import batch
r = batch([sys.argv[1]], window_s=600.0, workers=1)
assert not r.failures, r.failures
print(len(r.rows), resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--hours", type=float, default=24.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        case = load_case("grc-rated")
        paths = [
            str(write_run(simulate(case, seconds=600.0, seed=s).run, folder / f"r{s}.h5"))
            for s in range(8)
        ]
        rates = {}
        for workers in (1, 2):
            times = []
            for _ in range(3):
                t0 = time.perf_counter()
                batch(paths, workers=workers)
                times.append(time.perf_counter() - t0)
            rates[workers] = 8 * 10 / statistics.median(times)
            print(f"{workers} worker(s): {rates[workers]:.1f} run-minutes per second")
        print(f"scaling 2/1 workers: {rates[2] / rates[1]:.2f}")
        cost = {}
        for minutes in (5, 10, 20):
            p = write_run(simulate(case, seconds=60.0 * minutes).run, folder / f"d{minutes}.h5")
            t0 = time.perf_counter()
            discover(open_run(p))
            cost[minutes] = time.perf_counter() - t0
        print(
            "cost per run: "
            + ", ".join(f"{m} min {c:.2f} s" for m, c in cost.items())
            + f" (20/5 = {cost[20] / cost[5]:.2f}; 4.00 = linear)"
        )
        long = folder / "long.h5"
        write_long(long, args.hours)
        t0 = time.perf_counter()
        out = subprocess.run(
            [sys.executable, "-c", MEMORY_PROBE, str(long)],
            capture_output=True,
            text=True,
            check=True,
        )
        windows, rss = out.stdout.split()
        dt = time.perf_counter() - t0
        print(
            f"{args.hours:g} h at 100 Hz: {windows} windows in {dt:.1f} s, peak resident "
            f"{float(rss):.0f} MiB ({'under' if float(rss) < 1024 else 'OVER'} 1 GiB)"
        )


if __name__ == "__main__":
    main()
