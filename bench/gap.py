"""Gap diagnosis on campaigns orbitsr did not make; writes docs/benchmarks.md.

Usage::

    python bench/gap.py --generator forcegen [--seeds 1] [--seconds 300] [--points 9]
    python bench/gap.py --generator chaingen
    python bench/gap.py --generator dynamic     # orbitsr's dynamic model against its QS one
    python bench/gap.py --generator chaingen --keep cases/   # then, with another orbitsr:
    python bench/gap.py --generator chaingen --stored cases/ --campaigns 2 --jobs 1

``forcegen`` (a time-domain quasi-static force balance) and ``chaingen`` (a
geometric chain driving a dynamic sun) live in ``tests/independent/``; each was
written without reading orbitsr or the other, from the run-file contract, the
paper and the GRC facts, with its own model form (nonlinear load laws, its
own coupling mechanism, speed ripple, coloured noise). Each case is a campaign
of operating points measured and simulated, of one kind: one catalogued
effect withheld, an effect mis-sized, an angle offset only, spurious model
lines only, nothing withheld (control), or an effect outside the catalogue.

Per suite it prints, beside the targets of issue 24 and the naive baseline:
the withheld effect first; no missing effect recommended where none is
missing; the precision of the recommended missing effects; "no catalogued
cause" for out-of-catalogue effects; the calibration of the stated
probabilities (reliability table, expected calibration error, Brier score);
the median absolute test shrink (nested cross-validation), ours and the
baseline's; and the time per campaign, with its ratio to the time the same
campaign's decomposition alone takes (measured in the same run).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _docs import update_section

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "independent"))

from orbitsr.diagnose import gap, match_campaign  # noqa: E402
from orbitsr.io import open_run  # noqa: E402

CATALOGUE = (
    "carrier_runout",
    "gravity",
    "structural_flexibility",
    "main_shaft_bending",
    "gear_coupling_misalignment",
    "sun_spline_coupling",
    "planet_runout",
    "mesh_variation",
    "planet_position_error",
    "row_load_asymmetry",
)
NOTHING_MISSING = ("offset_only", "spurious_only", "control", "parameter_error")
BINS = np.linspace(0.0, 1.0, 11)


def diagnose(case_dir: Path, n_jobs: int = 1) -> dict:
    """One campaign diagnosed, scored against its truth."""
    truth = json.loads((case_dir / "truth.json").read_text())
    pairs = match_campaign(case_dir / "measured", case_dir / "simulated", open_run)
    return score(truth, pairs, n_jobs)


def score(truth: dict, pairs: list, n_jobs: int = 1) -> dict:
    stamps: dict[str, float] = {}
    t0 = time.perf_counter()

    def progress(stage: str, done: int, total: int) -> None:
        stamps.setdefault(stage, time.perf_counter() - t0)

    result = gap(pairs=pairs, progress=progress, n_jobs=n_jobs)
    seconds = time.perf_counter() - t0
    ans = result.answer
    withheld = truth.get("withheld")
    catalogued = bool(truth.get("catalogued", True)) and withheld in CATALOGUE
    rec = [m["effect"] for m in ans["missing_effects"]]
    probs = {e: result.probabilities.get(e, 0.0) for e in CATALOGUE}
    return {
        "case": truth["case"],
        "generator": truth.get("generator", "?"),
        "kind": truth["kind"],
        "withheld": withheld if catalogued else None,
        "out_of_catalogue": withheld
        if not catalogued and truth["kind"] == "out_of_catalogue"
        else None,
        "first": result.first_missing_effect,
        "recommended": rec,
        "p_withheld": probs.get(withheld, 0.0) if catalogued else None,
        "probabilities": probs,
        "no_catalogued_cause": ans["no_catalogued_cause"],
        # lines a cause below the threshold would account for: line -> [(effect, kind)]
        "undecided": {
            u["line"]: [(c["effect"], c["kind"]) for c in u["accounted_for_by"]]
            for u in result.unexplained
            if u["status"] == "undecided"
        },
        "before": ans["before_m"],
        "after": ans["after_m"],
        "after_se": ans["after_se_m"],
        "baseline": ans["baseline_after_m"],
        "floor": ans["noise_floor_m"],
        "figure": ans["figure"],
        "averaged": result.budget["total"]["after_averaged_m"],
        "per_point": [pp["recommended"] for pp in result.budget["total"]["per_point"]],
        "seconds": seconds,
        "decompose_seconds": stamps.get("selecting", float("nan")),
    }


def _shrink(before: float, after: float) -> float:
    return 0.0 if before <= 0 else 1.0 - after / before


def calibration(rows: list[dict]) -> tuple[float, float, list[str]]:
    """(expected calibration error, Brier score, reliability table lines)."""
    p, y = [], []
    for r in rows:
        for e, pe in r["probabilities"].items():
            p.append(pe)
            y.append(1.0 if r["withheld"] == e else 0.0)
    pa, ya = np.array(p), np.array(y)
    if not pa.size:
        return float("nan"), float("nan"), []
    idx = np.clip(np.digitize(pa, BINS) - 1, 0, len(BINS) - 2)
    ece, lines = 0.0, ["| stated p | causes | mean stated | right |", "|---|---|---|---|"]
    for b in range(len(BINS) - 1):
        sel = idx == b
        if not sel.any():
            continue
        mp, fr = float(pa[sel].mean()), float(ya[sel].mean())
        ece += sel.sum() / pa.size * abs(mp - fr)
        lines.append(
            f"| {BINS[b]:.1f}–{BINS[b + 1]:.1f} | {int(sel.sum())} | {mp:.3f} | {fr:.3f} |"
        )
    return float(ece), float(np.mean((pa - ya) ** 2)), lines


def summarise(rows: list[dict]) -> tuple[str, list[str]]:
    withheld = [r for r in rows if r["withheld"] is not None and r["kind"] == "missing_effect"]
    clean = [r for r in rows if r["kind"] in NOTHING_MISSING]
    ooc = [r for r in rows if r["out_of_catalogue"] is not None]
    first = sum(r["first"] == r["withheld"] for r in withheld)
    silent = sum(not r["recommended"] for r in clean)
    ooc_silent = sum(not r["recommended"] for r in ooc)
    recs = [(r, e) for r in rows for e in r["recommended"]]
    right = sum(e == r["withheld"] for r, e in recs)
    ece, brier, table = calibration(rows)
    ours = [_shrink(r["before"], r["after"]) for r in withheld] or [0.0]
    base = [_shrink(r["before"], r["baseline"]) for r in withheld] or [0.0]
    ours_all = [_shrink(r["before"], r["after"]) for r in rows] or [0.0]
    base_all = [_shrink(r["before"], r["baseline"]) for r in rows] or [0.0]
    # where the withheld effect was not recommended: is it among an undecided line's causes?
    missed = [r for r in withheld if r["withheld"] not in r["recommended"]]
    offered = sum(
        any(e == r["withheld"] for cs in r.get("undecided", {}).values() for e, _ in cs)
        for r in missed
    )
    # where nothing is missing: a missing effect offered for an undecided line
    alarms = sum(
        any(k == "missing_effect" for cs in r.get("undecided", {}).values() for _, k in cs)
        for r in clean
    )
    secs = [r["seconds"] for r in rows]
    ratio = [r["seconds"] / r["decompose_seconds"] for r in rows if r["decompose_seconds"] > 0]
    ratio_text = f"{statistics.median(ratio):.2f}×" if ratio else "n/a"

    def pct(a: int, n: int) -> str:
        return f"{a}/{n} ({100 * a / n:.0f} %)" if n else "none in this suite"

    lines = [
        "| figure | orbitsr gap | naive baseline | target |",
        "|---|---|---|---|",
        f"| withheld effect first | {pct(first, len(withheld))} | | ≥ 95 % |",
        f"| no missing effect where none is missing (offset, spurious, control, mis-sized) "
        f"| {pct(silent, len(clean))} | 0 % (names a line always) | ≥ 95 % |",
        f"| recommended missing effects that are real (precision) | {pct(right, len(recs))} "
        "| | ≥ 90 % |",
        f"| out of catalogue: no catalogued cause | {pct(ooc_silent, len(ooc))} | | ≥ 95 % |",
        f"| withheld effect not recommended, offered for an undecided line "
        f"| {pct(offered, len(missed))} | | |",
        f"| nothing missing, yet a missing effect offered for an undecided line "
        f"| {pct(alarms, len(clean))} | | 0 % |",
        f"| calibration error (ECE) / Brier | {ece:.3f} / {brier:.4f} | | ≤ 0.1 |",
        f"| median absolute test shrink, withheld cases | {100 * statistics.median(ours):.1f} % "
        f"| {100 * statistics.median(base):.1f} % | beats baseline |",
        f"| median absolute test shrink, all cases | {100 * statistics.median(ours_all):.1f} % "
        f"| {100 * statistics.median(base_all):.1f} % | |",
        f"| seconds per campaign, median (ratio to its decomposition alone) "
        f"| {statistics.median(secs):.1f} s ({ratio_text}) "
        "| | ≤ 60 s |",
    ]
    summary = (
        f"first {pct(first, len(withheld))}; silent {pct(silent, len(clean))}; precision "
        f"{pct(right, len(recs))}; ooc {pct(ooc_silent, len(ooc))}; undecided offers the "
        f"missed withheld {pct(offered, len(missed))}, false {pct(alarms, len(clean))}; "
        f"ECE {ece:.3f} Brier "
        f"{brier:.4f}; shrink {100 * statistics.median(ours):.1f} % vs baseline "
        f"{100 * statistics.median(base):.1f} %; {statistics.median(secs):.1f} s/campaign"
    )
    return summary, [
        *lines,
        "",
        "Reliability of the stated probabilities (every catalogued effect in every case):",
        "",
        *table,
    ]


def _first(r: dict) -> str:
    probs = {k: v for k, v in r["probabilities"].items() if k != "none"}
    if r["first"] is None:  # every effect below the answer's listing threshold
        return f"none listed (top {max(probs.values(), default=0.0):.2f})"
    return f"{r['first']} ({probs[r['first']]:.2f})"


def case_line(r: dict) -> str:
    return (
        f"| {r['case']} | {r['kind']} | {r['withheld'] or r['out_of_catalogue'] or '—'} | "
        f"{_first(r)} | "
        f"{', '.join(r['recommended']) or 'none'} | {r['before'] * 1e6:.2f} → "
        f"{r['after'] * 1e6:.2f} ± {(r['after_se'] or 0) * 1e6:.2f} | {r['baseline'] * 1e6:.2f} |"
    )


def _print(row: dict) -> None:
    print(
        f"{row['case']:42s} {row['kind']:16s} first {row['first']!s:26s} "
        f"rec {','.join(row['recommended']) or '-':24s} "
        f"{row['before'] * 1e6:7.2f} -> {row['after'] * 1e6:6.2f} um "
        f"(baseline {row['baseline'] * 1e6:6.2f}) [{row['seconds']:.0f} s]",
        flush=True,
    )


def generate(generator: str, out: Path, args: argparse.Namespace) -> list[Path]:
    """Every case of the suite written as a campaign folder (truth.json, measured/, simulated/)."""
    dirs = []
    if generator == "dynamic":
        from gap_dynamic import dynamic_suite

        from orbitsr.io import write_run

        for truth, pairs in dynamic_suite(args):
            d = out / truth["case"]
            for side in ("measured", "simulated"):
                (d / side).mkdir(parents=True, exist_ok=True)
            for k, (m, s) in enumerate(pairs):
                write_run(m, d / "measured" / f"p{k}.h5")
                write_run(s, d / "simulated" / f"p{k}.h5")
            (d / "truth.json").write_text(json.dumps(truth))
            dirs.append(d)
        return dirs
    gen = __import__(generator)
    for seed in range(args.seeds):
        for case in gen.CASES:
            if args.only and not any(o in case for o in args.only):
                continue
            dirs.append(gen.make_case(out / f"s{seed}", case, seed, args.seconds, args.points))
    return dirs


def diagnose_all(dirs: list[Path], campaigns: int, n_jobs: int) -> list[dict]:
    """Diagnose each campaign folder, ``campaigns`` at a time (forked processes)."""
    rows = []
    if campaigns > 1:
        import multiprocessing

        with multiprocessing.get_context("fork").Pool(campaigns) as pool:
            for row in pool.imap(diagnose, dirs):
                _print(row)
                rows.append(row)
        return rows
    for d in dirs:
        row = diagnose(d, n_jobs)
        _print(row)
        rows.append(row)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--generator", choices=("forcegen", "chaingen", "dynamic"), required=True)
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--seconds", type=float, default=300.0)
    parser.add_argument("--points", type=int, default=9)
    parser.add_argument("--keep", type=Path, help="keep the generated campaigns here")
    parser.add_argument("--no-docs", action="store_true", help="do not update docs/benchmarks.md")
    parser.add_argument("--only", nargs="*", help="only cases whose name contains one of these")
    parser.add_argument(
        "--jobs", type=int, default=2, help="processes per diagnosis (the CLI uses every core)"
    )
    parser.add_argument(
        "--campaigns",
        type=int,
        default=1,
        help="diagnose this many campaigns at once (then --jobs 1: the seconds per campaign "
        "are then those of one core under a full machine)",
    )
    parser.add_argument(
        "--stored", type=Path, help="diagnose the campaigns kept earlier here (--keep) instead"
    )
    args = parser.parse_args()
    if args.campaigns > 1 and args.jobs > 1:
        parser.error("--campaigns above 1 runs each diagnosis in one process: give --jobs 1")
    with tempfile.TemporaryDirectory() as tmp:
        if args.stored is not None:
            dirs = sorted(d.parent for d in args.stored.rglob("truth.json"))
            if args.only:
                dirs = [d for d in dirs if any(o in d.name for o in args.only)]
        else:
            dirs = generate(args.generator, args.keep or Path(tmp), args)
        rows = diagnose_all(dirs, args.campaigns, args.jobs)
    summary, table = summarise(rows)
    print(summary)
    print("\n".join(table))
    if args.no_docs:
        return
    update_section(f"gap-{args.generator}", docs_body(args, rows, table))


def docs_body(args: argparse.Namespace, rows: list[dict], table: list[str]) -> str:
    """The section of docs/benchmarks.md for one suite's rows."""
    return "\n".join(
        [
            f"## Gap diagnosis on `{args.generator}` campaigns (`bench/gap.py --generator "
            f"{args.generator}`)",
            "",
            f"Measured {time.strftime('%Y-%m-%d')} on this machine (2 cores, shared): "
            f"{len(rows)} campaigns, {args.points} operating points × {args.seconds:g} s, "
            f"{args.seeds} seed(s), {args.jobs} process(es) per diagnosis, "
            f"{args.campaigns} campaign(s) at a time. Gaps are the "
            "absolute RMS orbit gap of the deterministic lines over the campaign's points, "
            "each point predicted by a model it neither fitted nor selected (nested "
            "leave-one-operating-point-out), ± its SE over points.",
            "",
            *table,
            "",
            "| case | kind | withheld | most probable missing effect (p) | recommended "
            "| test gap before → after µm | baseline after µm |",
            "|---|---|---|---|---|---|---|",
            *[case_line(r) for r in rows],
        ]
    )


if __name__ == "__main__":
    main()
