"""``orbitsr.gap``: where a simulation departs from a measurement, which cause, how far it shrinks.

1. *Where* (:mod:`~orbitsr.diagnose.where`): every line of every pair per
   whirl and channel, measured and simulated phasor, their difference with a
   standard error that holds under coloured residuals, a z-score and a status;
   the load share per planet and row.
2. *Which cause* (:mod:`~orbitsr.diagnose.causes`,
   :mod:`~orbitsr.diagnose.search`): hypotheses of four kinds with few
   physical parameters, fitted on the training pair(s), ranked by the
   SE-weighted χ² of the held-out gap that remains plus a penalty per
   parameter; causes the pairs cannot tell apart are reported together, with
   the run that would separate them.
3. *How far*: the recommended causes applied; the absolute held-out orbit gap
   before and after (m), the noise floor, and the shrink 1 − after/before.
   The naive phasor-difference baseline is reported beside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from orbitsr.diagnose.causes import Cause, Context, candidate_causes
from orbitsr.diagnose.decompose import (
    Pair,
    check_pair,
    decompose_pair,
    overlap,
    split_in_time,
    terms_for,
)
from orbitsr.diagnose.search import ModelFit, Ranking, Search, rank
from orbitsr.diagnose.where import load_rows, present, where_rows
from orbitsr.discover import discover, orbit_data
from orbitsr.exceptions import GapError
from orbitsr.io.jsonout import dump_json
from orbitsr.library.custom import fixed_frequency_term
from orbitsr.run import Run
from orbitsr.search.linear import Data, hac_covariance
from orbitsr.search.linear import fit as fit_terms

__all__ = ["GAP_SCHEMA", "GapResult", "gap"]

GAP_SCHEMA = "orbitsr.gap/2"
INDISTINGUISHABLE = 10.0  # score units
EXCESS_RATIO = 2.0


@dataclass
class GapResult:
    """What :func:`gap` found; ``to_dict()`` is the ``orbitsr.gap/2`` document."""

    runs: list[dict[str, Any]]
    where: list[dict[str, Any]]
    loadshare_where: list[dict[str, Any]]
    causes: list[dict[str, Any]]
    recommended: list[str]
    gap: dict[str, Any]
    baseline: dict[str, Any]
    open_search: list[dict[str, Any]]
    heldout: str
    pairs: list[Pair] = field(repr=False, default_factory=list)
    ranking: Ranking | None = field(repr=False, default=None)
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": GAP_SCHEMA,
            "runs": self.runs,
            "where": self.where,
            "loadshare_where": self.loadshare_where,
            "causes": self.causes,
            "recommended": self.recommended,
            "gap": self.gap,
            "baseline": self.baseline,
            "open_search": self.open_search,
            "heldout": self.heldout,
            "notes": self.notes,
        }

    def to_json(self, path: str | Path | None = None) -> str:
        return dump_json(self.to_dict(), path)

    @property
    def first_missing_effect(self) -> str | None:
        """The best-ranked missing effect (None if no cause is a missing effect)."""
        return next(
            (
                c["effect"]
                for c in self.causes
                if c["kind"] == "missing_effect" and c["physical"] and c["evidence"] > 0
            ),
            None,
        )


# -- the orbit gap in metres ------------------------------------------------


def orbit_gap(diff: np.ndarray) -> float:
    """RMS distance between two orbits' deterministic parts: √Σ|ΔF|² + |ΔB|², m."""
    return float(math.sqrt(np.sum(np.abs(diff) ** 2)))


def _rms(values: list[float]) -> float:
    return float(math.sqrt(sum(v * v for v in values) / len(values))) if values else 0.0


def _floor(pair: Pair) -> float:
    """Expected orbit gap of a perfect model: the phasors' own estimation error, m."""
    return float(math.sqrt(np.sum(2.0 * pair.difference_var)))


