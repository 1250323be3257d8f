"""Law search cost: a table of four components, as ``orbitsr laws`` searches it.

Usage: ``python bench/laws.py [--repeats N] [--workers K] [--baseline-repeats M]``. For each case
(7 runs × 1 variable, 12 × 2, 12 × 3; complexity ≤ 9) it times what
:func:`orbitsr.laws` does after the decomposition (the gap diagnosis's,
benchmarked there): the enumeration (afresh each repeat, as a new process
would), then for each of four components (one following a law, three
constant, as ``tests/independent/lawgen.py`` writes them) the amplitude and
phasor searches and the selection, with its span checks and identifiability.

The forms come from the on-disk cache (:func:`orbitsr.law.forms.cached_forms`,
filled before timing; its cold enumeration is printed once per case).

Machines here are shared, so absolute seconds mean little: each case is also
timed in one process, and against the fits alone done as before issue 26
(every form fitted on its own, one process; no polish, LOO or selection, so
a lower bound of the old cost), in the same run, and the ratio printed; the
CPU seconds of the one-process search are what it takes on an idle core.
Targets (issue 26), medians of 3 on 2 cores: 3 s, 10 s, 30 s.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from orbitsr.law.fit import fit_form
from orbitsr.law.forms import cached_forms, enumerate_forms, n_symbols
from orbitsr.law.search import _forms, max_parameters, search_amplitude, search_phasor
from orbitsr.law.select import choose

CASES = ((7, 1, 3.0), (12, 2, 10.0), (12, 3, 30.0))
NAMES = ["non_torque_load_kN", "torque_kNm", "speed_rpm"]
UM = 1e-6


def tables(n_runs: int, n_vars: int, seed: int = 0) -> tuple[np.ndarray, list[tuple]]:
    """Operating points and four components' (phasor, var, se): one law, three constants."""
    rng = np.random.default_rng(seed)
    f = np.linspace(-200, 200, n_runs)
    t = rng.uniform(100, 400, n_runs)
    n = rng.uniform(15, 25, n_runs)
    x = np.column_stack([f, t, n])[:, :n_vars]
    se = np.full(n_runs, 0.05 * UM)
    out = []
    laws = [
        (8e-6 + 5e-10 * f**2) * np.exp(0.4j) + 2e-8 * t * (n_vars > 1) + 1e-7 * n * (n_vars > 2),
        np.full(n_runs, 40e-6 * np.exp(0.6j)),
        np.full(n_runs, 3e-6 * np.exp(-1.1j)),
        np.full(n_runs, 12e-6 * np.exp(2.0j)),
    ]
    for p in laws:
        noisy = p + (rng.normal(0, 0.05, n_runs) + 1j * rng.normal(0, 0.05, n_runs)) * UM
        out.append((noisy, se**2, se))
    return x, out


def search(n_runs: int, n_vars: int, k: int | None, cpu: list[float] | None = None) -> float:
    """Wall seconds of the search; appends this process's CPU seconds to ``cpu`` (with
    one process, what the search would take on an idle core)."""
    x, comps = tables(n_runs, n_vars)
    names = NAMES[:n_vars]
    _forms.cache_clear()  # every repeat reads the forms again, as a fresh process would
    t0, c0 = time.perf_counter(), time.process_time()
    for p, var, se in comps:
        amp = search_amplitude(x, np.abs(p), se, names, 9, n_workers=k)
        pha = search_phasor(x, p, var, se, names)
        choose([amp, pha], x, se, names, n_symbols(n_vars))
    if cpu is not None:
        cpu.append(time.process_time() - c0)
    return time.perf_counter() - t0


def before(n_runs: int, n_vars: int) -> float:
    """A lower bound of the pre-issue-26 cost: each form fitted on its own."""
    x, comps = tables(n_runs, n_vars)
    t0 = time.perf_counter()
    forms = enumerate_forms(n_vars, 9, max_parameters(n_runs))  # as before: every process
    for p, _var, se in comps:
        y, w = np.abs(p) / UM, 1 / (se / UM) ** 2
        for form in forms:
            fit_form(form, x, y, w)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument(
        "--baseline-repeats", type=int, default=1, help="repeats of the one-by-one fits"
    )
    args = parser.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"load average at the start: {load:.1f} on {os.cpu_count()} cores")
    print(
        f"{'runs×vars':>10s} {'median s':>9s} {'range s':>13s} {'1 process s':>12s} "
        f"{'CPU s':>6s} {'before s':>9s} {'× before':>9s} {'target':>7s}"
    )
    for n_runs, n_vars, target in CASES:
        t0 = time.perf_counter()
        enumerate_forms(n_vars, 9, max_parameters(n_runs))
        cold = time.perf_counter() - t0
        cached_forms(n_vars, 9, max_parameters(n_runs))  # fills the cache if empty
        print(f"{n_runs}×{n_vars}: enumeration without the cache {cold:.2f} s")
        now = [search(n_runs, n_vars, args.workers) for _ in range(args.repeats)]
        cpu: list[float] = []
        one = [search(n_runs, n_vars, 1, cpu) for _ in range(args.repeats)]
        old = [before(n_runs, n_vars) for _ in range(args.baseline_repeats)]
        m, m1, mo = statistics.median(now), statistics.median(one), statistics.median(old)
        print(
            f"{n_runs:>5d}×{n_vars:<4d} {m:9.2f} {min(now):6.2f}–{max(now):<6.2f} {m1:12.2f} "
            f"{statistics.median(cpu):6.2f} {mo:9.2f} {m / mo:9.2f} {target:5.0f} s "
            f"{'met' if m <= target else 'MISSED'}"
        )


if __name__ == "__main__":
    main()
