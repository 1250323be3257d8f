"""Simulator cost: ``orbitsr synth grc-rated`` for 10 minutes and 1 hour at 100 Hz.

Usage: ``python bench/synth.py [--repeats N] [--dynamic-repeats M]``. Prints the
median wall time of the simulation and of writing its run file (the baseline:
the same bytes any writer must produce), their ratio, and the 1 h / 10 min
cost ratio (6 if the cost is linear in duration). Target (issue 3): 1 h
simulates in under 30 s.

Then the dynamic model (issue 15) on the same case, 10 minutes: the median
time of the integration alone and of the whole simulation with its truth
(mechanisms switched off one at a time on 4 carrier revolutions), and the
ratio to the quasi-static model's time. Target: 10 min in <= 60 s on 2 cores.
The first dynamic run compiles the numba loop (cached on disk afterwards); it
is run once before timing.

``python bench/synth.py --table2`` instead reproduces docs/simulator.md's
Table 2 out of sample with the dynamic model: the rotor lever arm and the
coupling's misalignment slope calibrated on 0 kN and -200 kN, +200 kN
predicted, for both roots of the 2p condition (about a minute).
"""

from __future__ import annotations

import argparse
import copy
import math
import statistics
import tempfile
import time
from pathlib import Path

from scipy.optimize import brentq

from orbitsr.io import write_run
from orbitsr.kinematics import Kinematics
from orbitsr.sim import dynamic, load_case, simulate
from orbitsr.sim.dynamic.truth import fit_lines

PAPER = {-200: (30, 144, -3, -25), 200: (-27, 386, -13, 6)}  # Table 2, % from 0 kN
COLUMNS = ("carrier_1p", "main_shaft_2p", "planet_runout", "sun_2p")


def median(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def _lines(case) -> dict[str, float]:
    """Noise-free line magnitudes sqrt(|F|^2 + |B|^2) on 4 carrier revolutions, m."""
    r = dynamic.respond(case, 4 * 60 / case.operating.rpm)
    kin = Kinematics(case.gearbox.gearbox(), case.operating.rpm * math.pi / 30, 100.0, r.t.size)
    lines, _ = fit_lines(r.probe, r.t, kin)
    return {k: math.hypot(abs(f), abs(b)) for k, (f, b) in lines.items()}


def table2() -> None:
    base = load_case("grc-rated")

    def at(load: float, slope: float, lever: float):
        c = copy.deepcopy(base)
        c.operating.non_torque_load_kN = load
        c.dynamic.coupling_misalignment_mrad_per_kN = [slope, 0.0]
        c.sources["main_shaft_bending"].lever_arm_m = lever
        return c

    ref = _lines(at(0.0, 0.0, 0.5))

    def change(lines: dict[str, float], key: str) -> float:
        return 100.0 * (lines[key] / ref[key] - 1.0)

    print("0 kN lines, um:", {k: round(v * 1e6, 3) for k, v in ref.items()})
    for root, (lo, hi) in {"A": (-0.02, -1e-4), "B": (1e-4, 0.03)}.items():
        slope, lever = 0.5 * (lo + hi), 0.5
        for _ in range(3):  # the two conditions interact weakly: alternate

            def one_p(x: float, s: float = slope) -> float:
                return change(_lines(at(-200.0, s, x)), "carrier_1p") - 30.0

            lever = brentq(one_p, 0.0, 3.0, xtol=1e-3)

            def two_p(x: float, lv: float = lever) -> float:
                return change(_lines(at(-200.0, x, lv)), "main_shaft_2p") - 144.0

            slope = brentq(two_p, lo, hi, xtol=1e-5)
        print(f"root {root}: slope {slope:+.5f} mrad/kN, lever {lever:.3f} m")
        for load in (-200, 200):
            got = _lines(at(float(load), slope, lever))
            model = "  ".join(f"{k} {change(got, k):+7.1f}" for k in COLUMNS)
            print(f"  {load:+d} kN  model: {model}   paper: {PAPER[load]}")
            print(
                f"           4p {change(got, 'main_shaft_4p'):+.0f} %, "
                f"6p {change(got, 'main_shaft_6p'):+.0f} %, "
                f"sun_runout {change(got, 'sun_runout'):+.1f} %"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--dynamic-repeats", type=int, default=3)
    parser.add_argument("--table2", action="store_true", help="Table 2 out of sample instead")
    args = parser.parse_args()
    if args.table2:
        table2()
        return
    case = load_case("grc-rated")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, seconds in (("10 min", 600.0), ("1 h", 3600.0)):
            t_sim, result = median(lambda s=seconds: simulate(case, seconds=s), args.repeats)
            path = Path(tmp) / "run.h5"
            t_write, _ = median(lambda r=result, p=path: write_run(r.run, p), args.repeats)
            rows.append((label, t_sim, t_write))
    print(f"{'run':>7} {'simulate s':>11} {'write s':>8} {'sim/write':>9} {'total s':>8}")
    for label, t_sim, t_write in rows:
        ratio = t_sim / t_write
        print(f"{label:>7} {t_sim:11.3f} {t_write:8.3f} {ratio:9.2f} {t_sim + t_write:8.3f}")
    print(f"1 h / 10 min simulate cost: {rows[1][1] / rows[0][1]:.2f} (6.00 = linear)")
    total = rows[1][1] + rows[1][2]
    print(f"1 h total {total:.2f} s against the 30 s target: {'met' if total < 30 else 'MISSED'}")

    dynamic.simulate(case, seconds=2.0, truth=False)  # compile (or load the cache)
    reps = args.dynamic_repeats
    t_dyn, _ = median(lambda: dynamic.simulate(case, seconds=600.0, truth=False), reps)
    t_truth, _ = median(lambda: dynamic.simulate(case, seconds=600.0, truth=True), reps)
    t_qs = rows[0][1]
    print(
        f"dynamic 10 min: integration {t_dyn:.2f} s, with truth {t_truth:.2f} s "
        f"(medians of {reps})"
    )
    print(
        f"dynamic / quasi-static, 10 min: {t_dyn / t_qs:.1f}x (integration), "
        f"{t_truth / t_qs:.1f}x (with truth)"
    )
    print(
        f"dynamic 10 min with truth against the 60 s target: "
        f"{'met' if t_truth <= 60 else 'MISSED'}"
    )


if __name__ == "__main__":
    main()
