"""Cost and accuracy of ``discover`` on simulated GRC runs.

Usage: ``python bench/discover.py [--repeats N] [--seeds N]``.

Prints, for 10 minutes and 1 hour of ``grc-rated`` at 100 Hz:
- the median wall time of ``open_run`` + ``discover`` (file I/O included),
  against a baseline measured in the same run: one least-squares fit of the
  whole kinematic library with ``numpy.linalg.lstsq`` (what a MATLAB script
  would do) on the same samples;
- the same against one chunked least-squares pass of the library (reading
  included: the floor a search over this library pays once);
- the 1 h / 10 min cost ratio (6 = linear in duration);
- the amplitude error of every truth line over its Cramér–Rao bound σ/√N,
  averaged over lines and seeds (target: under 2).
Targets (issue 4): under 2 s for 10 minutes including I/O, linear growth.
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from orbitsr import Kinematics, open_run
from orbitsr.discovery import discover
from orbitsr.io import write_run
from orbitsr.library import KinematicLibrary
from orbitsr.search.linear import Data, Gram, design
from orbitsr.sim import load_case, simulate


def lstsq_baseline(run) -> float:
    kin = Kinematics.from_run(run)
    terms = KinematicLibrary().terms(kin)
    terms = [t for t in terms if t.frequency_hz(kin) < run.sample_rate_hz / 2]
    t0 = time.perf_counter()
    phi = design(terms, kin.carrier_angle, run.time)
    np.linalg.lstsq(phi, run.sun_z + 1j * run.sun_y, rcond=None)
    return time.perf_counter() - t0


def chunked_baseline(path: Path) -> tuple[float, int]:
    """One chunked least-squares pass of the whole library, reading included (a fresh
    read, the normal equations built chunk by chunk, one solve): the floor any
    search over this library has to pay once. Returns (seconds, columns)."""
    t0 = time.perf_counter()
    run = open_run(path)
    kin = Kinematics.from_run(run)
    terms = [
        t for t in KinematicLibrary().terms(kin) if t.frequency_hz(kin) < run.sample_rate_hz / 2
    ]
    data = Data(w=run.sun_z + 1j * run.sun_y, theta_c=kin.carrier_angle, t=run.time)
    Gram(data, terms).fit(range(len(terms)))
    return time.perf_counter() - t0, 1 + 2 * len(terms)


def error_ratios(result, truth, sigma: float) -> list[float]:
    lines: dict[str, list[complex]] = {}
    for c in truth["components"]:
        acc = lines.setdefault(c["component"], [0j, 0j])
        acc[0] += c["forward_amplitude_m"] * np.exp(1j * c["forward_phase_rad"])
        acc[1] += c["backward_amplitude_m"] * np.exp(1j * c["backward_phase_rad"])
    found = {r["component"]: r for r in result.to_dict()["terms"]}
    crb = sigma / math.sqrt(result.n_samples_used)
    out = []
    for comp, (fwd, bwd) in lines.items():
        row = found.get(comp)
        if row is None:
            out.append(float("inf"))
            continue
        out.append(abs(row["amplitude_m"] - abs(fwd)) / crb)
        out.append(abs(row["backward_amplitude_m"] - abs(bwd)) / crb)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    case = load_case("grc-rated")
    sigma = case.sensors.probe_noise_um * 1e-6
    rows = []
    ratios: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, seconds in (("10 min", 600.0), ("1 h", 3600.0)):
            sim = simulate(case, seconds=seconds, seed=0)
            path = write_run(sim.run, Path(tmp) / f"{seconds:g}.h5")
            times, base, chunked = [], [], []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                discover(open_run(path))
                times.append(time.perf_counter() - t0)
                # the baselines under the same one-BLAS-thread rule discover runs with,
                # so the ratio compares the work, not the machine's contention
                with threadpool_limits(limits=1, user_api="blas"):
                    base.append(lstsq_baseline(sim.run))
                    seconds_pass, columns = chunked_baseline(path)
                chunked.append(seconds_pass)
            rows.append(
                (
                    label,
                    statistics.median(times),
                    statistics.median(base),
                    statistics.median(chunked),
                )
            )
            if seconds == 600.0:
                for seed in range(args.seeds):
                    s = simulate(case, seconds=seconds, seed=seed)
                    ratios += error_ratios(discover(s.run), s.truth, sigma)
    print(
        f"{'run':>7} {'discover+I/O s':>15} {'lstsq s':>8} {'ratio':>6} "
        f"{'chunked pass s':>15} {'ratio':>6}"
    )
    for label, t, b, c in rows:
        print(f"{label:>7} {t:15.3f} {b:8.3f} {t / b:6.2f} {c:15.3f} {t / c:6.2f}")
    print(
        f"lstsq: numpy.linalg.lstsq of the whole {columns}-column library on the samples "
        "(what a MATLAB script does); chunked pass: reading plus the normal equations of "
        "the same library built chunk by chunk and one solve. Issue 16 target: 1 h at most "
        "2x a least-squares pass."
    )
    print(f"1 h / 10 min cost: {rows[1][1] / rows[0][1]:.2f} (6.00 = linear)")
    print(f"10 min under 2 s: {'met' if rows[0][1] < 2 else 'MISSED'}")
    finite = [r for r in ratios if math.isfinite(r)]
    print(
        f"amplitude error / Cramér-Rao bound over {len(ratios)} amplitudes "
        f"({args.seeds} seeds): mean {statistics.mean(finite):.2f}, "
        f"median {statistics.median(finite):.2f}, max {max(finite):.2f}, "
        f"missed lines {len(ratios) - len(finite)}"
    )


if __name__ == "__main__":
    main()
