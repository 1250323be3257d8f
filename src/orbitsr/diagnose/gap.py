"""``orbitsr.gap``: where a simulation departs from a measurement, which cause, how sure,
and how far the gap shrinks on points that chose nothing.

1. *Where* (:mod:`~orbitsr.diagnose.where`): every line of every pair per
   whirl and channel, measured and simulated phasor, their difference with a
   standard error that holds under coloured residuals, a z-score and a status;
   the load share per planet and row.
2. *Which cause, how sure* (:mod:`~orbitsr.diagnose.causes`,
   :mod:`~orbitsr.diagnose.cv`, :mod:`~orbitsr.diagnose.posterior`): causes of
   four kinds, scored by their cross-validated predictive likelihood across the
   campaign's operating points (leave one point out) less a penalty per
   parameter, turned into a probability per cause. A missing effect is
   recommended at ``threshold`` (0.9) or above; below it the lines it would
   explain stand as "no catalogued cause", with their residual's law across
   the points (:mod:`~orbitsr.diagnose.answer`), and the run that would
   separate the causes still open.
3. *How far* (:mod:`~orbitsr.diagnose.budget`): the absolute orbit gap (m)
   before and after, as a test figure (nested cross-validation: every point
   judged by a model that it neither fitted nor selected), split per line into
   nuisances, causes, model-form residual and noise floor, beside the naive
   baseline.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from orbitsr.diagnose.answer import AMBIGUOUS, best_scored, next_runs, unexplained_lines
from orbitsr.diagnose.budget import Outcome, budget, predict_points
from orbitsr.diagnose.campaign import group_points
from orbitsr.diagnose.causes import Context, candidate_causes
from orbitsr.diagnose.cv import Evaluator, conflicts
from orbitsr.diagnose.decompose import (
    Pair,
    check_pair,
    decompose_pair,
    overlap,
    split_in_time,
    terms_for,
)
from orbitsr.diagnose.posterior import THRESHOLD, Design, Selection, explicit_design, lopo, select
from orbitsr.diagnose.rows import weigh_causes
from orbitsr.diagnose.where import load_rows, present, where_rows
from orbitsr.discovery import discover, nearest_source, orbit_data
from orbitsr.exceptions import GapError
from orbitsr.io.jsonout import dump_json
from orbitsr.kinematics import Kinematics
from orbitsr.library.base import Term, display_name
from orbitsr.run import Run
from orbitsr.search.linear import Data, design, hac_covariance
from orbitsr.search.linear import fit as fit_terms
from orbitsr.threads import one_blas_thread

__all__ = ["GAP_SCHEMA", "GapResult", "gap"]

GAP_SCHEMA = "orbitsr.gap/3"
EXCESS_RATIO = 2.0
SHOWN_P = 0.05  # an effect less probable than this is not listed, nor the most probable
BASELINE_WINS_SE = 1.0  # the baseline "does better" beyond this many combined SEs


@dataclass
class GapResult:
    """What :func:`gap` found; ``to_dict()`` is the ``orbitsr.gap/3`` document."""

    answer: dict[str, Any]
    design: dict[str, Any]
    runs: list[dict[str, Any]]
    where: list[dict[str, Any]]
    loadshare_where: list[dict[str, Any]]
    causes: list[dict[str, Any]]
    probabilities: dict[str, float]
    budget: dict[str, Any]
    unexplained: list[dict[str, Any]]
    next_runs: list[dict[str, Any]]
    open_search: list[dict[str, Any]]
    pairs: list[Pair] = field(repr=False, default_factory=list)
    selection: Selection | None = field(repr=False, default=None)
    evaluator: Evaluator | None = field(repr=False, default=None)
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": GAP_SCHEMA,
            "answer": self.answer,
            "design": self.design,
            "budget": self.budget,
            "causes": self.causes,
            "probabilities": self.probabilities,
            "unexplained": self.unexplained,
            "next_runs": self.next_runs,
            "where": self.where,
            "loadshare_where": self.loadshare_where,
            "runs": self.runs,
            "open_search": self.open_search,
            "notes": self.notes,
        }

    def to_json(self, path: str | Path | None = None) -> str:
        return dump_json(self.to_dict(), path)

    @property
    def recommended(self) -> list[str]:
        """The recommended missing effects (probability at or above the threshold)."""
        return [c["effect"] for c in self.answer["missing_effects"]]

    @property
    def first_missing_effect(self) -> str | None:
        """The missing effect the answer leads with, recommended or not.

        Of several recommended, the one with the most evidence (the answer's
        order); else the most probable. None if there is none at ``SHOWN_P`` or
        above: an effect the answer does not list is no finding, however it
        ranks among the improbable.
        """
        if self.recommended:
            return self.recommended[0]
        probs = {k: v for k, v in self.probabilities.items() if k != "none"}
        top = max(probs, key=lambda k: probs[k]) if probs else None
        return top if top is not None and probs[top] >= SHOWN_P else None


# -- context -----------------------------------------------------------------


def _context(pairs: list[Pair]) -> Context:
    first = pairs[0]
    mp = np.zeros(first.difference.shape, bool)
    sp = np.zeros_like(mp)
    lacking = np.zeros_like(mp)  # the model holds a line the measurement lacks
    larger = np.ones_like(mp)  # ... or holds it larger at every point it holds it
    for p in pairs:
        m, s = p.measured, p.simulated
        # one detection limit for both runs: a noise-free model's 0.1 µm line the
        # measurement cannot resolve is not "spurious"
        pm, ps = present(m.phasor, p.difference_var), present(s.phasor, p.difference_var)
        mp |= pm
        sp |= ps
        se = np.sqrt(p.difference_var)
        big = np.abs(s.phasor) > EXCESS_RATIO * np.abs(m.phasor)
        lacking |= ps & ~pm
        # larger at some points only is an added line interfering with the model's
        # (a coupling whose phase turns with the load), not a line in excess
        larger &= ~ps | (big & (np.abs(p.difference) > 5 * se))
    excess = lacking | (larger & sp)
    keys = sorted(set.intersection(*[set(p.measured.load) & set(p.simulated.load) for p in pairs]))
    torques = [p.measured.op.torque_kNm for p in pairs if p.measured.op.torque_kNm]
    return Context(
        measured_present=mp,
        simulated_present=sp,
        excess=excess,
        spurious=sp & ~mp,
        torque_ref_kNm=float(np.mean(torques)) if torques else None,
        load_keys=keys,
    )


# -- the open search -------------------------------------------------------


def _stands_out(data: Data, term: Term) -> bool:
    """Whether ``term`` stands 5 HAC standard errors above zero, tested as found (a
    shaft-locked line stays shaft-locked: as a fixed frequency it smears under ripple)."""
    model = fit_terms(data, [term])
    cov, _ = hac_covariance(data, model)
    se = np.sqrt(np.maximum(np.real(np.diag(cov))[1:], 0.0) / 2)
    return bool(np.any(np.abs(model.coef[1:]) > 5 * se))


def _open_search(measured: Run, pair: Pair) -> list[dict[str, Any]]:
    """Lines the measurement holds outside every cause's lines: discovery on its residual.

    The measured run minus its own fit on the shared lines (subtracting the
    simulated time series instead would turn any difference in the two runs'
    speed records into false lines).
    """
    kin = Kinematics.from_run(measured)
    phi = design(pair.terms, kin.carrier_angle, measured.time)
    coef = np.concatenate([[0.0], pair.measured.phasor.ravel()])
    w = (measured.sun_z + 1j * measured.sun_y) - phi @ coef
    resid = measured.with_data(
        data={"/sun/y": w.imag, "/sun/z": w.real}, name=f"{measured.name} (residual)"
    )
    found = discover(resid)
    data = orbit_data(resid, kin)
    out = []
    for term, s in zip(found.selected.terms, found.stats, strict=True):
        f = term.frequency_hz(kin)
        outside = term.component == "unexplained"
        if outside and not _stands_out(data, term):
            continue  # discovery's white-noise test; coloured noise makes such lines
        row: dict[str, Any] = {
            "component": display_name(term),
            "frequency_hz": f,
            "amplitude_m": max(abs(s.forward), abs(s.backward)),
            "in_library": not outside,
            "locked_to": "time" if term.fixed_hz is not None else "shaft",
        }
        if outside:
            row["nearest"] = nearest_source(kin, f)
        out.append(row)
    return sorted(out, key=lambda r: -r["amplitude_m"])


# -- the plan ----------------------------------------------------------------


def _labels(names: list[str]) -> list[str]:
    """Short unique pair labels: the measured runs' file stems (their paths if those clash)."""
    stems = [Path(n).stem if not n.startswith("<") else n for n in names]
    if len(set(stems)) == len(stems):
        return stems
    return [f"{s} #{k + 1}" if stems.count(s) > 1 else s for k, s in enumerate(stems)]


