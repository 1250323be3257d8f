"""The ``causes[]`` rows of a gap diagnosis: each cause's best model, described.

For every candidate cause the best model that contains it gives its score,
its evidence (how much worse that model scores without it), its probability,
its physical parameters with standard errors (in SI and in engineering units:
µm, mrad, µm/kN, %), and the validation gap it leaves. A parameter the points
cannot determine has its SE reported as undetermined (None).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from orbitsr.diagnose.cause import Cause
from orbitsr.diagnose.cv import Evaluator, Model
from orbitsr.diagnose.posterior import Scored, Selection

__all__ = [
    "display",
    "judged_remaining",
    "orbit_gap",
    "rms",
    "validation_gap",
    "weigh_causes",
]


def orbit_gap(diff: np.ndarray) -> float:
    """RMS distance between two orbits' deterministic parts: √Σ|ΔF|² + |ΔB|², m."""
    return float(math.sqrt(np.sum(np.abs(diff) ** 2)))


def rms(values: list[float]) -> float:
    return float(math.sqrt(sum(v * v for v in values) / len(values))) if values else 0.0


# SI unit -> (engineering unit, factor)
_ENGINEERING = {
    "m": ("µm", 1e6),
    "rad": ("mrad", 1e3),
    "m/kN": ("µm/kN", 1e6),
    "m/(N·m)": ("µm/(kN·m)", 1e9),
    "s": ("ms", 1e3),
    "1": ("%", 100.0),
    "deg": ("deg", 1.0),
}


def _unit(name: str) -> str:
    for suffix, unit in (
        ("_m_per_Nm", "m/(N·m)"),
        ("_m_per_kN", "m/kN"),
        ("_rad", "rad"),
        ("_deg", "deg"),
        ("_s", "s"),
        ("_m", "m"),
    ):
        if name.endswith(suffix):
            return unit
    return "1"


def display(value: float, se: float | None, unit: str, offset: float = 0.0) -> str:
    """``1.23 ± 0.05 µm`` (``± undetermined`` where the SE is not known)."""
    eng, f = _ENGINEERING.get(unit, (unit, 1.0))
    v = (value - offset) * f
    if se is None or not math.isfinite(se):
        return f"{v:.3g} ± undetermined {eng}"
    s = se * f
    digits = max(0, min(4, 1 - math.floor(math.log10(abs(s)))) if s > 0 else 2)
    if s > 0 and round(s, digits) == 0:
        # an SE below the fourth decimal would print as ± 0.0000: give its size
        return f"{v:.{digits}f} ± {s:.1g} {eng}"
    return f"{v:.{digits}f} ± {s:.{digits}f} {eng}"


def _param(value: float, se: float | None, unit: str, offset: float = 0.0) -> dict[str, Any]:
    se = None if se is None or not math.isfinite(se) else se
    return {"value": value, "se": se, "units": unit, "display": display(value, se, unit, offset)}


def _parameters(scored: Scored, cause: Cause) -> dict[str, Any]:
    raw = scored.fit.parameters(cause)
    out: dict[str, Any] = {}
    done: set[str] = set()
    for name in raw:
        if name in done:
            continue
        if name.endswith("_re") and name[:-3] + "_im" in raw:
            stem = name[:-3]
            (re, sre), (im, sim) = raw[name], raw[stem + "_im"]
            amp = math.hypot(re, im)
            se = math.hypot(re * sre, im * sim) / amp if amp > 0 else math.hypot(sre, sim)
            unit = _unit(stem)
            out[stem] = _param(amp, se, unit)
            phase_se = se / amp if amp > 0 and math.isfinite(se) else None
            out[stem.removesuffix("_m") + "_phase_rad"] = _param(
                math.atan2(im, re), phase_se, "rad"
            )
            done |= {name, stem + "_im"}
            continue
        value, se = raw[name]
        if name == "gain_minus_1":
            out["gain"] = _param(1.0 + value, se, "1", offset=1.0)
            out["gain"]["display"] = display(value, se, "1") + " from 1"
        elif name == "gain":
            out["gain"] = _param(value, se, "1", offset=1.0)
        else:
            out[name] = _param(value, se, _unit(name))
    if "shaft_angle_rad" in out:
        v = out["shaft_angle_rad"]["value"]
        out["shaft_angle_deg"] = _param(math.degrees(v), None, "deg")
    return out


