"""What a diagnosis says it does not know: unexplained lines, their laws, the next run.

- *No catalogued cause*: a line whose gap the recommended model leaves (each
  point predicted from the others) standing clear of its noise floor. Across
  the campaign's points its remaining amplitude goes through the law search
  of :mod:`orbitsr.law` (the same forms and description-length selection as
  ``orbitsr laws``): a discovered law of the unmodelled effect.
- *Undecided*: such a line that a catalogued cause below the threshold would
  account for (added alone to the recommended model, it leaves at most half
  the line's gap): the catalogue explains it, the points do not say which
  cause. Each such cause is listed with what it would leave.
- *Which run next*: for two causes the points cannot separate, the operating
  variable on which their physics depends differently, and a value outside
  the campaign's span of it, with the probability that the model lacks one
  of the two.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from orbitsr.diagnose.cv import Evaluator, Model, model_key
from orbitsr.diagnose.posterior import Selection
from orbitsr.diagnose.rows import judged_remaining, validation_gap

__all__ = ["DEPENDS_ON", "best_scored", "next_runs", "unexplained_lines"]

# What each effect's physical size depends on (why a run at another point separates two):
# gravity's sag follows the mesh stiffness, which softens at light torque; a runout is
# geometry; flexibility and bending follow the rotor moment (the non-torque load); the
# coupling's reaction follows torque and misalignment; the load share's excess falls with
# torque; the rows' split follows the moment.
DEPENDS_ON: dict[str, frozenset[str]] = {
    "carrier_runout": frozenset(),
    "planet_runout": frozenset(),
    "gravity": frozenset({"torque_kNm"}),
    "structural_flexibility": frozenset({"non_torque_load_kN"}),
    "main_shaft_bending": frozenset({"non_torque_load_kN"}),
    "gear_coupling_misalignment": frozenset({"torque_kNm", "non_torque_load_kN"}),
    "sun_spline_coupling": frozenset({"torque_kNm"}),
    "mesh_variation": frozenset({"torque_kNm", "speed_rpm"}),
    "planet_position_error": frozenset({"torque_kNm"}),
    "row_load_asymmetry": frozenset({"non_torque_load_kN"}),
}
AMBIGUOUS = 0.05  # both causes at least this probable and neither recommended
UNEXPLAINED_Z = 5.0
MIN_LINE_M = 0.05e-6
ACCOUNTS = 0.5  # a cause accounts for a line when its model leaves at most this share of it
_UNITS = {"torque_kNm": "kN·m", "non_torque_load_kN": "kN", "speed_rpm": "rpm"}
_NAMES = {"torque_kNm": "torque", "non_torque_load_kN": "non-torque load", "speed_rpm": "speed"}


def _variables(ev: Evaluator, points: tuple[int, ...]) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for name in ("non_torque_load_kN", "torque_kNm", "speed_rpm"):
        vals = [getattr(ev.pairs[i].measured.op, name) for i in points]
        if all(v is not None for v in vals):
            out[name] = np.array(vals, float)
    return out


def _proposal(name: str, values: np.ndarray) -> str:
    lo, hi = float(values.min()), float(values.max())
    unit = _UNITS[name]
    if name == "non_torque_load_kN":
        target = hi + max(hi - lo, 200.0) if hi >= -lo else lo - max(hi - lo, 200.0)
    else:
        target = lo / 2 if lo > 0 else hi * 1.5
    span = f"{lo:.4g} {unit}" if math.isclose(lo, hi) else f"{lo:.4g} to {hi:.4g} {unit}"
    return f"a run at {_NAMES[name]} {target:.4g} {unit} (the campaign holds {span})"


def next_runs(ev: Evaluator, sel: Selection, threshold: float) -> list[dict[str, Any]]:
    """Pairs of missing effects the campaign cannot tell apart, and the run that would."""
    probs = sel.effect_probability
    open_ = sorted(
        (e for e, p in probs.items() if AMBIGUOUS <= p < threshold), key=lambda e: -probs[e]
    )
    variables = _variables(ev, sel.design.points)
    out = []
    for i, a in enumerate(open_):
        for b in open_[i + 1 :]:
            differ = DEPENDS_ON.get(a, frozenset()) ^ DEPENDS_ON.get(b, frozenset())
            if differ:
                name = sorted(differ)[0]
                vals = variables.get(name)
                text = (
                    _proposal(name, vals)
                    if vals is not None
                    else f"a run at another {_NAMES[name]}"
                )
                why = f"{a} and {b} depend differently on the {_NAMES[name]}"
            else:
                text = "no operating point: both scale alike"
                why = (
                    f"{a} and {b} depend on the operating point alike; a measurement that "
                    "tells a carrier-fixed from a housing-fixed phasor (probes on the housing) "
                    "or a direct measurement of one of them would separate them"
                )
            either = sum(p for h, p in sel.posterior.items() if a in h or b in h)
            out.append(
                {
                    "causes": [a, b],
                    "probabilities": [probs[a], probs[b]],
                    "either_probability": min(either, 1.0),
                    "run": text,
                    "why": why,
                }
            )
    return out


def best_scored(ev: Evaluator, sel: Selection) -> dict[str, Any] | None:
    """The best-scored physical model where it is not the recommended one, and its gap.

    Its gap is a validation figure whatever the design: the points it is judged
    on chose it.
    """
    usable = [s for s in sel.scored.values() if s.usable]
    if not usable:
        return None
    best = max(usable, key=lambda s: s.score)
    have, rec = model_key(best.model), model_key(sel.recommended.model)
    if have == rec:
        return None
    return {
        "adds": sorted(have - rec),
        "drops": sorted(rec - have),
        "missing_effects": sorted(best.hypothesis),
        "after_m": validation_gap(ev, sel, best),
        "figure": "validation",
    }


def _law(x: np.ndarray, y: np.ndarray, se: np.ndarray, names: list[str]) -> dict[str, Any] | None:
    from orbitsr.law.search import n_symbols, search_amplitude, select

    front = search_amplitude(x, y, se, names, 7)
    chosen, s2 = select([front], y.size, n_symbols(len(names)))
    if chosen is None:
        return None
    import sympy as sp

    expr = sp.N(chosen.expression * 1e6, 3)  # m -> µm
    return {
        "expression_um": str(expr),
        "variables": names,
        "loo_rmse_um": chosen.loo_rmse_m * 1e6 if math.isfinite(chosen.loo_rmse_m) else None,
        "variance_factor": s2,
    }


def _line_rms(remaining: dict[int, np.ndarray], pts: list[int], k: int) -> float:
    return float(np.sqrt(np.mean([np.sum(np.abs(remaining[i][k]) ** 2) for i in pts])))


def unexplained_lines(
    ev: Evaluator,
    sel: Selection,
    undecided: list[tuple[dict[str, Any], Model]] | None = None,
) -> list[dict[str, Any]]:
    """Lines the recommended model leaves clear of the floor, with their residual laws.

    ``undecided`` holds the cause rows below the threshold, each with the
    recommended model plus that cause: a line one of them accounts for is
    *undecided*, not unexplained.
    """
    remaining = judged_remaining(ev, sel, sel.recommended.model)
    if not remaining:
        return []
    pts = sorted(remaining)
    alternatives = [(row, judged_remaining(ev, sel, model)) for row, model in undecided or []]
    first = ev.pairs[pts[0]]
    variables = {k: v for k, v in _variables(ev, tuple(pts)).items() if np.ptp(v) > 0}
    covered = {k for c in sel.recommended.model for k in c.components}
    out = []
    for k, key in enumerate(first.keys):
        amp = np.array([math.sqrt(np.sum(np.abs(remaining[i][k]) ** 2)) for i in pts])
        se = np.array([math.sqrt(np.sum(ev.pairs[i].difference_var[k])) for i in pts])
        z = amp / np.maximum(se, 1e-15)
        if not ((z > UNEXPLAINED_Z) & (amp > MIN_LINE_M)).any():
            continue
        before = np.array([math.sqrt(np.sum(np.abs(ev.pairs[i].difference[k]) ** 2)) for i in pts])
        left = float(np.sqrt(np.mean(amp**2)))
        accounted = [
            {
                "effect": alt["effect"],
                "kind": alt["kind"],
                "probability": alt["probability"],
                "remaining_m": _line_rms(rem, pts, k),
            }
            for alt, rem in alternatives
            if _line_rms(rem, pts, k) <= ACCOUNTS * left
        ]
        row: dict[str, Any] = {
            "line": key,
            "remaining_m": left,
            "before_m": float(np.sqrt(np.mean(before**2))),
            "covered_by_recommended": key in covered or "all" in covered,
            "status": "undecided" if accounted else "no catalogued cause",
            "accounted_for_by": sorted(accounted, key=lambda a: a["remaining_m"]),
            "law": None,
        }
        if len(pts) >= 4 and variables:
            names = sorted(variables)
            x = np.stack([variables[n] for n in names], axis=1)
            row["law"] = _law(x, amp, np.maximum(se, 1e-12), names)
        out.append(row)
    return sorted(out, key=lambda r: -r["remaining_m"])