def _check(measured: Run, pairs: list[tuple[Run, Run]], notes: list[str]) -> list[tuple[Run, Run]]:
    out = []
    for m, s in pairs:
        check_pair(m, s)
        diff = measured.gearbox.difference(m.gearbox)
        if diff is not None:
            raise GapError(
                f"run {m.name} is another gearbox than {measured.name}: "
                f"/gearbox {diff[0]} is {diff[2]} there and {diff[1]} here"
            )
        out.append(overlap(m, s, notes))
    return out


def _plan(
    pairs: list[tuple[Run, Run]],
    heldout: list[tuple[Run, Run]],
    train_extra: list[tuple[Run, Run]],
    split: float,
    notes: list[str],
) -> tuple[list[tuple[Run, Run, str, float]], str]:
    """(measured, simulated, role, origin) per pair, and the design's kind."""
    first = pairs[0][0]
    if len(pairs) > 1 and not heldout and not train_extra:
        checked = _check(first, pairs, notes)
        return [(m, s, "point", 0.0) for m, s in checked], "campaign"
    trains = _check(first, [pairs[0], *train_extra], notes)
    if heldout:
        helds = _check(first, heldout, notes)
        plan = [(m, s, "train", 0.0) for m, s in trains]
        return plan + [(m, s, "heldout", 0.0) for m, s in helds], "train/held-out"
    m1, m2, origin = split_in_time(trains[0][0], split)
    s1, s2, _ = split_in_time(trains[0][1], split)
    notes.append(
        f"one operating point: the runs were split in time (first {split:.0%} trains, the "
        "rest judges). It cannot separate causes that scale with the operating point, and "
        "the figure is a validation figure: give a campaign (--pair, --campaign)"
    )
    plan = [(m1, s1, "train", 0.0), (m2, s2, "heldout", origin)]
    return plan + [(m, s, "train", 0.0) for m, s in trains[1:]], "split in time"


