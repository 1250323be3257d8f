"""``orbitsr.gap``: where a simulation departs from a measurement, which cause, how far it shrinks.

1. *Where* (:mod:`~orbitsr.diagnose.where`): every line of every pair per
   whirl and channel, measured and simulated phasor, their difference with a
   standard error that holds under coloured residuals, a z-score and a status;
   the load share per planet and row.
2. *Which cause* (:mod:`~orbitsr.diagnose.causes`,
   :mod:`~orbitsr.diagnose.search`, :mod:`~orbitsr.diagnose.rows`):
   hypotheses of four kinds with few physical parameters, fitted on the
   training pair(s), ranked by the SE-weighted χ² of the held-out gap that
   remains plus a penalty per parameter; causes the pairs cannot tell apart
   are reported together, with the run that would separate them.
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

from orbitsr.diagnose.causes import Context, candidate_causes
from orbitsr.diagnose.decompose import (
    Pair,
    check_pair,
    decompose_pair,
    overlap,
    split_in_time,
    terms_for,
)
from orbitsr.diagnose.rows import cause_rows, held_gap, orbit_gap, rms
from orbitsr.diagnose.search import Ranking, Search, rank
from orbitsr.diagnose.where import load_rows, present, where_rows
from orbitsr.discovery import discover, nearest_source, orbit_data
from orbitsr.exceptions import GapError
from orbitsr.io.jsonout import dump_json
from orbitsr.kinematics import Kinematics
from orbitsr.library.base import display_name
from orbitsr.library.custom import fixed_frequency_term
from orbitsr.run import Run
from orbitsr.search.linear import Data, design, hac_covariance
from orbitsr.search.linear import fit as fit_terms
from orbitsr.threads import one_blas_thread

__all__ = ["GAP_SCHEMA", "GapResult", "gap"]

GAP_SCHEMA = "orbitsr.gap/2"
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


def _context(train: list[Pair]) -> Context:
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
        torque_ref_kNm=torque if torque else None,
        load_keys=keys,
    )


# -- the naive baseline ------------------------------------------------------


def naive_baseline(train: list[Pair], held: list[Pair]) -> dict[str, Any]:
    """Subtract the phasors, add the training difference to the held-out simulation."""
    diff = np.mean([p.difference * np.conj(p.rotation) for p in train], axis=0)
    after = rms([orbit_gap(p.difference - diff * p.rotation) for p in held])
    before = rms([orbit_gap(p.difference) for p in held])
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
    kin = Kinematics.from_run(measured)
    phi = design(pair.terms, kin.carrier_angle, measured.time)
    coef = np.concatenate([[0.0], pair.measured.phasor.ravel()])
    w = (measured.sun_z + 1j * measured.sun_y) - phi @ coef
    resid = measured.with_data(
        data={"/sun/y": w.imag, "/sun/z": w.real}, name=f"{measured.name} (residual)"
    )
    found = discover(resid)  # typed: its terms and their phasors, not its JSON
    data = orbit_data(resid, kin)
    out = []
    for term, s in zip(found.selected.terms, found.stats, strict=True):
        f = term.frequency_hz(kin)
        outside = term.component == "unexplained"
        if outside and not _stands_out(data, f):
            continue  # discovery's white-noise test; coloured noise makes such lines
        row: dict[str, Any] = {
            "component": display_name(term),
            "frequency_hz": f,
            "amplitude_m": max(abs(s.forward), abs(s.backward)),
            "in_library": not outside,
        }
        if outside:
            row["nearest"] = nearest_source(kin, f)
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


@one_blas_thread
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
    ctx = _context(train_pairs)
    missing, nuisance = candidate_causes(pairs, ctx)
    search = Search(train_pairs, held_pairs, ctx)
    ranking = rank(search, missing, nuisance)
    rec = ranking.recommended
    causes = cause_rows(search, ranking, train_pairs, held_pairs, alpha)
    held_before = rms([orbit_gap(p.difference) for p in held_pairs])
    held_after = held_gap(rec, held_pairs)
    train_after = rms([orbit_gap(p.measured.phasor - rec.corrected[p.label]) for p in train_pairs])
    rel_before = sum(_relative(p, p.difference) for p in held_pairs)
    rel_after = sum(_relative(p, p.measured.phasor - rec.corrected[p.label]) for p in held_pairs)
    floor = rms([_floor(p) for p in held_pairs])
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
            "train_before_m": rms([orbit_gap(p.difference) for p in train_pairs]),
            "train_after_m": train_after,
            "heldout_before_m": held_before,
            "heldout_after_m": held_after,
            "noise_floor_m": floor,
            "heldout_shrink": _shrink(held_before, held_after),
            "heldout_shrink_above_floor": _shrink(held_before - floor, held_after - floor)
            if held_before > floor
            else 0.0,
            "broadband_noise_m": rms(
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
