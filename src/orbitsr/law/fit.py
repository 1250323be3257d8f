"""Weighted least squares of one law form: outer constants exactly, the inner one globally.

A form is ``c₀ + Σ c_j·h_j(x; θ)`` with at most one inner constant θ
(:mod:`orbitsr.law.forms`). For a given θ the outer constants are a linear
weighted least-squares problem, so θ is found by variable projection: the
weighted residual of the best outer constants is scanned on a grid of θ
(both signs, twelve decades, every grid value in one vectorised evaluation) and
refined twice around the best, which is global in θ where Levenberg-Marquardt
from a few starts is not. The winner is polished by Levenberg-Marquardt on
all constants together, which also gives their covariance.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import sympy as sp
from scipy.optimize import least_squares

from orbitsr.law.forms import Form, evaluate, to_sympy

__all__ = ["FittedForm", "fit_form", "predict_form", "scaled_covariance"]

# θ in the variables' own units (kN, kN·m, rpm): twelve decades of each sign
_GRID = np.concatenate([-np.logspace(6, -6, 97), np.logspace(-6, 6, 97)])
_REFINE = 2
_COND_LIMIT = 1e10


@dataclass
class FittedForm:
    """A form with its constants fitted.

    Attributes
    ----------
    form : Form
    outer : ndarray
        Intercept (when the form has one) then each term's scale, in the
        response's units.
    theta : float or None
        The inner constant (in the variables' own units), None when there is none.
    chi2 : float
        Σ w (y − ŷ)².
    """

    form: Form
    outer: np.ndarray
    theta: float | None
    chi2: float

    @property
    def packed(self) -> np.ndarray:
        """The constants as one vector: outer constants, then θ if any."""
        return np.concatenate([self.outer, [] if self.theta is None else [self.theta]])

    def sympy(self, symbols: list[sp.Symbol], unit: float = 1.0) -> sp.Expr:
        """The law with its constants, the outer ones multiplied by ``unit``."""
        expr: sp.Expr = sp.Integer(0)
        k = 0
        if self.form.intercept:
            expr += sp.Float(self.outer[0] * unit, 15)
            k = 1
        theta = sp.Float(self.theta, 15) if self.theta is not None else None
        for j, h in enumerate(self.form.terms):
            term = to_sympy(h, symbols, lambda: theta)
            expr += sp.Float(self.outer[k + j] * unit, 15) * term
        return expr


def _design(form: Form, x: np.ndarray, theta: np.ndarray | float) -> np.ndarray:
    """(G, R, p) design: the intercept column then each term, at every θ given."""
    g = np.shape(theta)[0] if np.ndim(theta) else 1
    cols = []
    if form.intercept:
        cols.append(np.ones((g, x.shape[0])))
    for h in form.terms:
        cols.append(np.broadcast_to(evaluate(h, x, theta), (g, x.shape[0])))
    return np.stack(cols, axis=-1)


def _solve(a: np.ndarray, y: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Batched weighted least squares: (G, p) coefficients and (G,) χ² (inf where
    a column is not finite or the columns are nearly dependent)."""
    sw = np.sqrt(w)
    aw = a * sw[None, :, None]
    yw = y * sw
    g, _, p = a.shape
    coef = np.zeros((g, p))
    chi2 = np.full(g, np.inf)
    norms = np.linalg.norm(np.where(np.isfinite(aw), aw, 0.0), axis=1)  # (G, p)
    keep = np.flatnonzero(np.isfinite(aw).all(axis=(1, 2)) & (norms > 0).all(axis=1))
    if keep.size == 0:
        return coef, chi2
    an = aw[keep] / norms[keep][:, None, :]  # unit columns: the condition number is honest
    gram = np.einsum("grp,grq->gpq", an, an)
    good = np.linalg.cond(gram) < _COND_LIMIT
    keep, an, gram = keep[good], an[good], gram[good]
    if keep.size == 0:
        return coef, chi2
    rhs = np.einsum("grp,r->gp", an, yw)
    beta = np.linalg.solve(gram, rhs[..., None])[..., 0]
    resid = yw[None, :] - np.einsum("grp,gp->gr", an, beta)
    coef[keep] = beta / norms[keep]
    chi2[keep] = np.sum(resid**2, axis=1)
    return coef, chi2


def _best_theta(form: Form, x: np.ndarray, y: np.ndarray, w: np.ndarray) -> float | None:
    grid = _GRID
    with np.errstate(all="ignore"):
        _, chi2 = _solve(_design(form, x, grid[:, None]), y, w)
        for _ in range(_REFINE):
            if not np.isfinite(chi2).any():
                return None
            i = int(np.argmin(chi2))
            lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
            grid = np.linspace(lo, hi, 25)
            _, chi2 = _solve(_design(form, x, grid[:, None]), y, w)
    if not np.isfinite(chi2).any():
        return None
    return float(grid[int(np.argmin(chi2))])


def fit_form(form: Form, x: np.ndarray, y: np.ndarray, w: np.ndarray) -> FittedForm | None:
    """The best constants of ``form`` for ``y`` at ``x`` with weights ``w``; None if
    the form cannot fit (undefined at the data, or its terms dependent there)."""
    theta: float | None = None
    if form.n_inner:
        theta = _best_theta(form, x, y, w)
        if theta is None:
            return None
    with np.errstate(all="ignore"):
        coef, chi2 = _solve(_design(form, x, 0.0 if theta is None else theta), y, w)
    if not np.isfinite(chi2[0]):
        return None
    return FittedForm(form, coef[0], theta, float(chi2[0]))


def predict_form(form: Form, params: np.ndarray, x: np.ndarray) -> np.ndarray:
    """ŷ at ``x`` for packed constants (outer constants, then θ if any)."""
    theta = float(params[-1]) if form.n_inner else 0.0
    outer = params[:-1] if form.n_inner else params
    with np.errstate(all="ignore"):
        a = _design(form, x, theta)[0]
    return np.asarray(a @ outer, float)


def polish(
    fitted: FittedForm, x: np.ndarray, y: np.ndarray, w: np.ndarray
) -> tuple[FittedForm, np.ndarray]:
    """Levenberg-Marquardt on all constants from the projected optimum; returns the
    polished fit and the covariance of the packed constants (unscaled: multiply
    by the variance factor)."""
    p0 = fitted.packed
    sw = np.sqrt(w)

    def resid(p: np.ndarray) -> np.ndarray:
        r = sw * (y - predict_form(fitted.form, p, x))
        return np.where(np.isfinite(r), r, 1e150)

    best = p0
    if fitted.theta is not None and x.shape[0] > p0.size:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            sol = least_squares(resid, p0, method="lm", x_scale="jac", max_nfev=200 * p0.size)
        if np.isfinite(sol.x).all() and np.sum(resid(sol.x) ** 2) <= np.sum(resid(p0) ** 2):
            best = sol.x
    with np.errstate(all="ignore"):  # a step into where the form is undefined reads 1e150
        cov = scaled_covariance(jacobian(resid, best))
    theta = float(best[-1]) if fitted.theta is not None else None
    outer = best[:-1] if fitted.theta is not None else best
    chi2 = float(np.sum(resid(best) ** 2))
    return FittedForm(fitted.form, np.array(outer), theta, chi2), cov


def scaled_covariance(jac: np.ndarray) -> np.ndarray:
    """(JᵀJ)⁻¹ computed on unit-norm columns, NaN where it is not defined.

    The constants of one law differ by many decades (an intercept of 8 µm, a
    scale of 5e-4 µm/kN², a pole at 617.7 kN): inverting JᵀJ as it is loses
    the small directions to round-off (an SE of 1e-14 where 4.1 is right).
    With D the column norms, (JᵀJ)⁻¹ = D⁻¹ ((JD⁻¹)ᵀ(JD⁻¹))⁻¹ D⁻¹ exactly, and
    the scaled matrix is as well conditioned as the problem allows.
    """
    p = jac.shape[1]
    cov = np.full((p, p), np.nan)
    if not np.isfinite(jac).all():
        return cov
    norms = np.linalg.norm(jac, axis=0)
    if (norms == 0).any():
        return cov  # a constant the data do not see: its SE is not defined
    js = jac / norms
    with contextlib.suppress(np.linalg.LinAlgError):  # cov stays NaN: SE n/a
        inner = np.linalg.pinv(js.T @ js, rcond=1e-12, hermitian=True)
        cov = inner / np.outer(norms, norms)
    return cov


def jacobian(resid: Callable[[np.ndarray], np.ndarray], p: np.ndarray) -> np.ndarray:
    """Central-difference Jacobian of ``resid`` at ``p`` (steps relative to each constant).

    A step that leaves the form's domain (a square root of a negative, read as
    the 1e150 residual) would give a column of 1e150/h and an SE of 1e-14: the
    derivative is then taken one-sided, on the side where the law is defined.
    """
    f0 = resid(p)
    cols = []
    for j in range(p.size):
        h = 1e-6 * max(abs(p[j]), 1e-3)
        up, down = p.copy(), p.copy()
        up[j] += h
        down[j] -= h
        fu, fd = resid(up), resid(down)
        bad_u, bad_d = _undefined(fu), _undefined(fd)
        if not bad_u and not bad_d:
            cols.append((fu - fd) / (2 * h))
        elif not bad_u:
            cols.append((fu - f0) / h)
        elif not bad_d:
            cols.append((f0 - fd) / h)
        else:
            cols.append(np.full_like(f0, np.nan))
    return np.stack(cols, axis=1)


def _undefined(r: np.ndarray) -> bool:
    return bool((~np.isfinite(r)).any() or (np.abs(r) >= 1e149).any())
