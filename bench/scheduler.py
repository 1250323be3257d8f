"""How fast ``orbitsr batch --scheduler`` gives up on a cluster that is not there.

Usage: ``python bench/scheduler.py [--repeats N]``. Fresh processes, in rounds:

- ``refused``: a loopback port where nothing listens (the connection is refused);
- ``silent``: a loopback port that accepts connections and never says a word
  (a scheduler that hangs, or a firewall that swallows the handshake);
  the default ``--connect-timeout`` (4 s) bounds it;
- baseline: ``orbitsr batch --help`` (the start-up every case pays).

Prints the median wall time of each (each must fail with exit 2 and one
``Error:`` line, or the case says so) against the 5 s target of issue 28.
"""

from __future__ import annotations

import argparse
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = 5.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    from orbitsr.io import write_run
    from orbitsr.sim import load_case, simulate

    folder = Path(tempfile.mkdtemp())
    run = write_run(simulate(load_case("grc-rated"), seconds=60.0).run, folder / "r.h5")
    closed = socket.socket()
    closed.bind(("127.0.0.1", 0))
    refused_port = closed.getsockname()[1]
    closed.close()  # bound then closed: nothing listens there
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(64)  # the kernel accepts; nobody ever reads or writes
    silent_port = silent.getsockname()[1]

    orbitsr = [sys.executable, "-m", "orbitsr.cli"]
    cases = {
        "orbitsr batch --help (baseline)": ([*orbitsr, "batch", "--help"], 0),
        "refused": (
            [*orbitsr, "batch", str(run), "--scheduler", f"tcp://127.0.0.1:{refused_port}"],
            2,
        ),
        "silent (default timeout)": (
            [*orbitsr, "batch", str(run), "--scheduler", f"tcp://127.0.0.1:{silent_port}"],
            2,
        ),
    }
    times: dict[str, list[float]] = {n: [] for n in cases}
    failures: dict[str, str] = {}
    for _ in range(args.repeats):
        for name, (cmd, expected) in cases.items():
            t0 = time.perf_counter()
            res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
            times[name].append(time.perf_counter() - t0)
            lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
            if res.returncode != expected or (
                expected
                and not (
                    len(lines) == 1
                    and lines[0].startswith("Error: cannot reach the Dask scheduler")
                )
            ):
                failures[name] = f"exit {res.returncode}: {res.stderr.strip()[-300:]}"
    silent.close()
    base = statistics.median(times["orbitsr batch --help (baseline)"])
    print(f"{'case':34s} {'median s':>9s} {'range s':>13s} {'× baseline':>11s}")
    for name, ts in times.items():
        med = statistics.median(ts)
        print(
            f"{name:34s} {med:9.3f} {min(ts):6.2f}-{max(ts):<6.2f} {med / base:11.1f}"
            + ("" if name.endswith("(baseline)") else f"  (target {TARGET_S:g} s)")
        )
    for name, why in failures.items():
        print(f"FAILED {name}: {why}")
    if failures:
        sys.exit(1)


if __name__ == "__main__":
    main()
