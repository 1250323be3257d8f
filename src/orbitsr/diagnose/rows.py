"""The ``causes[]`` rows of a gap diagnosis: each cause's best model, described.

For every cause the best model that contains it gives its score, its evidence
(how much worse that model scores without it), its physical parameters with
standard errors and units, the held-out gap it leaves, and the causes it
cannot be told apart from, with the run that would separate them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from orbitsr.diagnose.causes import Cause
from orbitsr.diagnose.decompose import Pair
from orbitsr.diagnose.search import ModelFit, Ranking, Search

__all__ = ["INDISTINGUISHABLE", "cause_rows", "held_gap", "orbit_gap", "rms"]

INDISTINGUISHABLE = 10.0  # score units


def orbit_gap(diff: np.ndarray) -> float:
    """RMS distance between two orbits' deterministic parts: √Σ|ΔF|² + |ΔB|², m."""
    return float(math.sqrt(np.sum(np.abs(diff) ** 2)))


def rms(values: list[float]) -> float:
    return float(math.sqrt(sum(v * v for v in values) / len(values))) if values else 0.0


def held_gap(fit: ModelFit, held: list[Pair]) -> float:
    """The held-out orbit gap ``fit`` leaves, RMS over the held-out pairs, m."""
    return rms([orbit_gap(p.measured.phasor - fit.corrected[p.label]) for p in held])


def _unit(name: str) -> str:
    for suffix, unit in (
        ("_m_per_Nm", "m/(N·m)"),
        ("_m_per_kN", "m/kN"),
        ("_rad", "rad"),
        ("_s", "s"),
        ("_m", "m"),
    ):
        if name.endswith(suffix):
            return unit
    return "1"


def _parameters(fit: ModelFit, cause: Cause, train: list[Pair], alpha: float) -> dict[str, Any]:
    raw = fit.parameters(cause)
    out: dict[str, Any] = {}
    names = list(raw)
    done: set[str] = set()
    for name in names:
        if name in done:
            continue
        if name.endswith("_re") and name[:-3] + "_im" in raw:
            stem = name[:-3]
            (re, sre), (im, sim) = raw[name], raw[stem + "_im"]
            amp = math.hypot(re, im)
            se = math.hypot(re * sre, im * sim) / amp if amp > 0 else math.hypot(sre, sim)
            out[stem] = {"value": amp, "se": se, "units": _unit(stem)}
            out[stem.removesuffix("_m") + "_phase_rad"] = {
                "value": math.atan2(im, re),
                "se": se / amp if amp > 0 else None,
                "units": "rad",
            }
            done |= {name, stem + "_im"}
            continue
        value, se = raw[name]
        out[name] = {"value": value, "se": None if math.isnan(se) else se, "units": _unit(name)}
    if "gain_minus_1" in out:
        g = out.pop("gain_minus_1")
        out["gain"] = {"value": 1.0 + g["value"], "se": g["se"], "units": "1"}
    if cause.effect == "carrier_runout" and cause.kind == "parameter_error" and "gain" in out:
        # the model's ε_C from its backward 1p (Eqs. 1-2: radius ε_C cos α), recalibrated
        k = next(i for i, t in enumerate(train[0].terms) if t.parts == (("carrier", 1),))
        sim = abs(train[0].simulated.phasor[k, 1]) / math.cos(alpha)
        g = out["gain"]
        out["epsilon_C_corrected_m"] = {
            "value": g["value"] * sim,
            "se": (g["se"] or 0.0) * sim,
            "units": "m",
        }
    if "shaft_angle_rad" in out:
        out["shaft_angle_deg"] = {
            "value": math.degrees(out["shaft_angle_rad"]["value"]),
            "se": None,
            "units": "deg",
        }
    return out


def _separating_run(a: Cause, b: Cause) -> str:
    scalings = {a.scaling, b.scaling}
    if "non_torque_load" in scalings or "loads" in scalings:
        return f"a run at another non-torque load separates {a.effect} from {b.effect}"
    if "torque" in scalings:
        return f"a run at another torque separates {a.effect} from {b.effect}"
    if {a.variant, b.variant} & {"start time"}:
        return f"a run at another speed separates {a.effect} from {b.effect}"
    if "simulation" in scalings:
        return (
            f"a run at an operating point where the model's own lines change separates "
            f"{a.effect} from {b.effect}"
        )
    return f"a run at another operating point may separate {a.effect} from {b.effect}"