def _relative(pair: Pair, diff: np.ndarray) -> float:
    """Σ over lines of |Δ|² over the line's own size (a wholly missing line counts 1)."""
    m, s = pair.measured.phasor, pair.simulated.phasor
    size = np.maximum(np.sum(np.abs(m) ** 2, axis=1), np.sum(np.abs(s) ** 2, axis=1))
    ok = size > 50 * np.sum(pair.difference_var, axis=1)
    return float(np.sum(np.sum(np.abs(diff) ** 2, axis=1)[ok] / size[ok]))


def _shrink(before: float, after: float) -> float:
    return 0.0 if before <= 0 else 1.0 - after / before


# -- context from the training pairs ----------------------------------------


def _context(train: list[Pair], alpha: float) -> Context:
    first = train[0]
    mp = np.zeros(first.difference.shape, bool)
    sp = np.zeros_like(mp)
    excess = np.zeros_like(mp)
    for p in train:
        m, s = p.measured, p.simulated
        # one detection limit for both runs: a noise-free model's 0.1 µm line the
        # measurement cannot resolve is not "spurious"
        pm, ps = present(m.phasor, p.difference_var), present(s.phasor, p.difference_var)
        mp |= pm
        sp |= ps
        se = np.sqrt(p.difference_var)
        big = np.abs(s.phasor) > EXCESS_RATIO * np.abs(m.phasor)
        excess |= ps & (~pm | (big & (np.abs(p.difference) > 5 * se)))
    keys = sorted(set.intersection(*[set(p.measured.load) & set(p.simulated.load) for p in train]))
    torque = first.measured.op.torque_kNm
    return Context(
        measured_present=mp,
        simulated_present=sp,
        excess=excess,
        spurious=sp & ~mp,
        alpha=alpha,
        torque_ref_kNm=torque if torque else None,
        load_keys=keys,
    )


# -- describing a cause -----------------------------------------------------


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


def _held_gap(fit: ModelFit, held: list[Pair]) -> float:
    return _rms([orbit_gap(p.measured.phasor - fit.corrected[p.label]) for p in held])


