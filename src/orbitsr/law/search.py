"""From a table of amplitudes to a Pareto front of laws, an honest selection and
its leave-one-run-out error.

Both representations are searched:

- **amplitude**: every form of :mod:`orbitsr.law.forms` up to the complexity
  limit, fitted to the amplitudes by weighted least squares (weights 1/SE²);
- **phasor**: the complex phasor as a complex-linear combination of the
  monomials of the variables up to degree two. A fixed runout plus a
  load-proportional bending add as phasors, so that law is linear where its
  amplitude, ``|A + B·F| = sqrt(|A|² + 2Re(A·B̄)F + |B|²F²)``, is not.

Every front member is scored as PySR scores (−Δln loss / Δcomplexity) and by
a quasi-BIC, χ²/s² + k·ln n, where s² ≥ 1 is the reduced χ² of the most
flexible law that leaves degrees of freedom: the run-to-run scatter the SEs
of one run do not hold (a law is never exact on a rig). The law with the
shortest description over both fronts is selected.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
import sympy as sp

from orbitsr.law.fit import FittedForm, fit_form, polish, predict_form, scaled_covariance
from orbitsr.law.forms import Form, enumerate_forms, n_symbols

__all__ = ["Candidate", "Front", "n_symbols", "search_amplitude", "search_phasor", "select"]

UNIT = 1e-6  # amplitudes are fitted in µm, reported in m


@dataclass
class Candidate:
    """One member of a front.

    ``expression`` gives the amplitude in metres in the variable names;
    ``parameters`` are its fitted constants (as they appear in it) with SEs.
    """

    quantity: str  # "amplitude_m" or "phasor"
    complexity: int
    chi2: float  # weighted, on the amplitudes
    n_parameters: int
    expression: sp.Expr
    parameters: list[dict[str, Any]]
    predict: Callable[[np.ndarray], np.ndarray]  # (R, V) variables -> amplitudes, m
    loo_rmse_m: float = math.nan
    score: float = 0.0
    bic: float = math.nan
    phasor_expression: tuple[sp.Expr, sp.Expr] | None = None  # (re, im) in m
    # what a leave-one-run-out refit starts from: the fitted form (amplitude laws)
    # or the monomials' exponents (phasor laws)
    fitted: FittedForm | None = None
    exponents: tuple[tuple[int, ...], ...] | None = None

    @property
    def loss(self) -> float:
        return self.chi2


@dataclass
class Front:
    """The Pareto front of one representation, simplest first."""

    quantity: str
    members: list[Candidate] = field(default_factory=list)


@lru_cache(maxsize=8)
def _forms(n_variables: int, max_complexity: int, max_parameters: int) -> tuple[Form, ...]:
    return tuple(enumerate_forms(n_variables, max_complexity, max_parameters))


def _symbols(names: list[str]) -> list[sp.Symbol]:
    return [sp.Symbol(n, real=True) for n in names]


def _pareto(cands: list[Candidate]) -> list[Candidate]:
    """Keep, in order of complexity, each candidate that lowers the loss."""
    out: list[Candidate] = []
    for c in sorted(cands, key=lambda c: (c.complexity, c.chi2)):
        if not out or c.chi2 < out[-1].chi2 * (1 - 1e-9):
            out.append(c)
    for prev, cur in itertools.pairwise(out):
        lp, lc = max(prev.chi2, 1e-300), max(cur.chi2, 1e-300)
        cur.score = -(math.log(lc) - math.log(lp)) / (cur.complexity - prev.complexity)
    return out


def _parameters(
    values: np.ndarray, cov: np.ndarray, scale: np.ndarray | float, names: list[str]
) -> list:
    """Each constant with its SE, both multiplied by ``scale`` (the constant's unit):
    an SE is always in the unit of its value."""
    values = np.asarray(values, float) * scale
    se = np.sqrt(np.clip(np.diag(cov), 0, None)) * scale
    return [
        {"name": n, "value": float(v), "se": float(s)}
        for n, v, s in zip(names, values, se, strict=True)
    ]


def _candidate_from(
    fitted: FittedForm, x: np.ndarray, y: np.ndarray, w: np.ndarray, names: list[str]
) -> Candidate:
    pol, cov = polish(fitted, x, y, w)
    unit = np.concatenate([np.full(pol.outer.size, UNIT), [] if pol.theta is None else [1.0]])
    labels = (["c0"] if pol.form.intercept else []) + [
        f"c{i + int(pol.form.intercept)}" for i in range(len(pol.form.terms))
    ]
    labels += [] if pol.theta is None else ["theta"]
    form = pol.form
    packed = pol.packed.copy()

    def predict(xx: np.ndarray, form: Form = form, packed: np.ndarray = packed) -> np.ndarray:
        return predict_form(form, packed, xx) * UNIT

    cand = Candidate(
        quantity="amplitude_m",
        complexity=form.complexity,
        chi2=pol.chi2,
        n_parameters=form.n_parameters,
        expression=pol.sympy(_symbols(names), unit=UNIT),
        parameters=_parameters(pol.packed, cov, unit, labels),
        predict=predict,
        fitted=pol,
    )
    return cand


def search_amplitude(
    x: np.ndarray,
    amp_m: np.ndarray,
    se_m: np.ndarray,
    names: list[str],
    max_complexity: int = 9,
    progress: Callable[[int, int], None] | None = None,
) -> Front:
    """The amplitude front over every enumerated form."""
    n = amp_m.size
    y, w = amp_m / UNIT, 1.0 / (se_m / UNIT) ** 2
    # constants: at most four, and one fewer than the runs (at the minimum of three runs a
    # line a + b·x is the law to find, leaving one degree of freedom; its LOO is n/a)
    forms = _forms(x.shape[1], max_complexity, max(min(2, n - 1), min(4, n - 2)))
    best: dict[int, list[FittedForm]] = {}
    for i, form in enumerate(forms):
        fitted = fit_form(form, x, y, w)
        if fitted is not None:
            best.setdefault(form.complexity, []).append(fitted)
        if progress is not None and i % 200 == 0:
            progress(i, len(forms))
    cands = []
    for fits in best.values():
        # polish the three best of each complexity: the grid optimum is close, not exact
        for f in sorted(fits, key=lambda f: f.chi2)[:3]:
            cands.append(_candidate_from(f, x, y, w, names))
    members = _pareto(cands)
    for m in members:
        m.loo_rmse_m = _loo_amplitude(m, x, y, w)
    return Front("amplitude_m", members)


def _loo_amplitude(cand: Candidate, x: np.ndarray, y: np.ndarray, w: np.ndarray) -> float:
    fitted = cand.fitted
    if fitted is None:
        return math.nan
    errs = []
    for i in range(y.size):
        keep = np.arange(y.size) != i
        if keep.sum() < fitted.form.n_parameters:
            return math.nan  # the other runs do not determine the constants
        f = fit_form(fitted.form, x[keep], y[keep], w[keep])
        if f is None:
            errs.append(math.inf)
            continue
        f, _ = polish(f, x[keep], y[keep], w[keep])
        errs.append(float(predict_form(f.form, f.packed, x[i : i + 1])[0] - y[i]))
    e = np.array(errs)
    return float(np.sqrt(np.mean(e**2)) * UNIT) if np.isfinite(e).all() else math.inf


def _monomials(v: int) -> list[tuple[int, ...]]:
    """Exponent tuples of the monomials of ``v`` variables up to degree two."""
    out = [tuple([0] * v)]
    for i in range(v):
        out.append(tuple(int(j == i) for j in range(v)))
    for i in range(v):
        for j in range(i, v):
            e = [0] * v
            e[i] += 1
            e[j] += 1
            out.append(tuple(e))
    return out


def _basis(x: np.ndarray, exps: tuple[tuple[int, ...], ...]) -> np.ndarray:
    return np.column_stack([np.prod(x ** np.array(e), axis=1) for e in exps])


def search_phasor(
    x: np.ndarray,
    phasor_m: np.ndarray,
    var_m2: np.ndarray,
    se_m: np.ndarray,
    names: list[str],
    max_terms: int = 3,
) -> Front:
    """Complex-linear phasor laws over monomial subsets, judged on the amplitudes."""
    n = phasor_m.size
    p = phasor_m / UNIT
    wp = 1.0 / (var_m2 / UNIT**2)
    amp, wa = np.abs(p), 1.0 / (se_m / UNIT) ** 2
    sym = _symbols(names)
    monos = _monomials(x.shape[1])
    cands = []
    for k in range(1, max_terms + 1):
        if 2 * k >= 2 * n - 1:
            break
        for exps in itertools.combinations(monos, k):
            a = _basis(x, exps)
            sw = np.sqrt(wp)
            aw = a * sw[:, None]
            norms = np.linalg.norm(aw, axis=0)
            if not np.isfinite(aw).all() or (norms == 0).any():
                continue
            if np.linalg.cond(aw / norms) > 1e8:
                continue
            coef, *_ = np.linalg.lstsq(aw, p * sw, rcond=None)
            pred = a @ coef
            chi2 = float(np.sum(wa * (np.abs(pred) - amp) ** 2))
            # covariance of the complex coefficients (per axis), on scaled columns
            cov = scaled_covariance(np.asarray(aw.real, float))
            mono = [sp.Mul(*[s**e for s, e in zip(sym, ex, strict=True)]) for ex in exps]
            re = sum(
                (sp.Float(c.real * UNIT, 15) * m for c, m in zip(coef, mono, strict=True)),
                sp.Integer(0),
            )
            im = sum(
                (sp.Float(c.imag * UNIT, 15) * m for c, m in zip(coef, mono, strict=True)),
                sp.Integer(0),
            )
            expr = sp.sqrt(sp.expand(re**2 + im**2))
            params = []
            for j, (c, m) in enumerate(zip(coef, mono, strict=True)):
                se = math.sqrt(max(cov[j, j], 0.0)) * UNIT
                params.append({"name": f"re[{m}]", "value": c.real * UNIT, "se": se})
                params.append({"name": f"im[{m}]", "value": c.imag * UNIT, "se": se})
            # PySR-style size of sqrt((Σ re_j m_j)² + (Σ im_j m_j)²) counted on Σ c_j·m_j
            complexity = sum(1 + (1 + _size(m) if m != 1 else 0) for m in mono) + (k - 1)

            def predict(xx: np.ndarray, exps: tuple = exps, coef: np.ndarray = coef) -> np.ndarray:
                return np.abs(_basis(xx, exps) @ coef) * UNIT

            cand = Candidate(
                quantity="phasor",
                complexity=int(complexity),
                chi2=chi2,
                n_parameters=2 * k - 1,  # the amplitude does not see a common phase
                expression=expr,
                parameters=params,
                predict=predict,
                phasor_expression=(re, im),
                exponents=exps,
            )
            cands.append(cand)
    members = _pareto(cands)
    for m in members:
        m.loo_rmse_m = _loo_phasor(m, x, p, wp)
    return Front("phasor", members)


def _size(m: sp.Expr) -> int:
    """Nodes of a monomial: x is 1, x² is 2 (square), x·y is 3."""
    if m.is_Symbol:
        return 1
    if m.is_Pow:
        return 2
    return 3


def _loo_phasor(cand: Candidate, x: np.ndarray, p: np.ndarray, wp: np.ndarray) -> float:
    exps = cand.exponents
    if exps is None:
        return math.nan
    errs = []
    for i in range(p.size):
        keep = np.arange(p.size) != i
        a = _basis(x[keep], exps)
        sw = np.sqrt(wp[keep])
        coef, *_ = np.linalg.lstsq(a * sw[:, None], p[keep] * sw, rcond=None)
        errs.append(abs(_basis(x[i : i + 1], exps) @ coef)[0] - abs(p[i]))
    return float(np.sqrt(np.mean(np.square(errs))) * UNIT)


def select(fronts: list[Front], n: int, n_symbols: int) -> tuple[Candidate | None, float]:
    """The law of smallest description length over the fronts, and the variance factor s².

    In units of −2 ln L: χ²/s² for the data, k·ln n for the constants and
    2·complexity·ln(symbols) for the form itself, the code length of a tree of
    that many nodes drawn from that many symbols (as Exhaustive Symbolic
    Regression's MDL counts it). Without the last term, searching hundreds of
    forms finds one that beats a constant by chance.
    """
    members = [m for f in fronts for m in f.members]
    if not members:
        return None, 1.0
    dof_ok = [m for m in members if n - m.n_parameters >= 1]
    ref = min(dof_ok, key=lambda m: m.chi2 / (n - m.n_parameters)) if dof_ok else None
    s2 = max(1.0, ref.chi2 / (n - ref.n_parameters)) if ref is not None else 1.0
    for m in members:
        m.bic = m.chi2 / s2 + m.n_parameters * math.log(n) + 2 * m.complexity * math.log(n_symbols)
    return min(members, key=lambda m: (m.bic, m.complexity)), s2
