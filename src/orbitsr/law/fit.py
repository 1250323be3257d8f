"""Weighted least squares of one law form: outer constants exactly, the inner one globally.

A form is ``c₀ + Σ c_j·h_j(x; θ)`` with at most one inner constant θ
(:mod:`orbitsr.law.forms`). For a given θ the outer constants are a linear
weighted least-squares problem, so θ is found by variable projection: the
weighted residual of the best outer constants is scanned on a grid of θ
(both signs, twelve decades, every grid value in one vectorised evaluation) and
refined twice around the best, which is global in θ where Levenberg-Marquardt
from a few starts is not. The winner is polished by a bounded one-dimensional
minimisation of the projected χ²(θ), and its covariance taken from the
Jacobian in all constants.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import sympy as sp
from scipy.optimize import minimize_scalar

from orbitsr.law.forms import Form, Tree, evaluate, to_sympy

__all__ = [
    "FittedForm",
    "fit_form",
    "fit_left_out",
    "fit_many",
    "predict_form",
    "scaled_covariance",
    "workers",
]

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


def _design(
    form: Form,
    x: np.ndarray,
    theta: np.ndarray | float,
    cache: dict[Tree, np.ndarray] | None = None,
) -> np.ndarray:
    """(G, R, p) design: the intercept column then each term, at every θ given
    (terms looked up in ``cache``, filled as they are evaluated, when given)."""
    g = np.shape(theta)[0] if np.ndim(theta) else 1
    cols = []
    if form.intercept:
        cols.append(np.ones((g, x.shape[0])))
    for h in form.terms:
        found = None if cache is None else cache.get(h)
        if found is None:
            found = evaluate(h, x, theta)
            if cache is not None:
                cache[h] = found
        cols.append(np.broadcast_to(found, (g, x.shape[0])))
    return np.stack(cols, axis=-1)


def _solve(a: np.ndarray, y: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Batched weighted least squares: (G, p) coefficients and (G,) χ² (inf where
    a column is not finite or the columns are nearly dependent). ``w`` is (R,), or
    (G, R): each problem its own weights (a weight of 0 leaves a run out)."""
    g, r, p = a.shape
    sw = np.broadcast_to(np.sqrt(w), (g, r))
    aw = a * sw[:, :, None]
    yw = y[None, :] * sw
    coef = np.zeros((g, p))
    chi2 = np.full(g, np.inf)
    finite = np.isfinite(aw).all(axis=(1, 2))
    norms = np.sqrt(np.einsum("grp,grp->gp", np.where(finite[:, None, None], aw, 0.0), aw))
    keep = np.flatnonzero(finite & (norms > 0).all(axis=1))
    if keep.size == 0:
        return coef, chi2
    an = aw[keep] / norms[keep][:, None, :]  # unit columns: the condition number is honest
    gram = np.matmul(an.transpose(0, 2, 1), an)
    # eigenvalues of the (symmetric) Gram matrix: its condition number without an SVD
    eig = np.linalg.eigvalsh(gram)
    good = eig[:, 0] > eig[:, -1] / _COND_LIMIT
    keep, an, gram = keep[good], an[good], gram[good]
    if keep.size == 0:
        return coef, chi2
    yk = yw[keep]
    rhs = np.matmul(yk[:, None, :], an)[:, 0, :]
    beta = np.linalg.solve(gram, rhs[..., None])[..., 0]
    resid = yk - np.matmul(an, beta[..., None])[..., 0]
    coef[keep] = beta / norms[keep]
    chi2[keep] = np.einsum("gr,gr->g", resid, resid)
    return coef, chi2