def _design(pairs: list[Pair], kind: str) -> Design:
    if kind == "campaign":
        groups = group_points([p.measured.op for p in pairs])
        if len(groups) < 2:
            raise GapError(
                f"the campaign's {len(pairs)} pairs are all at one operating point: leave-one-"
                "operating-point-out needs two or more (give pairs at other loads, torques or "
                "speeds, or one pair alone to split it in time)"
            )
        return lopo(groups)
    train = tuple(i for i, p in enumerate(pairs) if p.role == "train")
    held = tuple(i for i, p in enumerate(pairs) if p.role == "heldout")
    return explicit_design(train, held)


def _groups(design: Design) -> list[tuple[int, ...]]:
    """What the test figure holds out in turn: each operating point, or each held-out pair."""
    if design.name == "leave-one-operating-point-out":
        return [held for _, held in design.folds]
    return [(i,) for i in design.folds[0][1]]


def _inner(design: Design, group: tuple[int, ...]) -> Design | None:
    """The design without ``group``, or None if too little is left to select on."""
    if design.name == "leave-one-operating-point-out":
        rest = [g for _, g in design.folds if g != group]
        return lopo(rest) if len(rest) >= 2 else None
    others = tuple(i for i in design.folds[0][1] if i not in group)
    return explicit_design(design.fit_points, others) if others else None


# -- the answer ----------------------------------------------------------------


def _evidence_first(cause: dict[str, Any]) -> float:
    e = cause["evidence"]
    return -e if math.isfinite(e) else math.inf


