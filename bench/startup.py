"""Start-up cost of the commands that must answer at once, against bare Python.

Usage: ``python bench/startup.py [--repeats N]``. Each case is a fresh process,
run in rounds (every case once per round, so load drifts hit all alike); prints
each case's median wall time, its ratio to ``python -c pass`` and its excess
over ``python -c "import click"`` measured in the same run. Targets (issue 28):
``--help`` of every command, ``engines`` and ``synth --list`` ≤ 0.3 s on 2
cores, or ≤ 1.5× bare Python plus click. Which modules they load is tested
(tests/test_startup.py); how long they take is measured only here.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

from orbitsr.cli import main as cli_main

ORBITSR = [sys.executable, "-m", "orbitsr.cli"]
BASE = {
    "python -c pass": [sys.executable, "-c", "pass"],
    "python -c 'import click'": [sys.executable, "-c", "import click"],
}
COMMANDS = sorted(cli_main.commands)
CASES = {
    **BASE,
    "import orbitsr": [sys.executable, "-c", "import orbitsr"],
    "orbitsr --version": [*ORBITSR, "--version"],
    "orbitsr --help": [*ORBITSR, "--help"],
    "orbitsr engines": [*ORBITSR, "engines"],
    "orbitsr synth --list": [*ORBITSR, "synth", "--list"],
    **{f"orbitsr {c} --help": [*ORBITSR, c, "--help"] for c in COMMANDS},
}


def once(cmd: list[str]) -> float | None:
    """Seconds of one fresh process, or None when it fails."""
    t0 = time.perf_counter()
    if subprocess.run(cmd, capture_output=True).returncode != 0:
        return None
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    times: dict[str, list[float | None]] = {name: [] for name in CASES}
    for _ in range(args.repeats):
        for name, cmd in CASES.items():
            times[name].append(once(cmd))
    med = {
        n: statistics.median(t) if None not in t else None  # type: ignore[type-var]
        for n, t in times.items()
    }
    bare, click = med["python -c pass"], med["python -c 'import click'"]
    assert bare is not None and click is not None
    print(
        f"{'case':32s} {'median s':>9s} {'× python':>9s} {'- click s':>10s}  "
        f"(medians of {args.repeats}; python -c pass {bare:.3f} s, + click {click:.3f} s)"
    )
    worst = 0.0
    for name, t in med.items():
        if t is None:
            print(f"{name:32s} fails")
            continue
        print(f"{name:32s} {t:9.3f} {t / bare:9.2f} {t - click:10.3f}")
        if name.startswith("orbitsr"):
            worst = max(worst, t)
    print(
        f"slowest orbitsr case {worst:.3f} s (target 0.3 s; or ≤ 1.5 × {bare:.3f} s + click "
        f"{click - bare:.3f} s = {1.5 * bare + click - bare:.3f} s)"
    )


if __name__ == "__main__":
    main()
