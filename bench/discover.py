"""Cost and accuracy of ``discover`` on simulated GRC runs.

Usage: ``python bench/discover.py [--repeats N] [--seeds N]``.

Prints, for 10 minutes and 1 hour of ``grc-rated`` at 100 Hz:
- the median wall time of ``open_run`` + ``discover`` (file I/O included),
  against a baseline measured in the same run: one least-squares fit of the
  whole kinematic library with ``numpy.linalg.lstsq`` (what a MATLAB script
  would do) on the same samples;
- the same against one chunked least-squares pass of the library (reading
  included: the floor a search over this library pays once);
- each ratio as the median over repeats of the ratio measured within one
  repeat, with its range (the machine is shared: the range is the noise);
- discover's peak traced memory for 1 h (its column cache included) against
  the run's own arrays and against the chunked pass's peak;
- the 1 h / 10 min cost ratio (6 = linear in duration);
- the amplitude error of every truth line over its Cramér–Rao bound σ/√N,
  averaged over lines and seeds (target: under 2).
Targets (issue 4): under 2 s for 10 minutes including I/O, linear growth.

``--process``: the whole process instead (issue 28), what a user runs:
``orbitsr discover RUN --json F`` in a fresh process against the floor, a
fresh process that reads the same run and solves one least-squares fit of the
whole library (:data:`FLOOR`, its columns the library's). Paired (floor, then
discover, in each repeat), on 1 h of ``grc-rated`` at 100 Hz; prints wall
and CPU medians and the median (range) of the per-pair ratios. Target: 1.5×
wall.
"""

from __future__ import annotations

import argparse
import math
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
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


def spread(times: list[float], baseline: list[float]) -> str:
    """Median and range of the per-repeat ratios."""
    r = [a / b for a, b in zip(times, baseline, strict=True)]
    return f"{statistics.median(r):.2f} ({min(r):.2f}-{max(r):.2f})"


def peak_memory(path: Path) -> dict[str, int]:
    """Peak traced bytes of open_run + discover, of the chunked pass, and the run's arrays."""
    out = {}
    jobs = {
        "discover": lambda: discover(open_run(path)),
        "chunked": lambda: chunked_baseline(path),
    }
    for name, job in jobs.items():
        tracemalloc.start()
        job()
        out[name] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    run = open_run(path)
    out["run"] = sum(np.asarray(a).nbytes for a in run.data.values()) + run.time.nbytes
    return out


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


FLOOR = """
import sys
import numpy as np
from orbitsr.io import open_run
from orbitsr.kinematics import Kinematics

run = open_run(sys.argv[1])
theta = Kinematics.from_run(run).carrier_angle
orders = [float(q) for q in sys.argv[2:]]
phi = np.empty((theta.size, 1 + 2 * len(orders)), complex, order="F")
phi[:, 0] = 1.0
for k, q in enumerate(orders):
    phi[:, 1 + 2 * k] = np.exp(1j * q * theta)
    np.conjugate(phi[:, 1 + 2 * k], out=phi[:, 2 + 2 * k])
np.linalg.lstsq(phi, run.sun_z + 1j * run.sun_y, rcond=None)
"""


def floor_command(path: Path) -> list[str]:
    """The fresh-process floor: read the run (orbitsr's reader: h5py and numpy only),
    the carrier angle, one numpy lstsq of the whole library's whirl columns."""
    run = open_run(path)
    kin = Kinematics.from_run(run)
    orders = [
        repr(t.order)
        for t in KinematicLibrary().terms(kin)
        if t.fixed_hz is None and t.frequency_hz(kin) < run.sample_rate_hz / 2
    ]
    return [sys.executable, "-c", FLOOR, str(path), *orders]


