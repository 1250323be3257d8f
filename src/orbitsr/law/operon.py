"""Operon (pyoperon) as a law engine: its forms, judged exactly as the embedded ones.

Operon searches the amplitude table by genetic programming with the same
operators as the enumeration (+ − × ÷, square, sqrt, abs, exp). It fits
unweighted, so each Pareto member it returns is taken as a *form*: its
constants are refitted by weighted least squares (weights 1/SE², from
Operon's values), its complexity counted as nodes of the sympy tree, and its
leave-one-run-out error computed by refitting without each run. The front,
the scores and the selection are then those of the embedded engine, so the
two engines' output reads the same.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
import sympy as sp
from scipy.optimize import least_squares

from orbitsr.exceptions import LawError
from orbitsr.law.fit import jacobian, scaled_covariance
from orbitsr.law.search import UNIT, Candidate, Front, _pareto

__all__ = ["operon_amplitude"]


def _nodes(expr: sp.Expr) -> int:
    return sum(1 for _ in sp.preorder_traversal(expr))


def _parametrise(expr: sp.Expr) -> tuple[sp.Expr, list[sp.Symbol], np.ndarray]:
    """Every float of ``expr`` becomes a parameter p0, p1, …; their values."""
    floats = sorted(expr.atoms(sp.Float), key=str)
    params = [sp.Symbol(f"p{i}", real=True) for i in range(len(floats))]
    form = expr.xreplace(dict(zip(floats, params, strict=True)))
    return form, params, np.array([float(f) for f in floats])


def _refit(
    fn: Any, p0: np.ndarray, x: np.ndarray, y: np.ndarray, w: np.ndarray
) -> tuple[np.ndarray, float]:
    sw = np.sqrt(w)

    def resid(p: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):
            r = sw * (y - np.broadcast_to(fn(*x.T, *p), y.shape))
        return np.where(np.isfinite(r), r, 1e150)

    if p0.size == 0:
        return p0, float(np.sum(resid(p0) ** 2))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        method = "lm" if y.size >= p0.size else "trf"
        sol = least_squares(resid, p0, method=method, max_nfev=200 * p0.size)
    best = sol.x if np.sum(resid(sol.x) ** 2) <= np.sum(resid(p0) ** 2) else p0
    return best, float(np.sum(resid(best) ** 2))


def operon_amplitude(
    x: np.ndarray,
    amp_m: np.ndarray,
    se_m: np.ndarray,
    names: list[str],
    max_complexity: int = 9,
    random_state: int = 0,
    generations: int = 100,
    population_size: int = 500,
) -> Front:
    """The amplitude front from Operon's Pareto set, refitted and judged as the embedded one."""
    from orbitsr.search.operon_engine import OperonSearch

    avail = OperonSearch.availability()
    if not avail.usable:
        raise LawError(f"law engine 'operon' cannot run here: {avail.reason}. {avail.fix}")
    from pyoperon.sklearn import SymbolicRegressor

    y, w = amp_m / UNIT, 1.0 / (se_m / UNIT) ** 2
    symbols = [sp.Symbol(n, real=True) for n in names]
    reg = SymbolicRegressor(
        allowed_symbols="add,sub,mul,div,square,sqrt,abs,exp,constant,variable",
        objectives=["r2", "length"],
        generations=generations,
        population_size=population_size,
        pool_size=population_size,
        max_evaluations=100 * population_size * (generations + 1),
        max_length=2 * max_complexity,  # Operon counts leaves with their weights
        optimizer_iterations=10,
        uncertainty=[float(np.median(1.0 / np.sqrt(w)))],
        model_selection_criterion="mean_squared_error",
        n_threads=1,
        random_state=random_state,
    )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # pyoperon's own advice ("no variables", …)
            reg.fit(np.array(x, float, copy=True), np.array(y, float, copy=True))
    except Exception as exc:  # a failure inside the C++ engine
        raise LawError(f"law engine 'operon' failed: {exc}") from exc
    local = {n: s for n, s in zip(names, symbols, strict=True)}
    cands = []
    seen: set[str] = set()
    for sol in reg.pareto_front_:
        text = reg.get_model_string(sol["tree"], 12, names)
        try:
            expr = sp.sympify(text, locals=local)
        except (sp.SympifyError, SyntaxError, TypeError):
            continue
        form, params, p0 = _parametrise(expr)
        key = str(sp.srepr(form))
        if key in seen or p0.size >= y.size:
            continue
        seen.add(key)
        fn = sp.lambdify([*symbols, *params], form, "numpy")
        p, chi2 = _refit(fn, p0, x, y, w)
        if not math.isfinite(chi2) or chi2 >= 1e299:
            continue
        # fitted in µm: the law in metres is the µm law times UNIT
        law_m = sp.expand(form.xreplace(dict(zip(params, p, strict=True))) * UNIT)

        def predict(xx: np.ndarray, fn: Any = fn, p: np.ndarray = p) -> np.ndarray:
            with np.errstate(all="ignore"):
                return np.broadcast_to(fn(*xx.T, *p), (xx.shape[0],)) * UNIT

        cand = Candidate(
            quantity="amplitude_m",
            complexity=_nodes(form),
            chi2=chi2,
            n_parameters=int(p.size),
            expression=law_m,
            parameters=[
                {"name": str(s), "value": float(v), "se": float(e), "of": f"{form} (µm)"}
                for s, v, e in zip(params, p, _se(fn, p, x, w), strict=True)
            ],
            predict=predict,
        )
        cand.loo_rmse_m = _loo(fn, p, x, y, w)
        cands.append(cand)
    return Front("amplitude_m", _pareto(cands))


def _se(fn: Any, p: np.ndarray, x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Standard errors of the constants from the weighted Jacobian (unscaled by s²)."""
    if p.size == 0:
        return p
    sw = np.sqrt(w)

    def weighted(q: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):
            return sw * np.broadcast_to(fn(*x.T, *q), (x.shape[0],))

    return np.sqrt(np.clip(np.diag(scaled_covariance(jacobian(weighted, p))), 0, None))


def _loo(fn: Any, p: np.ndarray, x: np.ndarray, y: np.ndarray, w: np.ndarray) -> float:
    errs = []
    for i in range(y.size):
        keep = np.arange(y.size) != i
        if keep.sum() <= p.size:
            return math.nan
        q, _ = _refit(fn, p, x[keep], y[keep], w[keep])
        with np.errstate(all="ignore"):
            errs.append(float(np.broadcast_to(fn(*x[i : i + 1].T, *q), (1,))[0] - y[i]))
    e = np.array(errs)
    return float(np.sqrt(np.mean(e**2)) * UNIT) if np.isfinite(e).all() else math.inf