def cause_rows(
    search: Search, ranking: Ranking, train: list[Pair], held: list[Pair], alpha: float
) -> list[dict[str, Any]]:
    owners: dict[str, tuple[Cause, ModelFit]] = {}
    for fit in ranking.best_for.values():
        for c in fit.causes:
            if ranking.best_for.get(c.key) is fit:
                owners[c.key] = (c, fit)
    # one entry per effect and kind: its best variant
    best: dict[tuple[str, str], tuple[Cause, ModelFit]] = {}
    for c, fit in owners.values():
        k = (c.effect, c.kind)
        if k not in best or (bool(fit.flags), fit.score) < (
            bool(best[k][1].flags),
            best[k][1].score,
        ):
            best[k] = (c, fit)
    rec = ranking.recommended
    base_score = ranking.empty.score

    def evidence(c: Cause, fit: ModelFit) -> float:
        """How much worse its best model scores without it: the cause's own share."""
        return search.evaluate(tuple(d for d in fit.causes if d is not c)).score - fit.score

    def shrinks_model(c: Cause, fit: ModelFit) -> bool:
        """A shaft-fixed correction that makes the model's own present lines smaller."""
        if c.kind != "missing_effect" or not c.free_phasor or c.scaling != "constant":
            return False
        contrib = search._contribution(fit, c)
        change, present_lines = 0.0, False
        for p in train:
            s, add = p.simulated.phasor, contrib.get(p.label)
            if add is None:
                continue
            cells = np.abs(add) > 0
            present_lines |= bool((cells & search.ctx.simulated_present).any())
            change += float(np.sum(np.abs(s + add)[cells] ** 2 - np.abs(s)[cells] ** 2))
        return present_lines and change < 0

    entries: list[tuple[dict[str, Any], Cause]] = []
    for c, fit in best.values():
        mis_sized = shrinks_model(c, fit)
        entries.append(
            (
                {
                    "effect": c.effect,
                    "kind": "parameter_error" if mis_sized else c.kind,
                    "variant": c.variant
                    + (" (shrinks the model's own line)" if mis_sized else ""),
                    "description": c.description,
                    "scaling": c.scaling,
                    "score": fit.score,
                    "evidence": evidence(c, fit),
                    "improvement": base_score - fit.score,
                    "in_model": [d.effect for d in fit.causes if d is not c],
                    "parameters": _parameters(fit, c, train, alpha),
                    "components": c.components,
                    "heldout_after_m": held_gap(fit, held),
                    "physical": not fit.flags,
                    "flags": fit.flags,
                    "recommended": c in rec.causes,
                },
                c,
            )
        )
    # best model's score first; a cause whose own share is nil rides on another's model
    entries.sort(key=lambda e: (not e[0]["physical"], e[0]["evidence"] <= 0, e[0]["score"]))
    for r, c in entries:
        twins = [
            (o, oc)
            for o, oc in entries
            if o is not r
            and o["kind"] == r["kind"] == "missing_effect"
            and o["physical"]
            and r["physical"]
            and abs(o["score"] - r["score"]) < INDISTINGUISHABLE
            and min(o["evidence"], r["evidence"]) > 0
            and set(o["components"]) & set(r["components"])
        ]
        r["indistinguishable_from"] = [o["effect"] for o, _ in twins]
        r["separated_by"] = [_separating_run(c, oc) for _, oc in twins]
        # the same effect missing and mis-sized, equally supported: the runs cannot say
        # whether the model lacks it or has it at the wrong size
        other = next(
            (
                o
                for o, _ in entries
                if o["effect"] == r["effect"]
                and {o["kind"], r["kind"]} == {"missing_effect", "parameter_error"}
                and o["physical"]
                and r["physical"]
                and abs(o["score"] - r["score"]) < INDISTINGUISHABLE
                and min(o["evidence"], r["evidence"]) > 0
            ),
            None,
        )
        r["other_kind_fits"] = None if other is None else other["kind"]
        if other is not None:
            lo, hi = sorted((r["score"], other["score"]))
            r["separated_by"].append(
                f"missing or mis-sized {r['effect']}: these runs score both alike "
                f"({lo:.1f} and {hi:.1f}); a run at another speed or load, where the "
                "model's own line and a missing one would change differently, separates them"
            )
    return [r for r, _ in entries]
