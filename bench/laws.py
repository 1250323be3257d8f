"""Law search cost: the embedded engine on a 3-variable, 10-run table, complexity ≤ 9.

Usage: ``python bench/laws.py [--repeats N]``. Times the amplitude and phasor
searches of one component (the decomposition of the runs is not included:
it is the gap diagnosis's, benchmarked there) for 1, 2 and 3 variables, and
prints each median with its ratio to the 1-variable search of the same run.
Target (issue 17): ≤ 10 s for 3 variables, 10 runs, complexity ≤ 9.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from orbitsr.law.forms import enumerate_forms
from orbitsr.law.search import _forms, n_symbols, search_amplitude, search_phasor, select


def table(n_vars: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    f = rng.uniform(-200, 200, 10)
    t = rng.uniform(100, 400, 10)
    n = rng.uniform(15, 25, 10)
    x = np.column_stack([f, t, n])[:, :n_vars]
    phasor = (8e-6 + 5e-10 * f**2) * np.exp(0.4j) + 2e-8 * t * (n_vars > 1)
    se = np.full(10, 5e-8)
    phasor = phasor + rng.normal(0, 5e-8, 10) + 1j * rng.normal(0, 5e-8, 10)
    return x, phasor, se**2, se


def once(n_vars: int) -> float:
    x, p, var, se = table(n_vars)
    names = ["non_torque_load_kN", "torque_kNm", "speed_rpm"][:n_vars]
    t0 = time.perf_counter()
    amp = search_amplitude(x, np.abs(p), se, names, 9)
    pha = search_phasor(x, p, var, se, names)
    select([amp, pha], 10, n_symbols(n_vars))
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    for v in (1, 2, 3):
        t0 = time.perf_counter()
        n = len(enumerate_forms(v, 9, 4))
        print(f"enumeration, {v} variable(s): {n} forms in {time.perf_counter() - t0:.2f} s")
    results = {}
    for v in (1, 2, 3):
        _forms.cache_clear()  # every repeat enumerates again, as a fresh process would
        results[v] = statistics.median(once(v) for _ in range(args.repeats))
    base = results[1]
    print(f"{'variables':>10s} {'median s':>9s} {'× 1 variable':>13s} {'target 10 s':>12s}")
    for v, t in results.items():
        print(f"{v:>10d} {t:9.2f} {t / base:13.1f} {'met' if t <= 10 else 'MISSED':>12s}")


if __name__ == "__main__":
    main()
