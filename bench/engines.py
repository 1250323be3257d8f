"""Every usable search engine on the same simulated runs; writes docs/benchmarks.md.

Usage: ``python bench/engines.py [--generations 25,50,100] [--seconds 60]``.

Runs (``grc-rated``, 60 s at 100 Hz): clean (no noise), noisy (2 µm), and
varying speed (±2 %). The true terms are the truth lines above 1 µm. For each
engine: wall time, R², which true terms it recovered (selected model),
amplitude error of the recovered ones. Operon runs at increasing generation
budgets; its *first full recovery* is the cheapest budget that recovered every
true term. The embedded engine's time is measured in the same run, and the
ratio printed (target: Operon's first full recovery ≥ 100× slower).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from _docs import update_section

from orbitsr.discovery import discover
from orbitsr.search import ENGINES, EmbeddedSearch, OperonSearch, engines
from orbitsr.sim import load_case, simulate


def runs(seconds: float):
    case = load_case("grc-rated")
    yield "clean", simulate(case, seconds=seconds, probe_noise_um=0.0)
    yield "noisy", simulate(case, seconds=seconds, seed=1)
    varying = load_case("grc-rated")
    varying.operating.speed_variation = 0.02
    yield "varying speed", simulate(varying, seconds=seconds, seed=2)


def true_lines(truth: dict) -> dict[str, float]:
    acc: dict[str, list[complex]] = {}
    for c in truth["components"]:
        a = acc.setdefault(c["component"], [0j, 0j])
        a[0] += c["forward_amplitude_m"] * np.exp(1j * c["forward_phase_rad"])
        a[1] += c["backward_amplitude_m"] * np.exp(1j * c["backward_phase_rad"])
    return {k: max(abs(f), abs(b)) for k, (f, b) in acc.items() if max(abs(f), abs(b)) > 1e-6}


def judge(result, lines: dict[str, float]) -> tuple[list[str], float]:
    found = {
        r["component"]: max(r["amplitude_m"], r["backward_amplitude_m"])
        for r in result.to_dict()["terms"]
    }
    hit = [c for c in lines if c in found]
    errs = [abs(found[c] - lines[c]) / lines[c] for c in hit]
    return hit, (100 * statistics.mean(errs)) if errs else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--generations", default="25,50,100")
    parser.add_argument("--seconds", type=float, default=60.0)
    args = parser.parse_args()
    ladder = [int(g) for g in args.generations.split(",")]
    avail = engines()
    rows = []
    ratios = []
    for label, sim in runs(args.seconds):
        lines = true_lines(sim.truth)
        t0 = time.perf_counter()
        emb = discover(sim.run, engine=EmbeddedSearch())
        t_emb = time.perf_counter() - t0
        hit, err = judge(emb, lines)
        rows.append((label, "embedded", "-", t_emb, emb.goodness.r2, len(hit), len(lines), err))
        first_full = None
        if avail["operon"].usable:
            for gens in ladder:
                t0 = time.perf_counter()
                res = discover(sim.run, engine=OperonSearch(generations=gens), seed=0)
                dt = time.perf_counter() - t0
                hit, err = judge(res, lines)
                rows.append(
                    (label, "operon", str(gens), dt, res.goodness.r2, len(hit), len(lines), err)
                )
                if first_full is None and len(hit) == len(lines):
                    first_full = dt
        ratios.append((label, t_emb, first_full, rows[-1][3] if avail["operon"].usable else None))
        print(f"{label}: done", flush=True)
    table = [
        "| run | engine | generations | wall s | R² | true terms recovered "
        "| mean amplitude error % |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, eng, gens, dt, r2, hit, total, err in rows:
        table.append(
            f"| {label} | {eng} | {gens} | {dt:.2f} | {r2:.4f} | {hit}/{total} | {err:.2f} |"
        )
    lines_out = ["", "Embedded against Operon's first full recovery (same run):", ""]
    for label, t_emb, full in ratios:
        if full is None:
            lines_out.append(
                f"- {label}: Operon never recovered every true term within "
                f"{ladder[-1]} generations; embedded {t_emb:.2f} s"
            )
        else:
            lines_out.append(
                f"- {label}: {full / t_emb:.0f}× (Operon {full:.1f} s, embedded {t_emb:.2f} s)"
            )
    usable = ", ".join(
        f"{n} ({'usable' if a.usable else 'not usable: ' + a.reason})"
        for n, a in avail.items()
        if n in ENGINES
    )
    body = "\n".join(
        [
            "## Search engines (`bench/engines.py`)",
            "",
            f"Measured {time.strftime('%Y-%m-%d')} on this machine (2 cores); runs: `grc-rated`, "
            f"{args.seconds:g} s at 100 Hz; true terms: truth lines above 1 µm "
            f"({', '.join(true_lines(next(iter(runs(args.seconds)))[1].truth))}). "
            f"Engines: {usable}. "
            "PySR was not run (no Julia here).",
            "",
            *table,
            *lines_out,
        ]
    )
    update_section("engines", body)
    print(body)


if __name__ == "__main__":
    main()
