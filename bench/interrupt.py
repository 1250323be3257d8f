"""How fast a signal ends a command: Operon mid-search, embedded discover, synth.

Usage: ``python bench/interrupt.py [--repeats N]``. Fresh processes; each is
sent SIGINT (or SIGTERM) after a delay and the time from the signal to its exit
is measured, with its exit code (130 expected). Baseline in the same run: a bare
``python -c "import time; time.sleep(600)"`` killed by SIGTERM (the operating
system's own floor). Target (issue 28): an Operon search interrupted at 5 s
exits within 2 s.
"""

from __future__ import annotations

import argparse
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = 2.0


def latency(cmd: list[str], after_s: float, sig: int) -> tuple[float, int | None]:
    """Seconds from ``sig`` to the exit of ``cmd`` sent it after ``after_s``; exit code."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(after_s)
    if proc.poll() is not None:
        return float("nan"), proc.returncode  # ended before the signal
    t0 = time.perf_counter()
    proc.send_signal(sig)
    code = proc.wait(timeout=600)
    return time.perf_counter() - t0, code


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    from orbitsr.io import write_run
    from orbitsr.sim import load_case, simulate

    tmp = Path(tempfile.mkdtemp())
    run = str(write_run(simulate(load_case("grc-rated"), seconds=600.0).run, tmp / "r.h5"))
    orbitsr = [sys.executable, "-m", "orbitsr.cli"]
    cases = {
        "python sleep, SIGTERM (floor)": (
            [sys.executable, "-c", "import time; time.sleep(600)"],
            1.0,
            signal.SIGTERM,
        ),
        "discover --engine operon, SIGINT at 5 s": (
            [*orbitsr, "discover", run, "--engine", "operon", "--json", str(tmp / "o.json")],
            5.0,
            signal.SIGINT,
        ),
        "discover --engine operon, SIGTERM at 5 s": (
            [*orbitsr, "discover", run, "--engine", "operon", "--json", str(tmp / "o.json")],
            5.0,
            signal.SIGTERM,
        ),
        "discover (embedded), SIGINT at 1 s": (
            [*orbitsr, "discover", run, "--json", str(tmp / "e.json")],
            1.0,
            signal.SIGINT,
        ),
        "synth 20000 s, SIGINT at 1 s": (
            [*orbitsr, "synth", "grc-rated", "-o", str(tmp / "s.h5"), "--seconds", "20000"],
            1.0,
            signal.SIGINT,
        ),
    }
    results: dict[str, list[tuple[float, int | None]]] = {n: [] for n in cases}
    for _ in range(args.repeats):
        for name, (cmd, after, sig) in cases.items():
            results[name].append(latency(cmd, after, sig))
    floor = statistics.median(t for t, _ in results["python sleep, SIGTERM (floor)"])
    print(f"{'case':42s} {'median s':>9s} {'max s':>7s} {'× floor':>8s}  exit codes")
    for name, rs in results.items():
        ts = [t for t, _ in rs if t == t]
        codes = sorted({c for _, c in rs}, key=str)
        if not ts:
            print(f"{name:42s} ended before the signal (exit {codes})")
            continue
        med = statistics.median(ts)
        print(f"{name:42s} {med:9.3f} {max(ts):7.3f} {med / floor:8.1f}  {codes}")
    operon = [t for n, rs in results.items() if "operon" in n for t, _ in rs if t == t]
    met = bool(operon) and max(operon) <= TARGET_S
    print(f"Operon exits within {TARGET_S:g} s of the signal: {'met' if met else 'MISSED'}")


if __name__ == "__main__":
    main()
