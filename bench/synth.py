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
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from orbitsr.io import write_run
from orbitsr.sim import dynamic, load_case, simulate


def median(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--dynamic-repeats", type=int, default=3)
    args = parser.parse_args()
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
