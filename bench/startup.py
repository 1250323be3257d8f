"""Start-up cost: ``import orbitsr`` and ``orbitsr COMMAND --help`` against bare Python.

Usage: ``python bench/startup.py [--repeats N]``. Each is a fresh process;
prints the median wall time of each and its ratio to ``python -c pass``
measured in the same run. Targets (issues 16 and 18): ``import orbitsr``
≤ 0.3 s, every ``--help`` ≤ 0.5 s.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

CASES = {
    "python -c pass": [sys.executable, "-c", "pass"],
    "import orbitsr": [sys.executable, "-c", "import orbitsr"],
    "orbitsr --version": [sys.executable, "-m", "orbitsr.cli", "--version"],
    "orbitsr --help": [sys.executable, "-m", "orbitsr.cli", "--help"],
    "orbitsr discover --help": [sys.executable, "-m", "orbitsr.cli", "discover", "--help"],
    "orbitsr gap --help": [sys.executable, "-m", "orbitsr.cli", "gap", "--help"],
    "orbitsr laws --help": [sys.executable, "-m", "orbitsr.cli", "laws", "--help"],
}


def median_time(cmd: list[str], repeats: int) -> float | None:
    """Median seconds, or None when the command fails."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        if subprocess.run(cmd, capture_output=True).returncode != 0:
            return None
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    base = median_time(CASES["python -c pass"], args.repeats) or float("nan")
    print(f"{'case':28s} {'median s':>9s} {'× bare python':>14s}")
    for name, cmd in CASES.items():
        t = median_time(cmd, args.repeats)
        if t is None:
            print(f"{name:28s} fails")
            continue
        print(f"{name:28s} {t:9.3f} {t / base:14.1f}")


if __name__ == "__main__":
    main()