def judged_remaining(ev: Evaluator, sel: Selection, model: Model) -> dict[int, np.ndarray]:
    """Each judged point's measured phasors less ``model``'s correction of its
    simulation, the model fitted on the point's fold (K, 2 per point), m."""
    out: dict[int, np.ndarray] = {}
    for train, held in sel.design.folds:
        fit = ev.fit(model, train)
        for i in held:
            out[i] = ev.pairs[i].measured.phasor - ev.corrected(fit, i)
    return out


def validation_gap(ev: Evaluator, sel: Selection, scored: Scored) -> float:
    """RMS over judged points of the orbit gap ``scored``'s model leaves (each point
    predicted from its fold's fitting points), m."""
    return rms([orbit_gap(r) for r in judged_remaining(ev, sel, scored.model).values()])


def _sigmoid(x: float) -> float:
    return 1.0 / (1.0 + math.exp(-min(max(x, -700.0), 700.0)))


def weigh_causes(
    ev: Evaluator, sel: Selection, causes: list[Cause]
) -> list[tuple[dict[str, Any], Scored, Cause]]:
    """One row per effect and kind: its best variant's best model, described, with the
    model and the variant; for a cause of the recommended model, that model."""
    rec = sel.recommended
    in_rec = {d.key for d in rec.model}

    def rank(c: Cause, s: Scored) -> tuple[bool, bool, float]:
        return (c.key in in_rec, s.usable, s.score)

    best: dict[tuple[str, str], tuple[Cause, Scored]] = {}
    for c in causes:
        if not any(any(d.key == c.key for d in s.model) for s in sel.scored.values()):
            continue
        # a recommended cause is described as it stands in the recommended model (its
        # parameters, and whether it resizes the model's lines there): the user acts on
        # that model, and its best model elsewhere may call it otherwise
        s = rec if c.key in in_rec else sel.best_for(c)
        k = (c.effect, c.kind)
        if k not in best or rank(c, s) > rank(*best[k]):
            best[k] = (c, s)
    rows: list[tuple[dict[str, Any], Scored, Cause]] = []
    for c, s in best.values():
        without = tuple(d for d in s.model if d.key != c.key)
        base = sel.scored.get(frozenset(d.key for d in without))
        evidence = s.score - base.score if base is not None else float("nan")
        resized = c.key in s.mis_sized
        kind = "parameter_error" if resized else c.kind
        if kind == "missing_effect":
            prob = sel.effect_probability.get(c.effect, 0.0)
        elif c.key in in_rec:
            prob = sel.nuisance_probability.get(c.key, _sigmoid(evidence))
        else:
            prob = _sigmoid(evidence) if math.isfinite(evidence) else 0.0
        row = {
            "effect": c.effect,
            "kind": kind,
            "variant": c.variant
            + (" (the model's own lines, resized and turned)" if resized else ""),
            "description": c.description,
            "scaling": c.scaling,
            "probability": prob,
            "recommended": c.key in in_rec,
            "score": s.score,
            "evidence": evidence,
            "in_model": [d.effect for d in s.model if d.key != c.key],
            "parameters": _parameters(s, c),
            "components": c.components,
            "validation_after_m": validation_gap(ev, sel, s),
            "physical": s.usable,
            "flags": s.flags,
        }
        rows.append((row, s, c))
    rows.sort(
        key=lambda rs: (
            not rs[0]["recommended"],
            -float(rs[0]["probability"]),
            -float(rs[0]["score"]),
        )
    )
    return rows