def _answer(
    causes: list[dict[str, Any]],
    sel: Selection,
    bud: dict[str, Any],
    unexplained: list[dict[str, Any]],
    threshold: float,
) -> tuple[dict[str, Any], list[str]]:
    notes = []
    recommended = [c for c in causes if c["recommended"]]
    tot = bud["total"]
    missing = [
        {
            "effect": c["effect"],
            "variant": c["variant"],
            "probability": c["probability"],
            "size": {k: v["display"] for k, v in c["parameters"].items()},
        }
        # the cause that costs the most evidence to leave out leads: probabilities
        # of several recommended effects are all near 1 and do not order them
        for c in sorted(recommended, key=_evidence_first)
        if c["kind"] == "missing_effect"
    ]
    nuisances = [
        {
            "effect": c["effect"],
            "kind": c["kind"],
            "variant": c["variant"],
            "probability": c["probability"],
            "size": {k: v["display"] for k, v in c["parameters"].items()},
        }
        for c in recommended
        if c["kind"] != "missing_effect"
    ]
    top = sorted(sel.effect_probability.items(), key=lambda kv: -kv[1])
    below = [{"effect": e, "probability": p} for e, p in top if p < threshold and p >= SHOWN_P]
    b, a, base = tot["before_m"], tot["after_m"], tot["baseline_after_m"]
    ses = [tot.get("after_se_m"), tot.get("baseline_after_se_m")]
    se = math.hypot(*[x if x is not None and math.isfinite(x) else 0.0 for x in ses])
    baseline_wins = base < a - BASELINE_WINS_SE * se
    if baseline_wins:
        notes.append(
            f"the naive baseline does better: it leaves {base * 1e6:.2f} ± "
            f"{(tot.get('baseline_after_se_m') or 0) * 1e6:.2f} µm against "
            f"{a * 1e6:.2f} ± {(tot.get('after_se_m') or 0) * 1e6:.2f} µm. It copies every "
            "line's mean difference across the points, model-form error included, which no "
            "catalogued cause carries; use it as a correction, the causes as the diagnosis"
        )
    if sel.held_back is not None:
        n = max(sum(len(h) for _, h in sel.design.folds), 1)
        effects = sorted(sel.held_back.hypothesis) or ["no missing effect"]
        grown = math.sqrt(sel.held_back.cv_ss / n) * 1e6
        kept = math.sqrt(sel.empty.cv_ss / n) * 1e6
        company = [c.key for c in sel.held_back.model if c.kind != "missing_effect"]
        notes.append(
            f"the best-scored model ({', '.join(effects)}, with "
            f"{', '.join(company) or 'no nuisance'}) grew the orbit gap of the points that "
            f"judged it ({kept:.2f} -> {grown:.2f} µm "
            "RMS per point, cross-validated): nothing is recommended and the model is left as "
            "it is; its probabilities stand in the causes"
        )
    if a > b:
        notes.append(
            f"the recommended model does not carry over: the {bud['figure']} gap grows "
            f"({b * 1e6:.2f} -> {a * 1e6:.2f} µm)"
        )
    return (
        {
            "missing_effects": missing,
            "nuisances": nuisances,
            "no_catalogued_cause": [
                u["line"] for u in unexplained if u["status"] == "no catalogued cause"
            ],
            "undecided": [u["line"] for u in unexplained if u["status"] == "undecided"],
            "below_threshold": below,
            "p_none": sel.posterior.get(frozenset(), 0.0),
            "threshold": threshold,
            "figure": bud["figure"],
            "before_m": b,
            "before_se_m": tot.get("before_se_m"),
            "after_m": a,
            "after_se_m": tot.get("after_se_m"),
            "baseline_after_m": base,
            "baseline_after_se_m": tot.get("baseline_after_se_m"),
            "se_from": tot.get("se_from"),
            "noise_floor_m": tot["noise_floor_m"],
            "baseline_wins": baseline_wins,
        },
        notes,
    )


