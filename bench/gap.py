"""Gap diagnosis on pairs orbitsr's simulator did not make; writes docs/benchmarks.md.

Usage: ``python bench/gap.py [--seeds 2] [--seconds 300] [--keep DIR]``.

The pairs come from ``tests/independent/phasorgen.py``, a generator written
apart from ``orbitsr.sim`` (it does not import orbitsr): a measured run with
every effect, white and coloured probe noise and dropouts, and a simulated run
with one effect withheld plus ordinary model errors (the carrier runout 12 %
too large, every line 0.05 rad late, per-line gain and phase errors and
spurious 4p/6p lines drawn independently for every pair), or a simulation
whose only fault is a shaft angle running behind (``offset_only``) or
spurious under-damped lines (``spurious_only``). Training pairs at 22.1 rpm,
held-out pairs at 14.7 rpm and another non-torque load (−200/0/+200 kN); the
load-driven effects train at −200 (and 0) kN and are judged at +200 kN.

Every figure is printed beside the naive baseline run on the same pairs
(subtract the phasors, add the training difference to the held-out
simulation; it names the line with the largest training difference):

- withheld effect first among the missing effects (the baseline: its
  largest-difference line is the withheld effect's main line);
- absolute held-out shrink 1 − after/before of the orbit gap in m (median,
  minimum), and the same above the noise floor;
- offset-only and spurious-only pairs named as such with no missing effect
  recommended (the baseline names no cause: 0 %).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _docs import update_section

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from orbitsr import open_run
from orbitsr.diagnose import gap
from tests.independent import phasorgen


def main_line(case: phasorgen.Case) -> str | None:
    """The line where the withheld effect puts most of its measured motion."""
    contrib = case.train[0].truth["contributions"]["measured"].get(case.withheld or "", {})
    best, size = None, 0.0
    for label, (f, b) in contrib.items():
        if label == "dc":
            continue
        e = abs(f) ** 2 + abs(b) ** 2
        if e > size:
            best, size = label, e
    return best if size > (0.05e-6) ** 2 else None


def irreducible(case: phasorgen.Case) -> float:
    """Held-out gap left by the model's per-line random errors alone (drawn per pair), m.

    What would remain if every systematic error were corrected and the withheld
    effect added exactly: no cause can carry a per-pair random error over.
    """
    total = []
    for p in case.heldout:
        factors = p.truth["model_errors"]["line_factor"]
        e = 0.0
        for label, comp in p.truth["components"].items():
            if label in factors:
                for d in (0, 1):
                    e += abs(comp["measured"][d] * (factors[label][d] - 1)) ** 2
        total.append(e)
    return float(np.sqrt(np.mean(total)))


def _canon(label: str) -> str:
    return {
        "mesh_sideband_minus_1p": "mesh_sideband_minus",
        "mesh_sideband_plus_1p": "mesh_sideband_plus",
    }.get(label, label)


def _row(result, name: str, kind: str, withheld: str | None, seconds: float) -> dict:
    """One case's figures, ours beside the naive baseline's."""
    doc = result.to_dict()
    g, b = doc["gap"], doc["baseline"]
    before, floor = g["heldout_before_m"], g["noise_floor_m"]
    return {
        "case": name,
        "kind": kind,
        "withheld": withheld,
        "first_missing": result.first_missing_effect,
        "recommended": doc["recommended"],
        "recommended_kinds": {c["kind"] for c in doc["causes"] if c["recommended"]},
        "before": before,
        "after": g["heldout_after_m"],
        "floor": floor,
        "shrink": g["heldout_shrink"],
        "shrink_above_floor": g["heldout_shrink_above_floor"],
        "baseline_after": b["heldout_after_m"],
        "baseline_shrink": b["heldout_shrink"],
        "baseline_shrink_above_floor": (
            (before - b["heldout_after_m"]) / (before - floor) if before > floor else 0.0
        ),
        "baseline_first": _canon(b["largest_difference"]),
        "main_line": None,
        "irreducible": float("nan"),
        "seconds": seconds,
    }


def run_case(case: phasorgen.Case) -> dict:
    t0 = time.perf_counter()
    train = [(open_run(p.measured), open_run(p.simulated)) for p in case.train]
    held = [(open_run(p.measured), open_run(p.simulated)) for p in case.heldout]
    result = gap(*train[0], heldout=held, train=train[1:])
    row = _row(result, case.name, case.kind, case.withheld, time.perf_counter() - t0)
    row["main_line"], row["irreducible"] = main_line(case), irreducible(case)
    missing = "missing_effect" in row["recommended_kinds"]
    if case.kind == "offset_only":
        row["named"] = "angle_offset" in row["recommended"] and not missing
    elif case.kind == "spurious_only":
        row["named"] = "spurious_in_simulation" in row["recommended_kinds"] and not missing
    return row


# -- the rig and its model: the dynamic model measured, the quasi-static one simulated --

DYNAMIC_EFFECTS = (
    "carrier_runout",
    "gravity",
    "main_shaft_bending",
    "structural_flexibility",
    "gear_coupling_misalignment",
    "planet_runout",
    "mesh_variation",
    "planet_position_error",
    "row_load_asymmetry",
)


def dynamic_case(effect: str | None, seed: int, seconds: float) -> dict:
    """Measured: orbitsr's dynamic model of grc-rated (every mechanism, 2 µm noise);
    simulated: the quasi-static model with ``effect`` withheld (None: nothing withheld,
    the control: what the two model forms alone differ by). Trains at 22.1 rpm,
    -200 kN; judged at 14.7 rpm, +200 kN."""
    from orbitsr.sim import load_case
    from orbitsr.sim.dynamic import simulate as dynamic
    from orbitsr.sim.model import simulate as quasi_static

    runs = []
    for rpm, load in ((22.1, -200.0), (14.7, 200.0)):
        span = seconds * 22.1 / rpm
        m_case = load_case("grc-rated")
        s_case = load_case("grc-rated" if effect is None else f"withheld-{effect}")
        for c in (m_case, s_case):
            c.operating.rpm, c.operating.non_torque_load_kN = rpm, load
        m = dynamic(m_case, seconds=span, seed=seed, probe_noise_um=2.0, truth=False).run
        s = quasi_static(s_case, seconds=span, seed=seed).run
        m.name, s.name = f"dyn-{effect}-{rpm}rpm.h5", f"qs-{effect}-{rpm}rpm.h5"
        runs.append((m, s))
    t0 = time.perf_counter()
    result = gap(*runs[0], heldout=[runs[1]])
    name = f"dynamic-vs-quasi-static-{effect or 'nothing-withheld'}-s{seed}"
    kind = "control" if effect is None else "withheld"
    return _row(result, name, kind, effect, time.perf_counter() - t0)


def summarise(rows: list[dict]) -> tuple[str, list[str]]:
    withheld = [r for r in rows if r["kind"] == "withheld"]
    special = [r for r in rows if r["kind"] not in ("withheld", "control")]
    first = sum(r["first_missing"] == r["withheld"] for r in withheld)
    among = sum(r["withheld"] in r["recommended"] for r in withheld)
    base_first = sum(
        r["main_line"] is not None and r["baseline_first"] == r["main_line"] for r in withheld
    )
    named = sum(bool(r.get("named")) for r in special)
    ours = [r["shrink"] for r in withheld]
    base = [r["baseline_shrink"] for r in withheld]
    ours_f = [r["shrink_above_floor"] for r in withheld]
    base_f = [r["baseline_shrink_above_floor"] for r in withheld]
    nw, ns = max(len(withheld), 1), len(special)
    ours = ours or [0.0]
    base = base or [0.0]
    ours_f = ours_f or [0.0]
    base_f = base_f or [0.0]
    scored = any(r["main_line"] is not None for r in withheld)
    base_cell = f"{base_first}/{nw} ({100 * base_first / nw:.0f} %)" if scored else "not scored"
    lines = [
        "| figure | orbitsr gap | naive baseline | target |",
        "|---|---|---|---|",
        f"| withheld effect first among missing effects | {first}/{nw} ({100 * first / nw:.0f} %) "
        f"| {base_cell} | ≥ 95 % |",
        f"| withheld effect among the recommended causes | {among}/{nw} "
        f"({100 * among / nw:.0f} %) | | |",
        f"| absolute held-out shrink, median | {100 * statistics.median(ours):.1f} % "
        f"| {100 * statistics.median(base):.1f} % | |",
        f"| absolute held-out shrink, minimum | {100 * min(ours):.1f} % "
        f"| {100 * min(base):.1f} % | |",
        f"| shrink of the gap above the noise floor, median | "
        f"{100 * statistics.median(ours_f):.1f} % | {100 * statistics.median(base_f):.1f} % "
        "| ≥ 80 % |",
        "| offset-only and spurious-only named as such, no missing effect recommended "
        + (
            f"| {named}/{ns} ({100 * named / ns:.0f} %) | 0/{ns} (0 %) | ≥ 95 % |"
            if ns
            else "| none in this suite | | |"
        ),
    ]
    summary = (
        f"withheld first {first}/{nw} (baseline {base_cell}); median absolute held-out "
        f"shrink {100 * statistics.median(ours):.1f} % (baseline "
        f"{100 * statistics.median(base):.1f} %), min {100 * min(ours):.1f} % (baseline "
        f"{100 * min(base):.1f} %); offset/spurious named {named}/{ns}"
    )
    return summary, lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--seconds", type=float, default=300.0)
    parser.add_argument(
        "--keep", type=Path, help="write the generated runs here (else a temp dir)"
    )
    parser.add_argument("--no-docs", action="store_true", help="do not update docs/benchmarks.md")
    parser.add_argument(
        "--only", nargs="*", help="run only cases whose name contains one of these"
    )
    parser.add_argument(
        "--generator",
        choices=("phasor", "dynamic"),
        default="phasor",
        help="phasor: the independent generator; dynamic: orbitsr's dynamic model measured, "
        "its quasi-static model with one effect withheld simulated",
    )
    args = parser.parse_args()
    rows = []
    if args.generator == "dynamic":
        for seed in range(args.seeds):
            for effect in (None, *DYNAMIC_EFFECTS):
                if args.only and not any(o in (effect or "nothing") for o in args.only):
                    continue
                row = dynamic_case(effect, seed, args.seconds)
                rows.append(row)
                print(
                    f"{row['case']:52s} first {row['first_missing']!s:26s} held-out "
                    f"{row['before'] * 1e6:7.2f} -> {row['after'] * 1e6:6.2f} um (baseline "
                    f"{row['baseline_after'] * 1e6:6.2f}) rec {','.join(row['recommended'])}",
                    flush=True,
                )
        summary, table = summarise(rows)
        print(summary)
        if not args.no_docs:
            body = "\n".join(
                [
                    "## Gap diagnosis, rig against model (`bench/gap.py --generator dynamic`)",
                    "",
                    f"Measured {time.strftime('%Y-%m-%d')}: the measured side is orbitsr's "
                    "dynamic lumped-parameter model of grc-rated (every mechanism, 2 µm probe "
                    "noise), the simulated side the quasi-static model with one effect "
                    f"withheld; {args.seconds:g} s, training 22.1 rpm and -200 kN, held-out "
                    "14.7 rpm and +200 kN. The two models differ in form (the dynamic one puts "
                    "the spline's lines at the sun's speed relative to the carrier and a 1p, "
                    "its coupling's 2p through uneven tooth loading), so every line carries "
                    "model-form error besides the withheld effect: the control row "
                    "(nothing withheld) is that error alone. In particular the dynamic "
                    "model's coupling 2p grows by 80 % from 0 to +200 kN where the "
                    "quasi-static law (and Table 2) grow by 386 % (docs/simulator.md), so at "
                    "the held-out point the simulation's 2p is 10x the 'measured' one (86 "
                    "against 8.7 µm forward, measured 2026-12-16) whatever is withheld, and "
                    "the training point (-200 kN, where both were calibrated) cannot show "
                    "it. The baseline's line naming is not scored here.",
                    "",
                    *table,
                    "",
                    "| case | first missing effect | recommended | held-out before → after µm "
                    "| baseline after µm |",
                    "|---|---|---|---|---|",
                    *[
                        f"| {r['case']} | {r['first_missing']} | {', '.join(r['recommended'])} "
                        f"| {r['before'] * 1e6:.2f} → {r['after'] * 1e6:.2f} "
                        f"| {r['baseline_after'] * 1e6:.2f} |"
                        for r in rows
                    ],
                ]
            )
            update_section("gap-dynamic", body)
        return
    with tempfile.TemporaryDirectory() as tmp:
        out = args.keep or Path(tmp)
        for case in phasorgen.standard_suite(out, seeds=args.seeds, seconds=args.seconds):
            if not args.only or any(o in case.name for o in args.only):
                row = run_case(case)
                rows.append(row)
                print(
                    f"{row['case']:44s} first {row['first_missing']!s:26s} "
                    f"held-out {row['before'] * 1e6:7.2f} -> {row['after'] * 1e6:6.2f} um "
                    f"(baseline {row['baseline_after'] * 1e6:6.2f}, floor "
                    f"{row['floor'] * 1e6:.2f}, per-line error {row['irreducible'] * 1e6:.2f}) "
                    f"{row.get('named', '')} "
                    f"rec {','.join(row['recommended'])} [{row['seconds']:.1f} s]",
                    flush=True,
                )
            for p in (*case.train, *case.heldout):
                for f in (p.measured, p.simulated):
                    if not args.keep:
                        f.unlink(missing_ok=True)
    summary, table = summarise(rows)
    print(summary)
    per_case = [
        "| case | first missing effect | recommended | held-out before → after µm "
        "| floor µm | per-line random model error µm | baseline after µm |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        per_case.append(
            f"| {r['case']} | {r['first_missing']} | {', '.join(r['recommended'])} | "
            f"{r['before'] * 1e6:.2f} → {r['after'] * 1e6:.2f} | {r['floor'] * 1e6:.2f} | "
            f"{r['irreducible'] * 1e6:.2f} | {r['baseline_after'] * 1e6:.2f} |"
        )
    times = [r["seconds"] for r in rows]
    body = "\n".join(
        [
            "## Gap diagnosis out of distribution (`bench/gap.py`)",
            "",
            f"Measured {time.strftime('%Y-%m-%d')} on this machine: {len(rows)} cases from the "
            f"independent generator `tests/independent/phasorgen.py` ({args.seeds} seeds, "
            f"{args.seconds:g} s at 22.1 rpm, held-out at 14.7 rpm and another non-torque "
            "load). Gaps are the absolute RMS orbit gap of the deterministic lines, m; "
            f"median {statistics.median(times):.1f} s per diagnosis.",
            "",
            *table,
            "",
            *per_case,
        ]
    )
    if not args.no_docs:
        update_section("gap", body)
    print(np.round([r["shrink"] for r in rows], 3).tolist())


if __name__ == "__main__":
    main()
