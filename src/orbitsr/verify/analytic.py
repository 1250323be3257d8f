"""Check a model against the paper's analytic sun-orbit equations.

Eqs. 4–5 (LaCava et al.) model the orbit as three forward circles:

    Sun_Z = E_C cos α cos(ω_C t + θ_C) + E_M cos(2ω_C t + θ_M) + E_S cos(2ω_S t + θ_S)
    Sun_Y = E_C cos α sin(ω_C t + θ_C) + E_M sin(2ω_C t + θ_M) + E_S sin(2ω_S t + θ_S)

Eqs. 1–2 use the mirrored pairing (Z with sine, Y with cosine), a backward
circle. Both are one whirl term each of orbitsr's complex model, so each
paper term is instantiated in the handedness its fitted term has (its larger
whirl direction); the other direction, and every term the paper does not
have, are listed as extra.

The E's and θ's reported are those of Eqs. 4–5 fitted on the data as they
stand (:mod:`orbitsr.verify.constrained`), with standard errors that hold
under coloured residuals; the free model's values are kept beside them. The
sympy check is a claim that can fail: the discovered expression equals
Eqs. 4–5 with those constants plus the neglected terms, within 3 standard
errors per coefficient.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from orbitsr.exceptions import KinematicsError
from orbitsr.kinematics import Kinematics
from orbitsr.pareto import PAPER_R2, ParetoFront
from orbitsr.search.linear import Data, Fit, hac_covariance
from orbitsr.verify.constrained import (
    BLOCKS,
    Identity,
    PaperFit,
    fit_paper,
    hac_var,
    identity,
    wald_extras,
    wrap,
)
from orbitsr.verify.metrics import TermStats

__all__ = ["PAPER_TERMS", "AnalyticCheck", "check_analytic", "paper_parameters"]

# component -> (amplitude name, phase name, source, harmonic, carries cos α)
PAPER_TERMS: dict[str, tuple[str, str, str, int, bool]] = {
    "carrier_1p": ("E_C", "theta_C", "carrier", 1, True),
    "main_shaft_2p": ("E_M", "theta_M", "carrier", 2, False),
    "sun_2p": ("E_S", "theta_S", "sun", 2, False),
}


@dataclass
class AnalyticCheck:
    """How a model relates to Eqs. 4–5 (and 1–2)."""

    parameters: dict[str, float | None]
    standard_errors: dict[str, float | None]
    whirl: dict[str, str]
    r2: float | None  # Eqs. 4-5 alone; None where they cannot be fitted
    matched: list[str]
    missing: list[str]
    extra: list[str]
    sympy_equal: bool
    simplest_above_0_97: dict[str, Any] | None
    members: list[dict[str, Any]] = field(default_factory=list)
    free_parameters: dict[str, float | None] = field(default_factory=dict)
    constrained: PaperFit | None = None  # Eqs. 4-5 fitted on the data
    eqs_1_2: PaperFit | None = None
    identity: Identity | None = None
    neglected: dict[str, float] = field(default_factory=dict)  # Wald test of the extras
    notes: list[str] = field(default_factory=list)


def _major(fwd: complex, bwd: complex) -> str:
    return "forward" if abs(fwd) >= abs(bwd) else "backward"


def _whirls(model: Fit) -> dict[tuple[str, int], tuple[int, int]]:
    """(source label, direction) -> (term, column) of every physical whirl in ``model``.

    For carrier-mounted probes a term's two columns are its component's two
    whirls; for housing-fixed ones each column carries its own (a line's two
    whirls are two terms).
    """
    out: dict[tuple[str, int], tuple[int, int]] = {}
    for k, term in enumerate(model.terms):
        if term.covariate is not None:
            continue  # a slope with a load, not a line
        for col in (0, 1):
            w = term.whirl(col)
            if w is not None and w.sideband_order == 0:
                out.setdefault((w.label, w.direction), (k, col))
    return out


def _coef(
    model: Fit, where: dict[tuple[str, int], tuple[int, int]], label: str, direction: int
) -> complex:
    if (label, direction) not in where:
        return 0j
    k, col = where[(label, direction)]
    return model.phasor(k)[col]


def paper_parameters(
    model: Fit, kin: Kinematics, stats: list[TermStats] | None = None
) -> tuple[dict[str, float | None], dict[str, float | None], dict[str, str]]:
    """E's and θ's of the paper's terms present in ``model`` (and ε_P, β_P).

    A forward term gives Eq. 4–5's constants (z = E cos(ωt + θ)); a backward
    one Eq. 1–2's pairing (z = E sin(ωt + θ')).
    """
    alpha = kin.gearbox.pressure_angle_rad
    params: dict[str, float | None] = {}
    ses: dict[str, float | None] = {}
    whirl: dict[str, str] = {}
    where = _whirls(model)
    for comp, (amp, phase, _src, _h, cos_alpha) in PAPER_TERMS.items():
        params[amp] = params[phase] = ses[amp] = ses[phase] = None
        if comp not in {label for label, _ in where}:
            continue
        fwd, bwd = _coef(model, where, comp, 1), _coef(model, where, comp, -1)
        scale = math.cos(alpha) if cos_alpha else 1.0
        whirl[comp] = _major(fwd, bwd)
        if whirl[comp] == "forward":
            params[amp], params[phase] = abs(fwd) / scale, float(np.angle(fwd))
        else:
            params[amp] = abs(bwd) / scale
            params[phase] = wrap(math.pi / 2 - float(np.angle(bwd)))
        if stats is not None:
            k, col = where[(comp, 1 if whirl[comp] == "forward" else -1)]
            s = stats[k]
            ses[amp] = (s.forward_se if col == 0 else s.backward_se) / scale
            ses[phase] = s.phase_se if col == 0 else s.backward_phase_se
    if ("planet_runout", 1) in where or ("planet_runout", -1) in where:
        fwd = _coef(model, where, "planet_runout", 1)
        bwd = _coef(model, where, "planet_runout", -1)
        whirl["planet_runout"] = _major(fwd, bwd)
        # Eq. 1-2 for planet 1 (φ_1 = 0): amplitude ε_P cos α, phase −β_P − α
        if whirl["planet_runout"] == "forward":
            size, theta = abs(fwd), float(np.angle(fwd))
        else:
            size, theta = abs(bwd), math.pi / 2 - float(np.angle(bwd))
        params["epsilon_P"] = size / math.cos(alpha)
        params["beta_P"] = wrap(-theta - alpha)
    return params, ses, whirl


def _lists(components: list[str]) -> tuple[list[str], list[str], list[str]]:
    matched = [c for c in PAPER_TERMS if c in components]
    missing = [c for c in PAPER_TERMS if c not in components]
    extra = [c for c in components if c not in PAPER_TERMS]
    return matched, missing, extra


def check_analytic(
    model: Fit,
    kin: Kinematics,
    data: Data,
    front: ParetoFront,
    stats: list[TermStats],
) -> AnalyticCheck:
    """Compare ``model`` (and every front member) with Eqs. 4–5."""
    free, free_ses, whirl = paper_parameters(model, kin, stats)
    notes: list[str] = []
    constrained = _fit_or_none(data, kin, "4-5", whirl, notes)
    eqs_1_2 = _fit_or_none(data, kin, "1-2", whirl, notes)
    params: dict[str, float | None] = dict(free)
    ses: dict[str, float | None] = dict(free_ses)
    for paper in (constrained, eqs_1_2):
        if paper is not None:
            params.update(paper.parameters)
            ses.update(paper.standard_errors)
    hac = hac_covariance(data, model, BLOCKS)  # one pass, for the identity and the Wald test
    check = (
        None
        if constrained is None
        else identity(model, kin, constrained, hac_var(data, model, hac))
    )
    components = [t.component for t in model.terms]
    matched, missing, extra = _lists(components)
    for comp in matched:
        minor = "backward" if whirl[comp] == "forward" else "forward"
        extra.append(f"{comp} ({minor} whirl)")
    simplest = front.simplest_above(PAPER_R2)
    members = []
    for eq in front:
        p, _, w = paper_parameters(eq.model, kin)
        m, miss, ex = _lists(eq.components)
        members.append(
            {
                "complexity": eq.complexity,
                "matched": m,
                "missing": miss,
                "extra": ex,
                "parameters": p,
                "whirl": w,
            }
        )
    r2 = None if constrained is None else constrained.r2  # Eqs. 4-5 alone, as discovered
    return AnalyticCheck(
        parameters=params,
        standard_errors=ses,
        whirl=whirl,
        r2=r2,
        matched=matched,
        missing=missing,
        extra=extra,
        sympy_equal=check is not None and check.equal,
        simplest_above_0_97=None
        if simplest is None
        else {"complexity": simplest.complexity, "components": simplest.components},
        members=members,
        free_parameters=free,
        constrained=constrained,
        eqs_1_2=eqs_1_2,
        identity=check,
        neglected={} if constrained is None else wald_extras(data, model, constrained, hac),
        notes=notes,
    )


def _fit_or_none(
    data: Data, kin: Kinematics, equations: str, whirl: dict[str, str], notes: list[str]
) -> PaperFit | None:
    """Eqs. 4-5 or 1-2 fitted, or None (with a note) where a term is not a line:
    for housing-fixed probes a backward carrier 1p is the probes' own offset."""
    try:
        return fit_paper(data, kin, equations, whirl=whirl)
    except KinematicsError as exc:
        notes.append(f"Eqs. {equations} not fitted as they stand: {exc}")
        return None