def timed(cmd: list[str]) -> tuple[float, float]:
    """Wall and CPU seconds (user + system, the child's own) of one fresh process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def whole_process(repeats: int, seconds: float = 3600.0) -> None:
    """``orbitsr discover RUN --json F`` against the fresh-process lstsq floor, paired."""
    with tempfile.TemporaryDirectory() as tmp:
        path = write_run(simulate(load_case("grc-rated"), seconds=seconds).run, Path(tmp) / "r.h5")
        out = Path(tmp) / "d.json"
        command = floor_command(path)
        pairs = []
        for _ in range(repeats):
            base = timed(command)
            orbitsr = [sys.executable, "-m", "orbitsr.cli"]
            disc = timed([*orbitsr, "discover", str(path), "--json", str(out)])
            out.unlink()
            pairs.append((base, disc))
    for k, what in ((0, "wall"), (1, "CPU")):
        b = [p[0][k] for p in pairs]
        d = [p[1][k] for p in pairs]
        print(
            f"{what:>4}: discover {statistics.median(d):6.2f} s, "
            f"floor {statistics.median(b):6.2f} s, ratio {spread(d, b)}"
        )
    ratio = statistics.median(p[1][0] / p[0][0] for p in pairs)
    columns = 1 + 2 * (len(command) - 4)
    print(
        f"floor: read + carrier angle + numpy.linalg.lstsq of {columns} columns (all BLAS "
        "threads); discover: orbitsr discover RUN --json F, its own threading"
    )
    print(
        f"{seconds / 3600:g} h at 100 Hz, {repeats} pairs, fresh processes; issue 28 target "
        f"1.5x wall: {'met' if ratio <= 1.5 else 'MISSED'} ({ratio:.2f}x)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--process", action="store_true", help="the whole-process comparison")
    args = parser.parse_args()
    if args.process:
        whole_process(args.repeats)
        return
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
            rows.append((label, times, base, chunked))
            if seconds == 600.0:
                for seed in range(args.seeds):
                    s = simulate(case, seconds=seconds, seed=seed)
                    ratios += error_ratios(discover(s.run), s.truth, sigma)
            else:
                memory = peak_memory(path)
    print(
        f"{'run':>7} {'discover+I/O s':>15} {'lstsq s':>8} {'ratio (range)':>18} "
        f"{'chunked s':>10} {'ratio (range)':>18}"
    )
    for label, t, b, c in rows:
        print(
            f"{label:>7} {statistics.median(t):15.3f} {statistics.median(b):8.3f} "
            f"{spread(t, b):>18} {statistics.median(c):10.3f} {spread(t, c):>18}"
        )
    print(
        f"lstsq: numpy.linalg.lstsq of the whole {columns}-column library on the samples "
        "(what a MATLAB script does); chunked: reading plus the normal equations of "
        "the same library built chunk by chunk and one solve. Ratios: median over "
        f"{args.repeats} repeats of each repeat's own ratio, (min-max)."
    )
    one_hour = rows[1]
    met = statistics.median(r / c for r, c in zip(one_hour[1], one_hour[3], strict=True)) <= 2
    print(f"issue 16 target, 1 h at most 2x the chunked pass: {'met' if met else 'MISSED'}")
    mb = {k: v / 2**20 for k, v in memory.items()}
    print(
        f"1 h peak traced memory: discover {mb['discover']:.0f} MB, chunked pass "
        f"{mb['chunked']:.0f} MB, the run's arrays {mb['run']:.0f} MB "
        f"(discover / run {memory['discover'] / memory['run']:.2f})"
    )
    medians = [statistics.median(r[1]) for r in rows]
    print(f"1 h / 10 min cost: {medians[1] / medians[0]:.2f} (6.00 = linear)")
    print(f"10 min under 2 s: {'met' if medians[0] < 2 else 'MISSED'}")
    finite = [r for r in ratios if math.isfinite(r)]
    print(
        f"amplitude error / Cramér-Rao bound over {len(ratios)} amplitudes "
        f"({args.seeds} seeds): mean {statistics.mean(finite):.2f}, "
        f"median {statistics.median(finite):.2f}, max {max(finite):.2f}, "
        f"missed lines {len(ratios) - len(finite)}"
    )


if __name__ == "__main__":
    main()