@one_blas_thread
def gap(
    measured: Run | None = None,
    simulated: Run | None = None,
    *,
    pairs: list[tuple[Run, Run]] | None = None,
    heldout: tuple[Run, Run] | list[tuple[Run, Run]] | None = None,
    train: list[tuple[Run, Run]] | None = None,
    split: float = 0.6,
    threshold: float = THRESHOLD,
    progress: Callable[[str, int, int], None] | None = None,
    n_jobs: int | None = None,
) -> GapResult:
    """Diagnose the gap between measured and simulated runs.

    Parameters
    ----------
    measured, simulated : Run, optional
        One operating point, measured and modelled (the model started at the
        same shaft position, as one driven by the measured loads is).
    pairs : list of (Run, Run), optional
        A campaign: (measured, simulated) at each operating point. Every model
        is fitted on all points but one and judged on the one left out, in
        turn; the reported figure is a test figure (nested).
    heldout, train : optional
        The special case of one training pair (plus ``train``) judged on
        ``heldout`` pairs. Without any of these, one pair is split in time.
    threshold : float
        A missing effect is recommended at this probability or above.
    progress : callable, optional
        ``progress(stage, done, total)``.
    n_jobs : int, optional
        Processes for the nested selections of the test figure (independent;
        forked where the platform can, the result the same as with one).
        None means 1, as in scikit-learn.

    Returns
    -------
    GapResult
    """
    if not 0.0 < threshold < 1.0 or isinstance(threshold, bool):
        raise GapError(f"threshold must be a probability in (0, 1), got {threshold!r}: e.g. 0.9")
    given = list(pairs or [])
    if measured is not None and simulated is not None:
        given.insert(0, (measured, simulated))
    elif (measured is None) != (simulated is None):
        raise GapError("give both a measured and a simulated run (or pairs=[(m, s), ...])")
    if not given:
        raise GapError("nothing to diagnose: give a measured and a simulated run, or pairs=")
    notes: list[str] = []
    held_list: list[tuple[Run, Run]] = (
        [] if heldout is None else [heldout] if isinstance(heldout, tuple) else list(heldout)
    )
    plan, kind = _plan(given, held_list, list(train or []), split, notes)
    tell = progress or (lambda stage, done, total: None)
    tell("decomposing", 0, len(plan))
    terms = terms_for([r for m, s, *_ in plan for r in (m, s)])
    labels = _labels([m.name for m, *_ in plan])
    decomposed = []
    for k, ((m, s, role, origin), label) in enumerate(zip(plan, labels, strict=True)):
        decomposed.append(decompose_pair(m, s, terms, label, role, origin))
        tell("decomposing", k + 1, len(plan))
    des = _design(decomposed, kind)
    ctx = _context(decomposed)
    missing, nuisance = candidate_causes(decomposed, ctx)
    ev = Evaluator(decomposed, ctx)
    tell("selecting", 0, len(des.folds) + 1)
    sel = select(ev, des, missing, nuisance, threshold)

    def nested(d: Design) -> Selection:
        return select(ev, d, missing, nuisance, threshold)

    groups = _groups(des)
    tell("testing", 0, len(groups))
    outcome: Outcome = predict_points(
        ev,
        sel,
        groups,
        lambda g: _inner(des, g),
        nested,
        n_jobs=n_jobs,
        progress=lambda done, total: tell("testing", done, total),
    )
    ev.anchor = des.points  # the nested selections anchored the angle offset on theirs
    if outcome.kind == "validation":
        notes.append(
            "too few operating points to hold one out of the selection: the gap after is a "
            "validation figure (the points judged also chose the model)"
        )
    bud = budget(outcome, decomposed[0].keys)
    weighed = weigh_causes(ev, sel, [*missing, *nuisance])
    rows = [row for row, _, _ in weighed]
    # each cause below the threshold added alone to the recommended model (in place of a
    # variant of its effect there): what it would explain by itself, not with the
    # company of its best model
    undecided = [
        (row, (*(d for d in sel.recommended.model if not conflicts(d, c)), c))
        for row, s, c in weighed
        if not row["recommended"] and AMBIGUOUS <= row["probability"] < threshold and s.usable
    ]
    unexplained = unexplained_lines(ev, sel, undecided)
    answer, more = _answer(rows, sel, bud, unexplained, threshold)
    answer["best_scored"] = best_scored(ev, sel)
    notes += more
    probs = {"none": sel.posterior.get(frozenset(), 0.0), **sel.effect_probability}
    runs = [
        {
            "name": p.measured.name if side == "measured" else p.simulated.name,
            "side": side,
            "pair": p.label,
            "role": p.role,
            "operating_point": (p.measured if side == "measured" else p.simulated).op.to_dict(),
        }
        for p in decomposed
        for side in ("measured", "simulated")
    ]
    design_doc = {
        "kind": "split in time" if kind == "split in time" else des.name,
        "points": len(des.folds) if kind == "campaign" else len(decomposed),
        "folds": [
            {"fit": [decomposed[i].label for i in t], "judge": [decomposed[i].label for i in h]}
            for t, h in des.folds
        ],
        "figure": outcome.kind,
        # models the selection weighed (each fitted on every fold); the nested
        # selections of the test figure weigh as many again per point
        "models_scored": len(sel.scored),
    }
    return GapResult(
        answer=answer,
        design=design_doc,
        runs=runs,
        where=[row for p in decomposed for row in where_rows(p)],
        loadshare_where=[row for p in decomposed for row in load_rows(p)],
        causes=rows,
        probabilities=probs,
        budget=bud,
        unexplained=unexplained,
        next_runs=next_runs(ev, sel, threshold),
        open_search=_open_search(plan[0][0], decomposed[0]),
        pairs=decomposed,
        selection=sel,
        evaluator=ev,
        notes=notes,
    )
