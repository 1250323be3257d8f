"""From a table of amplitudes to a Pareto front of laws, an honest selection and
its leave-one-run-out error.

Both representations are searched:

- **amplitude**: every form of :mod:`orbitsr.law.forms` up to the complexity
  limit, fitted to the amplitudes by weighted least squares (weights 1/SE²);
- **phasor**: the complex phasor as a complex-linear combination of the
  monomials of the variables up to degree two. A fixed runout plus a
  load-proportional bending add as phasors, so that law is linear where its
  amplitude, ``|A + B·F| = sqrt(|A|² + 2Re(A·B̄)F + |B|²F²)``, is not.

Every enumerated law (not only the front) is scored by its description
length, χ²/s² + k·ln n + 2·complexity·ln(symbols), and the selection
(:mod:`orbitsr.law.select`) takes the shortest that has no pole within twice
the runs' span; s² is the reduced χ² of the selected law itself. Each front
member also carries PySR's score (−Δln loss / Δcomplexity) and its
leave-one-run-out error.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache, partial
from typing import Any

import numpy as np
import sympy as sp

from orbitsr.law.fit import (
    FittedForm,
    fit_left_out,
    fit_many,
    polish,
    predict_form,
    scaled_covariance,
)
from orbitsr.law.forms import Form, cached_forms, n_symbols
from orbitsr.law.names import packed_letters

__all__ = [
    "Candidate",
    "Front",
    "Scored",
    "leave_one_out",
    "max_parameters",
    "n_symbols",
    "search_amplitude",
    "search_phasor",
    "select",
]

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
    # set by the selection: why the law may not be selected (a pole or a domain edge
    # within twice the runs' span), and what it does there that an amplitude cannot
    singular: str | None = None
    warning: str | None = None

    @property
    def loss(self) -> float:
        return self.chi2

    @property
    def mdl(self) -> float:
        """The description length it was selected by (:attr:`bic`, the older name)."""
        return self.bic


@dataclass
class Scored:
    """One enumerated law, fitted by variable projection and scored, whether or not
    it is on a front; :meth:`candidate` polishes it (once) into a :class:`Candidate`."""

    quantity: str
    complexity: int
    n_parameters: int
    chi2: float
    build: Callable[[], Candidate | None] = field(repr=False)
    _built: list[Candidate | None] = field(default_factory=list, repr=False)

    def candidate(self) -> Candidate | None:
        if not self._built:
            cand = self.build()
            if cand is not None:
                self.chi2 = min(self.chi2, cand.chi2)  # polishing only lowers χ²
            self._built.append(cand)
        return self._built[0]

    @classmethod
    def of(cls, cand: Candidate) -> Scored:
        """An already built candidate (a front member, an Operon law)."""
        return cls(cand.quantity, cand.complexity, cand.n_parameters, cand.chi2, lambda: cand)


@dataclass
class Front:
    """The Pareto front of one representation, simplest first, and every law of
    the representation that was scored (``scored``; the front's members among them)."""

    quantity: str
    members: list[Candidate] = field(default_factory=list)
    scored: list[Scored] = field(default_factory=list)

    def all_scored(self) -> list[Scored]:
        return self.scored or [Scored.of(m) for m in self.members]


@lru_cache(maxsize=8)
def _forms(n_variables: int, max_complexity: int, max_parameters: int) -> tuple[Form, ...]:
    return tuple(cached_forms(n_variables, max_complexity, max_parameters))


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

    params = _parameters(pol.packed, cov, unit, labels)
    for p, letter, u in zip(params, packed_letters(form), unit, strict=True):
        # the letter of the form as printed (a + b·F²); outer constants in m (the law's
        # unit, per the unit of their term), the inner one in the variables' units
        p["letter"], p["unit"] = letter, ("m" if u == UNIT else "")
    cand = Candidate(
        quantity="amplitude_m",
        complexity=form.complexity,
        chi2=pol.chi2,
        n_parameters=form.n_parameters,
        expression=pol.sympy(_symbols(names), unit=UNIT),
        parameters=params,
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
    n_workers: int | None = None,
) -> Front:
    """Every enumerated form fitted and scored; the front of the lowest χ² per
    complexity, polished, with leave-one-run-out errors (``n_workers``
    processes share the fits: :func:`orbitsr.law.fit.workers`)."""
    n = amp_m.size
    y, w = amp_m / UNIT, 1.0 / (se_m / UNIT) ** 2
    forms = _forms(x.shape[1], max_complexity, max_parameters(n))
    fits = fit_many(forms, x, y, w, n_workers)
    if progress is not None:
        progress(len(forms), len(forms))
    scored = [
        Scored(
            "amplitude_m",
            f.form.complexity,
            f.form.n_parameters,
            f.chi2,
            partial(_candidate_from, f, x, y, w, names),
        )
        for f in fits
        if f is not None
    ]
    best: dict[int, list[Scored]] = {}
    for sc in scored:
        best.setdefault(sc.complexity, []).append(sc)
    cands = []
    for group in best.values():
        # polish the three best of each complexity: the grid optimum is close, not exact
        for sc in sorted(group, key=lambda s: s.chi2)[:3]:
            cand = sc.candidate()
            if cand is not None:
                cands.append(cand)
    members = _pareto(cands)
    for m in members:
        m.loo_rmse_m = _loo_amplitude(m, x, y, w)
    return Front("amplitude_m", members, scored)


def leave_one_out(
    cand: Candidate, x: np.ndarray, phasor_m: np.ndarray, var_m2: np.ndarray, se_m: np.ndarray
) -> float:
    """A candidate's leave-one-run-out error (m), whichever front it came from: the
    selected law need not be a front member, every scored law may be selected."""
    if cand.fitted is not None:
        return _loo_amplitude(cand, x, np.abs(phasor_m) / UNIT, 1.0 / (se_m / UNIT) ** 2)
    if cand.exponents is not None:
        return _loo_phasor(cand, x, phasor_m / UNIT, 1.0 / (var_m2 / UNIT**2))
    return cand.loo_rmse_m


def max_parameters(n_runs: int) -> int:
    """Constants an amplitude law may have: at most four, and two fewer than the runs
    (at three or four runs, two: a line a + b·x leaves a degree of freedom)."""
    return max(min(2, n_runs - 1), min(4, n_runs - 2))


def _loo_amplitude(cand: Candidate, x: np.ndarray, y: np.ndarray, w: np.ndarray) -> float:
    fitted = cand.fitted
    if fitted is None:
        return math.nan
    if y.size - 1 < fitted.form.n_parameters:
        return math.nan  # the other runs do not determine the constants
    errs = []
    for i, f in enumerate(fit_left_out(fitted.form, x, y, w)):
        if f is None:
            errs.append(math.inf)
            continue
        # the projected optimum, unpolished: it is within the grid's resolution of the
        # polished one, far inside the prediction error being measured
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
    scored = []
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
            chi2 = float(np.sum(wa * (np.abs(a @ coef) - amp) ** 2))
            mono = [sp.Mul(*[s**e for s, e in zip(sym, ex, strict=True)]) for ex in exps]
            # PySR-style size of sqrt((Σ re_j m_j)² + (Σ im_j m_j)²) counted on Σ c_j·m_j
            complexity = sum(1 + (1 + _size(m) if m != 1 else 0) for m in mono) + (k - 1)
            build = partial(_phasor_candidate, exps, mono, coef, aw, chi2, int(complexity))
            scored.append(Scored("phasor", int(complexity), 2 * k - 1, chi2, build))
    best: dict[int, Scored] = {}
    for sc in scored:
        if sc.complexity not in best or sc.chi2 < best[sc.complexity].chi2:
            best[sc.complexity] = sc
    members = _pareto([c for sc in best.values() if (c := sc.candidate()) is not None])
    for m in members:
        m.loo_rmse_m = _loo_phasor(m, x, p, wp)
    return Front("phasor", members, scored)


def _phasor_candidate(
    exps: tuple[tuple[int, ...], ...],
    mono: list[sp.Expr],
    coef: np.ndarray,
    aw: np.ndarray,
    chi2: float,
    complexity: int,
) -> Candidate:
    # covariance of the complex coefficients (per axis), on scaled columns
    cov = scaled_covariance(np.asarray(aw.real, float))
    re = sum(
        (sp.Float(c.real * UNIT, 15) * m for c, m in zip(coef, mono, strict=True)),
        sp.Integer(0),
    )
    im = sum(
        (sp.Float(c.imag * UNIT, 15) * m for c, m in zip(coef, mono, strict=True)),
        sp.Integer(0),
    )
    params = []
    for j, (c, m) in enumerate(zip(coef, mono, strict=True)):
        se = math.sqrt(max(cov[j, j], 0.0)) * UNIT
        params.append({"name": f"re[{m}]", "value": c.real * UNIT, "se": se, "unit": "m"})
        params.append({"name": f"im[{m}]", "value": c.imag * UNIT, "se": se, "unit": "m"})

    def predict(xx: np.ndarray, exps: tuple = exps, coef: np.ndarray = coef) -> np.ndarray:
        return np.abs(_basis(xx, exps) @ coef) * UNIT

    return Candidate(
        quantity="phasor",
        complexity=complexity,
        chi2=chi2,
        n_parameters=2 * len(exps) - 1,  # the amplitude does not see a common phase
        expression=sp.sqrt(sp.expand(re**2 + im**2)),
        parameters=params,
        predict=predict,
        phasor_expression=(re, im),
        exponents=exps,
    )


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
    """The front members' law of smallest description length, and s² (that law's
    reduced χ²): :func:`orbitsr.law.select.select`, kept here for older callers.
    :func:`orbitsr.law.select.choose` scores every law and checks the span."""
    from orbitsr.law.select import select as _select

    return _select(fronts, n, n_symbols)
