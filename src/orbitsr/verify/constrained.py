"""The paper's equations fitted as they stand, and a sympy identity that can fail.

``fit_paper`` fits Eqs. 4–5 (three circles: carrier 1p with cos α, main-shaft
2p, sun 2p, one whirl each) or Eqs. 1–2 (carrier and planet runout, backward,
with φ_i from Eq. 3) *on the data*, not read off the free model: where the
free model holds lines the paper neglects that are not orthogonal to its
terms over the run (a 2p whose amplitude follows a torque ramp is a comb of
lines around 2p), the constrained constants differ, and these are the ones a
modelling engineer would put into Eqs. 4–5. Every constant has a standard
error from batch means (a sandwich over 32 stretches of the run), which holds
under coloured residuals.

``identity`` is the sympy check: the discovered expression, with its fitted
constants, equals Eqs. 4–5 with the constrained constants *plus* the terms
the paper neglected, as an expression identity, coefficient by coefficient of
every e^{iqθ}, within 3 standard errors of their difference. It fails, naming
the term, when the discovered model's paper terms are not the paper's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp
from scipy import stats as st

from orbitsr.kinematics import Kinematics
from orbitsr.library.base import Term
from orbitsr.library.kinematic import make_term
from orbitsr.search.linear import Data, Fit, hac_covariance, herm, hproj, sandwich

__all__ = ["IDENTITY_Z", "Identity", "PaperFit", "fit_paper", "identity", "wald_extras", "wrap"]

BLOCKS = 32
IDENTITY_Z = 3.0  # coefficients agree within this many standard errors of their difference

# equations -> [(component, amplitude, phase, source, harmonic, carries cos α, default whirl)]
EQUATIONS: dict[str, list[tuple[str, str, str, str, int, bool, str]]] = {
    "4-5": [
        ("carrier_1p", "E_C", "theta_C", "carrier", 1, True, "forward"),
        ("main_shaft_2p", "E_M", "theta_M", "carrier", 2, False, "forward"),
        ("sun_2p", "E_S", "theta_S", "sun", 2, False, "forward"),
    ],
    "1-2": [
        ("carrier_1p", "epsilon_C", "beta_C", "carrier", 1, True, "backward"),
        ("planet_runout", "epsilon_P", "beta_P", "planet_rel_carrier", 1, True, "backward"),
    ],
}


@dataclass(frozen=True)
class PaperFit:
    """One of the paper's equations fitted on the data.

    Attributes
    ----------
    equations : str
        ``"4-5"`` or ``"1-2"``.
    parameters, standard_errors : dict of str to float
        E's (m) and θ's (rad) as the paper defines them (Eqs. 1–2: ε and β).
    whirl : dict of str to str
        The handedness each term was fitted in.
    phasors : dict of str to complex
        The fitted whirl phasor of each term (m), and ``offset``.
    phasor_var : dict of str to float
        Per-axis variance of each phasor (HAC), m².
    r2 : float
        R² of the equations alone.
    """

    equations: str
    parameters: dict[str, float]
    standard_errors: dict[str, float]
    whirl: dict[str, str]
    phasors: dict[str, complex]
    phasor_var: dict[str, float]
    r2: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "equations": self.equations,
            "parameters": self.parameters,
            "standard_errors": self.standard_errors,
            "whirl": self.whirl,
            "r2": self.r2,
        }


def wrap(x: float) -> float:
    """An angle in [−π, π)."""
    return float((x + math.pi) % (2 * math.pi) - math.pi)


def _block_fit(phi_of: Any, data: Data, blocks: int) -> tuple[np.ndarray, float, np.ndarray]:
    """Least squares and its batch-means covariance in one pass over the data.

    Per block b only Φ_bᴴΦ_b and Φ_bᴴw_b are kept: the fit is c = (ΣG_b)⁻¹Σh_b
    and each block's score is Φ_bᴴr_b = h_b − G_b c, so the sandwich
    G⁻¹(Σ s_b s_bᴴ)G⁻¹ needs no second pass. Returns (c, rss, per-axis var).
    """
    n = data.n
    blocks = max(2, min(blocks, n // 8))
    edges = np.linspace(0, n, blocks + 1).astype(int)
    gs, hs, ww = [], [], 0.0
    for b in range(blocks):
        sl = slice(edges[b], edges[b + 1])
        phi = phi_of(sl)
        gs.append(herm(phi))
        hs.append(hproj(phi, data.w[sl]))
        ww += float(np.vdot(data.w[sl], data.w[sl]).real)
    g, h = np.sum(gs, axis=0), np.sum(hs, axis=0)
    coef = np.linalg.solve(g, h)
    rss = max(ww - float(np.vdot(h, coef).real), 0.0)
    s = np.array([hb - gb @ coef for gb, hb in zip(gs, hs, strict=True)])
    cov, _ = sandwich(g, s)
    return coef, rss, np.real(np.diag(cov)) / 2


def fit_paper(
    data: Data,
    kin: Kinematics,
    equations: str = "4-5",
    whirl: dict[str, str] | None = None,
    blocks: int = BLOCKS,
) -> PaperFit:
    """Fit Eqs. 4–5 or 1–2 as they stand (offset plus one whirl per term).

    ``whirl`` overrides a term's handedness (the discovered model's larger
    whirl, say); by default Eqs. 4–5 are forward circles and Eqs. 1–2
    backward, as the paper writes them.
    """
    spec = EQUATIONS[equations]
    alpha = kin.gearbox.pressure_angle_rad
    hand = {s[0]: (whirl or {}).get(s[0], s[6]) for s in spec}
    # housing-fixed probes: each whirl is its own column pair (make_term's whirl)
    terms: list[Term] = [
        make_term(kin, s[3], s[4], 1 if hand[s[0]] == "forward" else -1) for s in spec
    ]
    cols = [0] + [1 + 2 * k + (hand[s[0]] == "backward") for k, s in enumerate(spec)]

    def phi_of(sl: slice) -> np.ndarray:
        return data.design(terms, sl)[:, cols]

    coef, rss, var = _block_fit(phi_of, data, blocks)
    tss = float(np.sum(np.abs(data.w - data.w.mean()) ** 2))
    params: dict[str, float] = {}
    ses: dict[str, float] = {}
    phasors: dict[str, complex] = {"offset": complex(coef[0])}
    pvar: dict[str, float] = {"offset": float(var[0])}
    for k, (comp, amp, phase, _src, _h, cos_a, _d) in enumerate(spec):
        c, v = complex(coef[1 + k]), float(var[1 + k])
        phasors[comp], pvar[comp] = c, v
        scale = math.cos(alpha) if cos_a else 1.0
        params[amp] = abs(c) / scale
        ses[amp] = math.sqrt(v) / scale
        # forward: z = E cos(a + θ); backward: z = E sin(a + θ') (Eqs. 1-2's pairing)
        theta = float(np.angle(c)) if hand[comp] == "forward" else math.pi / 2 - float(np.angle(c))
        if equations == "1-2":
            # Eq. 1-2 angles: carrier a + β_C + α; planet 1 (φ_1 = 0) a − β_P − α
            theta = theta - alpha if comp == "carrier_1p" else -theta - alpha
        params[phase] = wrap(theta)
        ses[phase] = math.sqrt(v) / abs(c) if abs(c) > 0 else math.inf
    return PaperFit(
        equations=equations,
        parameters=params,
        standard_errors=ses,
        whirl=hand,
        phasors=phasors,
        phasor_var=pvar,
        r2=1.0 - rss / tss if tss > 0 else math.nan,
    )


@dataclass(frozen=True)
class Identity:
    """Whether the discovered expression is Eqs. 4–5 plus the neglected terms."""

    equal: bool
    tolerance_z: float
    worst: str | None  # the term (and whirl) furthest off
    worst_z: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "equal": self.equal,
            "tolerance_z": self.tolerance_z,
            "worst_term": self.worst,
            "worst_z": self.worst_z,
        }


def identity(
    model: Fit, kin: Kinematics, paper: PaperFit, model_var: np.ndarray, z_tol: float = IDENTITY_Z
) -> Identity:
    """The sympy identity discovered = Eqs. 4–5 (constrained constants) + neglected terms.

    Both sides are built as sympy expressions of the kinematic angles: the
    discovered model from its coefficients; the right side from ``paper``'s
    phasors for the paper's terms (in their fitted handedness) and the
    discovered coefficients for everything else. Their difference is expanded
    into e^{±iφ} and every coefficient is compared with ``z_tol`` standard
    errors (the discovered coefficient's HAC variance plus the constrained
    one's, per axis, ``model_var`` in the model's coefficient layout).
    """
    paper_terms = {s[0] for s in EQUATIONS[paper.equations]}
    z_d: sp.Expr = sp.Float(model.offset.real)
    y_d: sp.Expr = sp.Float(model.offset.imag)
    z_p: sp.Expr = sp.Float(paper.phasors["offset"].real)
    y_p: sp.Expr = sp.Float(paper.phasors["offset"].imag)
    symbols: dict[str, sp.Expr] = {}
    sigma: dict[str, float] = {"offset": math.sqrt(model_var[0] + paper.phasor_var["offset"])}

    def circle(c: complex, a: sp.Expr, forward: bool) -> tuple[sp.Expr, sp.Expr]:
        # w = c e^{±ia}: z = Re, y = Im
        amp, ph = sp.Float(abs(c)), sp.Float(float(np.angle(c)))
        if forward:
            return amp * sp.cos(a + ph), amp * sp.sin(a + ph)
        return amp * sp.cos(a - ph), -amp * sp.sin(a - ph)

    present: set[str] = set()  # paper terms the model carries (in their fitted whirl)
    labels = _labels(model.terms)
    for k, term in enumerate(model.terms):
        if term.covariate is not None:
            continue  # a line's slope with a load: a neglected term, the same on both sides
        a = term.sympy_angle(kin)
        symbols[labels[k]] = a
        fwd, bwd = model.phasor(k)
        for direction, c, j in (("forward", fwd, 1 + 2 * k), ("backward", bwd, 2 + 2 * k)):
            dz, dy = circle(c, a, direction == "forward")
            z_d, y_d = z_d + dz, y_d + dy
            key = f"{labels[k]}:{direction}"
            # the physical whirl this column carries (housing-fixed probes: not the column's)
            w = term.whirl(0 if direction == "forward" else 1)
            phys = None if w is None else ("forward" if w.direction > 0 else "backward")
            label = "" if w is None else w.label
            own = label in paper_terms and paper.whirl[label] == phys
            if own:
                present.add(label)
            rc = paper.phasors[label] if own else c
            pz, py = circle(rc, a, direction == "forward")
            z_p, y_p = z_p + pz, y_p + py
            extra = paper.phasor_var[label] if own else 0.0
            sigma[key] = math.sqrt(float(model_var[j]) + extra)
    for comp in paper_terms - present:  # a paper term the model lacks: its Eqs. 4-5 part
        spec = next(s for s in EQUATIONS[paper.equations] if s[0] == comp)
        hand = 1 if paper.whirl[comp] == "forward" else -1
        a = make_term(kin, spec[3], spec[4], hand).sympy_angle(kin)
        comp_key = next((k for k, v in symbols.items() if sp.expand(v - a) == 0), comp)
        symbols[comp_key] = a
        pz, py = circle(paper.phasors[comp], a, paper.whirl[comp] == "forward")
        z_p, y_p = z_p + pz, y_p + py
        key = f"{comp_key}:{paper.whirl[comp]}"
        sigma[key] = math.sqrt(sigma.get(key, 0.0) ** 2 + paper.phasor_var[comp])
    diff = _phasor_difference(z_d - z_p, y_d - y_p, symbols)
    worst, worst_z = None, 0.0
    for key, d in diff.items():
        s = sigma.get(key, 0.0)
        z = abs(d) / s if s > 0 else (math.inf if abs(d) > 1e-15 else 0.0)
        if z > worst_z:
            worst, worst_z = key, z
    return Identity(worst_z <= z_tol, z_tol, worst, worst_z)


def _labels(terms: tuple[Term, ...]) -> list[str]:
    """One name per term: its component, with its order when two terms share one
    (housing-fixed probes: a line's two whirls are two terms)."""
    names = [t.component for t in terms]
    return [
        n if names.count(n) == 1 else f"{n} (order {t.order:.4g})"
        for n, t in zip(names, terms, strict=True)
    ]


def _phasor_difference(
    dz: sp.Expr, dy: sp.Expr, symbols: dict[str, sp.Expr]
) -> dict[str, complex]:
    """Coefficients of w = dz + i·dy on e^{±i·angle} of each term (and the offset).

    Each side is a sum of A·cos(angle + c) and A·sin(angle + c); sympy expands
    them into exponentials and the coefficient of each is read off exactly.
    """
    out: dict[str, complex] = {}
    w = sp.expand(sp.expand(dz + sp.I * dy).rewrite(sp.exp))
    names = {sp.srepr(sp.expand(a)): n for n, a in symbols.items()}
    for term in sp.Add.make_args(w):
        exps = [
            f for f in sp.Mul.make_args(term) if isinstance(f, sp.exp) and f.args[0].free_symbols
        ]
        if not exps:
            out["offset"] = out.get("offset", 0j) + complex(sp.N(term))
            continue
        arg = sp.expand(sum((e.args[0] for e in exps), sp.Integer(0)) / sp.I)
        coef = term / sp.Mul(*exps)
        key = None
        for sign, direction in ((1, "forward"), (-1, "backward")):
            name = names.get(sp.srepr(sp.expand(sign * arg)))
            if name is not None:
                key = f"{name}:{direction}"
        if key is None:
            raise ValueError(f"not a sum of whirl terms: {term}")
        out[key] = out.get(key, 0j) + complex(sp.N(coef))
    return out


def wald_extras(
    data: Data,
    model: Fit,
    paper: PaperFit,
    hac: tuple[np.ndarray, np.ndarray] | None = None,
) -> dict[str, float]:
    """Do the terms the paper neglects matter? A Wald test on the discovered model.

    H₀: every coefficient of the discovered model that Eqs. 4–5 do not hold is
    zero. The statistic uses the model's HAC covariance (real and imaginary
    parts jointly), so coloured residuals do not inflate it.
    """
    paper_terms = {s[0] for s in EQUATIONS[paper.equations]}
    idx = []
    for k, term in enumerate(model.terms):
        for direction, j in (("forward", 1 + 2 * k), ("backward", 2 + 2 * k)):
            if not (term.component in paper_terms and paper.whirl[term.component] == direction):
                idx.append(j)
    if not idx:
        return {"statistic": 0.0, "dof": 0, "p_value": 1.0}
    cov, pseudo = hac_covariance(data, model, BLOCKS) if hac is None else hac
    c = model.coef[idx]
    cv, ps = cov[np.ix_(idx, idx)], pseudo[np.ix_(idx, idx)]
    exx, eyy = np.real(cv + ps) / 2, np.real(cv - ps) / 2
    eyx, exy = np.imag(cv + ps) / 2, np.imag(ps - cv) / 2
    big = np.block([[exx, exy], [eyx, eyy]])
    v = np.concatenate([c.real, c.imag])
    stat = float(v @ np.linalg.pinv(big) @ v)
    dof = v.size
    return {"statistic": stat, "dof": dof, "p_value": float(st.chi2.sf(stat, dof))}


def hac_var(
    data: Data, model: Fit, hac: tuple[np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """Per-axis HAC variance of every coefficient of ``model`` (from ``hac`` if given)."""
    cov, _ = hac_covariance(data, model, BLOCKS) if hac is None else hac
    return np.real(np.diag(cov)) / 2