def _stack_solve(
    designs: list[np.ndarray], y: np.ndarray, w: np.ndarray
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Solve many (G_i, R, p_i) designs, batched by p (one LAPACK call per width)."""
    coefs: list[np.ndarray] = [np.empty(0)] * len(designs)
    chi2s: list[np.ndarray] = [np.empty(0)] * len(designs)
    by_p: dict[int, list[int]] = {}
    for i, d in enumerate(designs):
        by_p.setdefault(d.shape[-1], []).append(i)
    for idx in by_p.values():
        big = np.concatenate([designs[i] for i in idx], axis=0)
        coef, chi2 = _solve(big, y, w)
        start = 0
        for i in idx:
            g = designs[i].shape[0]
            coefs[i], chi2s[i] = coef[start : start + g], chi2[start : start + g]
            start += g
    return coefs, chi2s


def workers(requested: int | None = None) -> int:
    """Processes a law search uses: ``requested``, else two where two cores are
    this process's, one of them idle (load average ≤ cores − 1), and it is not
    itself a worker (a batch's, or this search's); else one."""
    if requested is not None:
        return max(1, int(requested))
    if multiprocessing.parent_process() is not None or "fork" not in (
        multiprocessing.get_all_start_methods()
    ):
        return 1
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    # a second process only pays where a core is idle: on a shared machine (load 9 on
    # 2 cores) two processes took 40 s where one took 24 s (bench/laws.py, 12 × 2)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0
    return 2 if (cores or 1) >= 2 and load <= (cores or 1) - 1 else 1


_PARALLEL_MIN = 2000  # forms below which a second process costs more than it saves (761
# forms of one variable: 2.9 s in two processes against 1.6 s in one, bench/laws.py)


def fit_many(
    forms: list[Form] | tuple[Form, ...],
    x: np.ndarray,
    y: np.ndarray,
    w: np.ndarray,
    n_workers: int | None = None,
) -> list[FittedForm | None]:
    """:func:`fit_form` of every form at once: the designs of all forms on the θ grid
    are solved together (one batched solve per number of columns), then refined
    around each form's own best θ the same way. Identical to fitting one by one.

    With ``n_workers`` > 1 (default :func:`workers`) the forms are shared out,
    interleaved, between this process and forked ones."""
    k = workers(n_workers)
    if k > 1 and len(forms) >= _PARALLEL_MIN:
        from concurrent.futures import ProcessPoolExecutor

        chunks = [list(forms[i::k]) for i in range(k)]
        ctx = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(max_workers=k - 1, mp_context=ctx) as pool:
            futures = [pool.submit(_fit_chunk, c, x, y, w) for c in chunks[1:]]
            parts = [_fit_chunk(chunks[0], x, y, w), *(f.result() for f in futures)]
        out: list[FittedForm | None] = [None] * len(forms)
        for i, part in enumerate(parts):
            out[i::k] = part
        return out
    return _fit_chunk(list(forms), x, y, w)


def _fit_chunk(
    forms: list[Form], x: np.ndarray, y: np.ndarray, w: np.ndarray
) -> list[FittedForm | None]:
    out: list[FittedForm | None] = [None] * len(forms)
    inner = [i for i, f in enumerate(forms) if f.n_inner]
    outer = [i for i, f in enumerate(forms) if not f.n_inner]
    cache: dict[Tree, np.ndarray] = {}  # a term shared by many forms is evaluated once
    with np.errstate(all="ignore"):
        if outer:
            designs = [_design(forms[i], x, 0.0, cache) for i in outer]
            coefs, chi2s = _stack_solve(designs, y, w)
            for i, c, k in zip(outer, coefs, chi2s, strict=True):
                if np.isfinite(k[0]):
                    out[i] = FittedForm(forms[i], c[0], None, float(k[0]))
        if not inner:
            return out
        grids = [_GRID] * len(inner)
        cache = {}
        designs = [_design(forms[i], x, _GRID[:, None], cache) for i in inner]
        _, chi2s = _stack_solve(designs, y, w)
        del designs, cache
        alive = list(range(len(inner)))
        for _ in range(_REFINE):
            alive = [a for a in alive if np.isfinite(chi2s[a]).any()]
            for a in alive:
                g, best = grids[a], int(np.argmin(chi2s[a]))
                grids[a] = np.linspace(g[max(best - 1, 0)], g[min(best + 1, g.size - 1)], 25)
            _, new = _stack_solve(
                [_design(forms[inner[a]], x, grids[a][:, None]) for a in alive], y, w
            )
            for a, k in zip(alive, new, strict=True):
                chi2s[a] = k
        alive = [a for a in alive if np.isfinite(chi2s[a]).any()]
        thetas = [float(grids[a][int(np.argmin(chi2s[a]))]) for a in alive]
        coefs, finals = _stack_solve(
            [_design(forms[inner[a]], x, t) for a, t in zip(alive, thetas, strict=True)], y, w
        )
        for a, t, c, k in zip(alive, thetas, coefs, finals, strict=True):
            if np.isfinite(k[0]):
                out[inner[a]] = FittedForm(forms[inner[a]], c[0], t, float(k[0]))
    return out


def fit_left_out(
    form: Form, x: np.ndarray, y: np.ndarray, w: np.ndarray
) -> list[FittedForm | None]:
    """:func:`fit_form` without each run in turn (its weight 0), the n problems
    solved together on the same θ grid and refinements. As leaving the run out,
    except that θ is sought where the law is defined at the left-out run too (a
    law undefined there predicts nothing; dropping the run would find it and
    report an infinite error)."""
    n = y.size
    weights = np.where(np.eye(n, dtype=bool), 0.0, w[None, :])  # (n, R)
    out: list[FittedForm | None] = [None] * n
    with np.errstate(all="ignore"):
        if not form.n_inner:
            coef, chi2 = _solve(np.repeat(_design(form, x, 0.0), n, axis=0), y, weights)
            return [
                FittedForm(form, coef[i], None, float(chi2[i])) if np.isfinite(chi2[i]) else None
                for i in range(n)
            ]
        g = _GRID.size
        base = _design(form, x, _GRID[:, None])  # (G, R, p), shared by the n problems
        _, chi2 = _solve(np.tile(base, (n, 1, 1)), y, np.repeat(weights, g, axis=0))
        grids = [_GRID] * n
        chi2s = [chi2[i * g : (i + 1) * g] for i in range(n)]
        alive = [i for i in range(n) if np.isfinite(chi2s[i]).any()]
        for _ in range(_REFINE):
            for i in alive:
                gr, best = grids[i], int(np.argmin(chi2s[i]))
                grids[i] = np.linspace(gr[max(best - 1, 0)], gr[min(best + 1, gr.size - 1)], 25)
            if not alive:
                return out
            a = np.concatenate([_design(form, x, grids[i][:, None]) for i in alive])
            _, chi2 = _solve(a, y, np.repeat(weights[alive], 25, axis=0))
            for k, i in enumerate(alive):
                chi2s[i] = chi2[k * 25 : (k + 1) * 25]
            alive = [i for i in alive if np.isfinite(chi2s[i]).any()]
        for i in alive:
            t = float(grids[i][int(np.argmin(chi2s[i]))])
            coef, chi2 = _solve(_design(form, x, t), y, weights[i])
            if np.isfinite(chi2[0]):
                out[i] = FittedForm(form, coef[0], t, float(chi2[0]))
    return out


def fit_form(form: Form, x: np.ndarray, y: np.ndarray, w: np.ndarray) -> FittedForm | None:
    """The best constants of ``form`` for ``y`` at ``x`` with weights ``w``; None if
    the form cannot fit (undefined at the data, or its terms dependent there)."""
    return fit_many([form], x, y, w)[0]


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
    """The exact optimum near the projected one, and the covariance of the packed
    constants (unscaled: multiply by the variance factor).

    With the outer constants solved exactly for every θ, the least-squares
    optimum over all constants is the minimum of the projected χ²(θ), a
    one-dimensional problem: it is minimised (bounded, Brent) within 2 % of the
    grid's θ, which the grid's final spacing (0.25 %) brackets. This is the
    optimum Levenberg-Marquardt on all constants reaches, at a tenth of its cost.
    """
    p0 = fitted.packed
    sw = np.sqrt(w)

    def resid(p: np.ndarray) -> np.ndarray:
        r = sw * (y - predict_form(fitted.form, p, x))
        return np.where(np.isfinite(r), r, 1e150)

    best = p0
    if fitted.theta is not None and x.shape[0] > p0.size:
        t0 = fitted.theta
        half = 0.02 * abs(t0) + 1e-9

        def profile(t: float) -> float:
            with np.errstate(all="ignore"):
                value = float(_solve(_design(fitted.form, x, t), y, w)[1][0])
            return value if np.isfinite(value) else 1e300

        sol = minimize_scalar(
            profile,
            bounds=(t0 - half, t0 + half),
            method="bounded",
            options={"xatol": 1e-9 * max(abs(t0), 1e-6)},
        )
        if np.isfinite(sol.x) and sol.fun < fitted.chi2:
            with np.errstate(all="ignore"):
                coef, _ = _solve(_design(fitted.form, x, float(sol.x)), y, w)
            best = np.concatenate([coef[0], [float(sol.x)]])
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