def _causes(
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
                    "heldout_after_m": _held_gap(fit, held),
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
    return [r for r, _ in entries]


# -- the naive baseline ------------------------------------------------------


def naive_baseline(train: list[Pair], held: list[Pair]) -> dict[str, Any]:
    """Subtract the phasors, add the training difference to the held-out simulation."""
    diff = np.mean([p.difference * np.conj(p.rotation) for p in train], axis=0)
    after = _rms([orbit_gap(p.difference - diff * p.rotation) for p in held])
    before = _rms([orbit_gap(p.difference) for p in held])
    k = int(np.argmax(np.sum(np.abs(diff) ** 2, axis=1)))
    return {
        "description": "held-out simulation + the training pair's measured − simulated phasors",
        "largest_difference": train[0].keys[k],
        "heldout_before_m": before,
        "heldout_after_m": after,
        "heldout_shrink": _shrink(before, after),
    }


# -- the open search -------------------------------------------------------


def _stands_out(data: Data, frequency_hz: float) -> bool:
    """Whether a line at ``frequency_hz`` stands 5 HAC standard errors above zero."""
    model = fit_terms(data, [fixed_frequency_term(frequency_hz)])
    cov, _ = hac_covariance(data, model)
    se = np.sqrt(np.maximum(np.real(np.diag(cov))[1:], 0.0) / 2)
    return bool(np.any(np.abs(model.coef[1:]) > 5 * se))


def _open_search(measured: Run, pair: Pair) -> list[dict[str, Any]]:
    """Lines the measurement holds outside every cause's lines: discovery on its residual.

    The measured run minus its own fit on the shared lines (subtracting the
    simulated time series instead would turn any difference in the two runs'
    speed records into false lines).
    """
    from orbitsr.kinematics import Kinematics
    from orbitsr.search.linear import design

    kin = Kinematics.from_run(measured)
    phi = design(pair.terms, kin.carrier_angle, measured.time)
    coef = np.concatenate([[0.0], pair.measured.phasor.ravel()])
    w = (measured.sun_z + 1j * measured.sun_y) - phi @ coef
    resid = measured.with_data(
        data={"/sun/y": w.imag, "/sun/z": w.real}, name=f"{measured.name} (residual)"
    )
    found = discover(resid).to_dict()
    data = orbit_data(resid, kin)
    out = []
    for t in found["terms"]:
        amp = max(t["amplitude_m"], t["backward_amplitude_m"])
        if t["component"] == "unexplained" and not _stands_out(data, t["frequency_hz"]):
            continue  # discovery's white-noise test; coloured noise makes such lines
        row = {
            "component": t["component"],
            "frequency_hz": t["frequency_hz"],
            "amplitude_m": amp,
            "in_library": t["component"] != "unexplained",
        }
        if "nearest" in t:
            row["nearest"] = t["nearest"]
        out.append(row)
    return sorted(out, key=lambda r: -r["amplitude_m"])


# -- the entry point ---------------------------------------------------------


def _labels(names: list[str]) -> list[str]:
    """Short unique pair labels: the measured runs' file stems (their paths if those clash)."""
    stems = [Path(n).stem if not n.startswith("<") else n for n in names]
    if len(set(stems)) == len(stems):
        return stems
    return [f"{s} #{k + 1}" if stems.count(s) > 1 else s for k, s in enumerate(stems)]


def _pairs(
    measured: Run,
    simulated: Run,
    heldout: list[tuple[Run, Run]],
    train_extra: list[tuple[Run, Run]],
    split: float,
    notes: list[str],
) -> tuple[list[tuple[Run, Run, str, str, float]], str]:
    check_pair(measured, simulated)
    base = overlap(measured, simulated, notes)
    trains = [base, *[overlap(*p, notes) for p in train_extra]]
    for m, s in trains[1:]:
        check_pair(m, s)
    if heldout:
        helds = []
        for m, s in heldout:
            check_pair(m, s)
            diff = measured.gearbox.difference(m.gearbox)
            if diff is not None:
                raise GapError(
                    f"held-out run {m.name} is another gearbox than {measured.name}: "
                    f"/gearbox {diff[0]} is {diff[2]} there and {diff[1]} here"
                )
            helds.append(overlap(m, s, notes))
        out = [(m, s, m.name, "train", 0.0) for m, s in trains]
        out += [(m, s, m.name, "heldout", 0.0) for m, s in helds]
        return out, f"{len(helds)} separate pair(s)"
    m1, m2, origin = split_in_time(base[0], split)
    s1, s2, _ = split_in_time(base[1], split)
    label = f"split in time: first {split:.0%} trains, the rest judges"
    notes.append(
        f"no held-out pair given: the runs were {label}. One operating point cannot "
        "separate causes that scale with it (give --heldout at another load or speed)"
    )
    out = [(m1, s1, m1.name, "train", 0.0), (m2, s2, m2.name, "heldout", origin)]
    out += [(m, s, m.name, "train", 0.0) for m, s in trains[1:]]
    return out, label


def gap(
    measured: Run,
    simulated: Run,
    *,
    heldout: tuple[Run, Run] | list[tuple[Run, Run]] | None = None,
    train: list[tuple[Run, Run]] | None = None,
    split: float = 0.6,
) -> GapResult:
    """Diagnose the gap between ``measured`` and ``simulated``.

    Parameters
    ----------
    measured, simulated : Run
        One operating point, measured and modelled (the model started at the
        same shaft position, as one driven by the measured loads is).
    heldout : (Run, Run) or list of them, optional
        Pairs at other operating points on which the causes fitted here are
        judged. Without any, both runs are split in time: the first ``split``
        trains, the rest judges.
    train : list of (Run, Run), optional
        Further training pairs (other operating points fitted together).

    Returns
    -------
    GapResult
    """
    notes: list[str] = []
    held_list: list[tuple[Run, Run]] = (
        [] if heldout is None else [heldout] if isinstance(heldout, tuple) else list(heldout)
    )
    plan, label = _pairs(measured, simulated, held_list, list(train or []), split, notes)
    terms = terms_for([r for m, s, *_ in plan for r in (m, s)])
    labels = _labels([name for *_, name, _, _ in plan])
    pairs = [
        decompose_pair(m, s, terms, label, role, origin)
        for (m, s, _, role, origin), label in zip(plan, labels, strict=True)
    ]
    train_pairs = [p for p in pairs if p.role == "train"]
    held_pairs = [p for p in pairs if p.role == "heldout"]
    alpha = measured.gearbox.pressure_angle_rad
    ctx = _context(train_pairs, alpha)
    missing, nuisance = candidate_causes(pairs, ctx)
    search = Search(train_pairs, held_pairs, ctx)
    ranking = rank(search, missing, nuisance)
    rec = ranking.recommended
    causes = _causes(search, ranking, train_pairs, held_pairs, alpha)
    held_before = _rms([orbit_gap(p.difference) for p in held_pairs])
    held_after = _held_gap(rec, held_pairs)
    train_after = _rms(
        [orbit_gap(p.measured.phasor - rec.corrected[p.label]) for p in train_pairs]
    )
    rel_before = sum(_relative(p, p.difference) for p in held_pairs)
    rel_after = sum(_relative(p, p.measured.phasor - rec.corrected[p.label]) for p in held_pairs)
    floor = _rms([_floor(p) for p in held_pairs])
    if held_after > held_before:
        notes.append(
            "the recommended causes do not carry over: the held-out gap grows "
            f"({held_before * 1e6:.3f} -> {held_after * 1e6:.3f} µm)"
        )
    order = sorted(
        rec.causes,
        key=lambda c: next(
            (i for i, r in enumerate(causes) if r["effect"] == c.effect and r["kind"] == c.kind),
            99,
        ),
    )
    return GapResult(
        runs=[
            {
                "name": p.measured.name if side == "measured" else p.simulated.name,
                "side": side,
                "pair": p.label,
                "role": p.role,
                "operating_point": (
                    p.measured if side == "measured" else p.simulated
                ).op.to_dict(),
            }
            for p in pairs
            for side in ("measured", "simulated")
        ],
        where=[row for p in pairs for row in where_rows(p)],
        loadshare_where=[row for p in pairs for row in load_rows(p)],
        causes=causes,
        recommended=[c.effect for c in order],
        gap={
            "train_before_m": _rms([orbit_gap(p.difference) for p in train_pairs]),
            "train_after_m": train_after,
            "heldout_before_m": held_before,
            "heldout_after_m": held_after,
            "noise_floor_m": floor,
            "heldout_shrink": _shrink(held_before, held_after),
            "heldout_shrink_above_floor": _shrink(held_before - floor, held_after - floor)
            if held_before > floor
            else 0.0,
            "broadband_noise_m": _rms(
                [math.hypot(p.measured.noise_m, p.simulated.noise_m) for p in held_pairs]
            ),
            "model_error_m": math.sqrt(search.tau2[0]),
            "model_error_relative": math.sqrt(search.rho2),
            "heldout_per_pair": [
                {
                    "pair": p.label,
                    "before_m": orbit_gap(p.difference),
                    "after_m": orbit_gap(p.measured.phasor - rec.corrected[p.label]),
                    "noise_floor_m": _floor(p),
                }
                for p in held_pairs
            ],
            "relative": {
                "heldout_before": rel_before,
                "heldout_after": rel_after,
                "heldout_shrink": _shrink(rel_before, rel_after),
            },
        },
        baseline=naive_baseline(train_pairs, held_pairs),
        open_search=_open_search(plan[0][0], train_pairs[0]),
        heldout=label,
        pairs=pairs,
        ranking=ranking,
        notes=notes,
    )
