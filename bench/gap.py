"""Gap diagnosis checked on data whose effect was withheld; writes docs/benchmarks.md.

Usage: ``python bench/gap.py [--seeds 2] [--seconds 300]``.

For every effect of the library: "measured" runs are ``grc-rated`` with every
effect on (2 µm and 4 µm probe noise); "simulated" runs are the same physics
with that one effect withheld (``withheld-<effect>``; a rigid structure for
``structural_flexibility``; ζ = 0.05 for ``insufficient_damping``), plus
realistic model error: a complex gain of 1 ± 3 % and ± 0.03 rad, and spurious
4p and 6p lines of 0.2-0.5 µm. The held-out pair is the same at 14.7 rpm.
Prints and records identification accuracy (the withheld effect ranked first;
in the top three) and the held-out shrink of the recommended combination.
Targets (issue 8): first in ≥ 95 % of cases; median held-out shrink ≥ 80 %.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from _docs import update_section

from orbitsr import Kinematics
from orbitsr.diagnose import EFFECTS, gap
from orbitsr.sim import load_case, simulate

HELDOUT_RPM = 14.7


def model_case(effect: str):
    if effect == "structural_flexibility":
        case = load_case("withheld-structural_flexibility")
    elif effect == "insufficient_damping":
        case = load_case("withheld-carrier_runout")
        case.sources["carrier_runout"].enabled = True
        case.structure.damping_ratio = 0.05
    else:
        case = load_case(f"withheld-{effect}")
    return case


def with_model_error(run, rng):
    """A few % gain and phase error and spurious even harmonics, as a real model has."""
    kin = Kinematics.from_run(run)
    g = (1 + rng.uniform(-0.03, 0.03)) * np.exp(1j * rng.uniform(-0.03, 0.03))
    w = g * (run.sun_z + 1j * run.sun_y)
    for order in (4, 6):
        amp = rng.uniform(0.2e-6, 0.5e-6) * np.exp(1j * rng.uniform(-np.pi, np.pi))
        w = w + amp * np.exp(1j * order * kin.carrier_angle)
    return run.with_data(data={"/sun/y": w.imag, "/sun/z": w.real})


def one_case(effect: str, seed: int, noise: float, seconds: float):
    rng = np.random.default_rng(1000 + seed)
    meas = load_case("grc-rated")
    meas_ho = load_case("grc-rated")
    meas_ho.operating.rpm = HELDOUT_RPM
    model, model_ho = model_case(effect), model_case(effect)
    model_ho.operating.rpm = HELDOUT_RPM
    m = simulate(meas, seconds=seconds, seed=seed, probe_noise_um=noise).run
    hm = simulate(
        meas_ho, seconds=seconds * 22.1 / HELDOUT_RPM, seed=seed + 50, probe_noise_um=noise
    ).run
    err_seed = rng.integers(1 << 30)
    s = with_model_error(
        simulate(model, seconds=seconds, seed=seed).run, np.random.default_rng(err_seed)
    )
    hs = with_model_error(
        simulate(model_ho, seconds=seconds * 22.1 / HELDOUT_RPM, seed=seed).run,
        np.random.default_rng(err_seed),
    )
    return gap(m, s, heldout=(hm, hs)).to_dict()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--seconds", type=float, default=300.0)
    args = parser.parse_args()
    rows, first, top3, shrinks, times = [], 0, 0, [], []
    for effect in [e.name for e in EFFECTS]:
        for seed in range(args.seeds):
            for noise in (2.0, 4.0):
                t0 = time.perf_counter()
                doc = one_case(effect, seed, noise, args.seconds)
                times.append(time.perf_counter() - t0)
                ranking = [c["effect"] for c in doc["causes"]]
                rank = ranking.index(effect) + 1 if effect in ranking else None
                first += rank == 1
                top3 += rank is not None and rank <= 3
                shrinks.append(doc["gap"]["heldout_shrink"])
                rows.append(
                    (
                        effect,
                        seed,
                        noise,
                        rank,
                        ranking[0],
                        doc["recommended"],
                        doc["gap"]["heldout_shrink"],
                    )
                )
                print(
                    f"{effect:28s} seed {seed} noise {noise:g}: rank {rank}, first {ranking[0]}, "
                    f"recommended {doc['recommended']}, held-out shrink {shrinks[-1]:.3f}",
                    flush=True,
                )
    n = len(rows)
    table = [
        "| withheld effect | seed | noise µm | rank | ranked first | recommended "
        "| held-out shrink |",
        "|---|---|---|---|---|---|---|",
    ]
    for effect, seed, noise, rank, top, rec, sh in rows:
        table.append(
            f"| {effect} | {seed} | {noise:g} | {rank} | {top} | {', '.join(rec)} | {sh:.3f} |"
        )
    summary = (
        f"Identification: first in {first}/{n} ({100 * first / n:.0f} %), top three in "
        f"{top3}/{n} ({100 * top3 / n:.0f} %); median held-out shrink of the recommended "
        f"combination {100 * statistics.median(shrinks):.1f} % (min {100 * min(shrinks):.1f} %); "
        f"median {statistics.median(times):.1f} s per diagnosis."
    )
    body = "\n".join(
        [
            "## Gap diagnosis (`bench/gap.py`)",
            "",
            f"Measured {time.strftime('%Y-%m-%d')} on this machine: {n} cases "
            f"({len(EFFECTS)} effects × "
            f"{args.seeds} seeds × 2 noise levels), {args.seconds:g} s runs, held-out pair at "
            f"{HELDOUT_RPM} rpm, model error on every simulated run (gain 1 ± 3 %, ± 0.03 rad, "
            "spurious 4p and 6p). Shrink is of the relative deterministic gap (see docs/gap.md).",
            "",
            summary,
            "",
            *table,
        ]
    )
    update_section("gap", body)
    print(summary)


if __name__ == "__main__":
    main()
