"""Report cost: ``write_report`` for a 10-minute ``grc-rated`` run.

Usage: ``python bench/report.py [--repeats N]``. Prints the median time to
write the full report (discovery, load share, spectra, figures) and its size,
against the discovery itself measured in the same run. Targets (issue 6):
under 5 s and under 5 MB.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from orbitsr.discovery import discover
from orbitsr.loadshare import load_share
from orbitsr.report import write_report
from orbitsr.sim import load_case, simulate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    run = simulate(load_case("grc-rated"), seconds=600.0).run
    t_disc, t_rep, size = [], [], 0
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            found = discover(run)
            t1 = time.perf_counter()
            path = write_report(Path(tmp), run, discovery=found, loadshare=load_share(run))
            t2 = time.perf_counter()
            t_disc.append(t1 - t0)
            t_rep.append(t2 - t1)
            size = path.stat().st_size
    rep, disc = statistics.median(t_rep), statistics.median(t_disc)
    print(
        f"10 min report: {rep:.2f} s (discovery {disc:.2f} s, ratio {rep / disc:.2f}), "
        f"{size / 2**20:.2f} MiB"
    )
    fast = "met" if rep < 5 else "MISSED"
    small = "met" if size < 5 * 2**20 else "MISSED"
    print(f"targets: time {fast}, size {small}")


if __name__ == "__main__":
    main()
