"""Least squares on whirl terms: the design matrix, its Gram matrix, model fits.

Columns are ``[1, e^{+iφ_1}, e^{-iφ_1}, e^{+iφ_2}, ...]`` for terms with angles
φ_k(t); the data are w = z + i·y at the valid samples. The Gram matrix is built
in chunks, so memory stays bounded on long runs, and any subset of terms is
then fitted without touching the data again.

A fit may also carry a slow baseline: Legendre polynomials P₁…P_L of time
scaled to [−1, 1] over the run, one complex coefficient each, kept after the
term columns (``Fit.drift``) so ``coef[1 + 2k]`` still indexes term k.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.polynomial import legendre
from scipy.linalg.blas import zgemm, zgemv

from orbitsr.library.base import Term

__all__ = ["Data", "Gram", "design", "drift_basis", "fit", "hac_covariance", "sandwich"]

CHUNK = 1 << 16


@dataclass(frozen=True)
class Data:
    """The samples a search fits: complex displacement, carrier angle, time."""

    w: np.ndarray
    theta_c: np.ndarray
    t: np.ndarray

    @property
    def n(self) -> int:
        return int(self.w.size)

    @property
    def span(self) -> tuple[float, float]:
        """First and last sample time, s (the drift basis is scaled to them)."""
        return float(self.t[0]), float(self.t[-1])


def drift_basis(t: np.ndarray, order: int, span: tuple[float, float]) -> np.ndarray:
    """Legendre polynomials P₁…P_order of ``t`` mapped from ``span`` to [−1, 1], (n, order).

    P₀ is left out: the constant is the model's own offset column.
    """
    if order <= 0:
        return np.zeros((t.size, 0))
    t0, t1 = span
    x = 2.0 * (t - t0) / max(t1 - t0, 1e-12) - 1.0
    return legendre.legvander(x, order)[:, 1:]


def _normalized_cond(g: np.ndarray) -> float:
    """Condition number of a Gram matrix with unit diagonal (scale-free)."""
    d = np.sqrt(np.real(np.diag(g)))
    if np.any(d <= 0):
        return float("inf")
    return float(np.linalg.cond(g / np.outer(d, d)))


def design(terms: Sequence[Term], theta_c: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Design matrix (n, 1 + 2·len(terms)) for the given samples."""
    # column-major: every column below is written whole, and contiguously
    phi = np.empty((theta_c.size, 1 + 2 * len(terms)), complex, order="F")
    phi[:, 0] = 1.0
    for k, term in enumerate(terms):
        e = np.exp(1j * term.phase(theta_c, t))
        phi[:, 1 + 2 * k] = e
        np.conjugate(e, out=phi[:, 2 + 2 * k])
        m = term.modulation(t)
        if m is not None:  # a line whose amplitude follows a load: e^{±iφ}·x̃(t)
            phi[:, 1 + 2 * k] *= m
            phi[:, 2 + 2 * k] *= m
    return phi


def herm(phi: np.ndarray) -> np.ndarray:
    """Φᴴ Φ by BLAS, without the copy ``phi.conj().T`` would make."""
    return np.asarray(zgemm(1.0, phi, phi, trans_a=2))


def hproj(phi: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Φᴴ w by BLAS."""
    return np.asarray(zgemv(1.0, phi, np.asarray(w, complex), trans=2))


class Gram:
    """Φᴴ Φ, Φᴴ w and wᴴ w for a set of candidate terms (and a drift basis).

    Parameters
    ----------
    data : Data
    terms : sequence of Term
    drift_order : int
        Legendre drift columns P₁…P_L built after the term columns; every fit
        includes the first :attr:`drift` of them (see :meth:`with_drift`).
    """

    def __init__(self, data: Data, terms: Sequence[Term], drift_order: int = 0) -> None:
        self.terms = list(terms)
        self.n_term_cols = 1 + 2 * len(self.terms)
        self.drift_order = self.drift = max(int(drift_order), 0)
        self.span = data.span
        m = self.n_term_cols + self.drift_order
        self.g = np.zeros((m, m), complex)
        self.b = np.zeros(m, complex)
        self.ww = float(np.vdot(data.w, data.w).real)
        self.n = data.n
        for start in range(0, data.n, CHUNK):
            sl = slice(start, start + CHUNK)
            phi = design(self.terms, data.theta_c[sl], data.t[sl])
            if self.drift_order:
                d = drift_basis(data.t[sl], self.drift_order, self.span)
                phi = np.hstack([phi, d])
            self.g += herm(phi)
            self.b += hproj(phi, data.w[sl])

    def with_drift(self, order: int) -> Gram:
        """The same Gram matrix, its fits using only P₁…P_order of the drift basis."""
        if not 0 <= order <= self.drift_order:
            raise ValueError(f"drift order {order} outside 0..{self.drift_order}")
        out = copy.copy(self)
        out.drift = order
        return out

    def columns(self, indices: Sequence[int]) -> list[int]:
        """Gram columns of the offset, the given term indices and the active drift."""
        cols = [0]
        for j in indices:
            cols += [1 + 2 * j, 2 + 2 * j]
        return cols + list(range(self.n_term_cols, self.n_term_cols + self.drift))

    def cond(self, indices: Sequence[int]) -> float:
        """Condition number of the (unit-diagonal) Gram matrix of a model."""
        cols = self.columns(indices)
        return _normalized_cond(self.g[np.ix_(cols, cols)])

    def fit(self, indices: Sequence[int]) -> Fit:
        """The model with the given terms, fitted from the Gram matrix alone."""
        cols = self.columns(indices)
        g = self.g[np.ix_(cols, cols)]
        b = self.b[cols]
        sol = np.linalg.solve(g, b)
        rss = max(self.ww - float(np.vdot(b, sol).real), 0.0)
        terms = tuple(self.terms[j] for j in indices)
        p = 1 + 2 * len(terms)
        diag = np.real(np.diag(np.linalg.inv(g)))
        return Fit(terms, sol[:p], rss, self.n, diag[:p], drift=sol[p:], span=self.span)

    def rss(self, indices: Sequence[int]) -> float:
        """Residual sum of squares of the model with the given terms."""
        cols = self.columns(indices)
        g = self.g[np.ix_(cols, cols)]
        b = self.b[cols]
        try:
            c = np.linalg.solve(g, b)
        except np.linalg.LinAlgError:
            return self.ww
        return max(self.ww - float(np.vdot(b, c).real), 0.0)


@dataclass(frozen=True)
class Fit:
    """A fitted model: coefficients, residual and (unscaled) covariance."""

    terms: tuple[Term, ...]
    coef: np.ndarray  # [c0, F1, B1, F2, B2, ...]
    rss: float
    n: int
    inv_gram_diag: np.ndarray  # diag((ΦᴴΦ)⁻¹) of coef, for standard errors
    drift: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))  # Legendre P₁…
    span: tuple[float, float] = (0.0, 1.0)  # times the drift basis is scaled to

    @property
    def n_params(self) -> int:
        """Real parameters: 2 per complex coefficient (drift included)."""
        return 2 * (self.coef.size + self.drift.size)

    def drift_at(self, t: np.ndarray) -> np.ndarray:
        """The slow baseline Σ d_l P_l(t) at times ``t`` (0 without drift), m."""
        if not self.drift.size:
            return np.zeros(t.size, complex)
        return drift_basis(t, self.drift.size, self.span) @ self.drift

    @property
    def offset(self) -> complex:
        """The constant term c₀ (z + i y), m."""
        return complex(self.coef[0])

    def phasor(self, k: int) -> tuple[complex, complex]:
        """(forward, backward) whirl phasors of term ``k``, m."""
        return complex(self.coef[1 + 2 * k]), complex(self.coef[2 + 2 * k])

    def phasor_se(self, k: int, noise_var: float) -> tuple[float, float]:
        """Per-axis standard errors (forward, backward) of term ``k``'s phasors, m.

        White circular noise of E|n|² = ``noise_var`` per sample gives a complex
        coefficient the variance noise_var·(ΦᴴΦ)⁻¹ₖₖ, half on each axis; for a
        term alone over N samples that is σ/√N (σ per channel), the Cramér–Rao
        bound. Coloured residuals need :func:`hac_covariance` instead.
        """
        d = self.inv_gram_diag
        return (
            float(np.sqrt(noise_var * d[1 + 2 * k] / 2)),
            float(np.sqrt(noise_var * d[2 + 2 * k] / 2)),
        )

    def contribution(self, k: int, theta_c: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Term ``k``'s part of w = z + i·y at the given samples: F e^{iφ} + B e^{−iφ}."""
        f, b = self.phasor(k)
        term = self.terms[k]
        e = np.exp(1j * term.phase(theta_c, t))
        m = term.modulation(t)
        return (f * e + b * np.conj(e)) * (1.0 if m is None else m)


def fit(data: Data, terms: Sequence[Term], drift_order: int = 0) -> Fit:
    """Least-squares fit of the offset, ``terms`` (both whirl directions) and drift."""
    return Gram(data, terms, drift_order).fit(range(len(terms)))


class Augmented:
    """A base model plus one trial term, refitted cheaply for many trials.

    The base columns (terms, drift) and their Gram matrix are computed once; a
    trial costs one column pair and its inner products with the base (used to
    refine the frequency of a line no library term explains), and an accepted
    trial joins the base by :meth:`add` without recomputing the rest.
    """

    def __init__(self, data: Data, base: Sequence[Term], drift_order: int = 0) -> None:
        self.data = data
        self.base = list(base)
        phi = design(self.base, data.theta_c, data.t)
        self._drift_cols = list(range(phi.shape[1], phi.shape[1] + drift_order))
        if drift_order:
            phi = np.hstack([phi, drift_basis(data.t, drift_order, data.span)])
        self._term_cols = [c for c in range(phi.shape[1]) if c not in self._drift_cols]
        self.phi = phi
        self.g = herm(phi)
        self.b = hproj(phi, data.w)
        self.ww = float(np.vdot(data.w, data.w).real)

    def _trial_system(self, trial: Term) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        v = design([trial], self.data.theta_c, self.data.t)[:, 1:]
        p = self.g.shape[0]
        g = np.empty((p + 2, p + 2), complex)
        g[:p, :p] = self.g
        cross = self.phi.conj().T @ v
        g[:p, p:] = cross
        g[p:, :p] = cross.conj().T
        g[p:, p:] = v.conj().T @ v
        return v, g, np.concatenate([self.b, v.conj().T @ self.data.w])

    def trial(self, trial: Term) -> tuple[float, np.ndarray, float]:
        """(RSS, the trial's [F, B], Gram condition number) with ``trial`` added."""
        _, g, b = self._trial_system(trial)
        try:
            coef = np.linalg.solve(g, b)
        except np.linalg.LinAlgError:
            return self.ww, np.zeros(2, complex), float("inf")
        rss = max(self.ww - float(np.vdot(b, coef).real), 0.0)
        return rss, coef[-2:], _normalized_cond(g)

    def rss(self, trial: Term) -> float:
        """Residual sum of squares of the base model with ``trial`` added."""
        return self.trial(trial)[0]

    def add(self, term: Term) -> None:
        """Make ``term`` part of the base."""
        v, self.g, self.b = self._trial_system(term)
        p = self.phi.shape[1]
        self.phi = np.hstack([self.phi, v])
        self._term_cols += [p, p + 1]
        self.base.append(term)

    def base_fit(self) -> Fit:
        """The base model alone (as a :class:`Fit`, columns in the usual order)."""
        order = self._term_cols + self._drift_cols
        g = self.g[np.ix_(order, order)]
        b = self.b[order]
        sol = np.linalg.solve(g, b)
        rss = max(self.ww - float(np.vdot(b, sol).real), 0.0)
        p = len(self._term_cols)
        diag = np.real(np.diag(np.linalg.inv(g)))
        return Fit(tuple(self.base), sol[:p], rss, self.data.n, diag[:p], sol[p:], self.data.span)

    def residual(self) -> np.ndarray:
        """w minus the base model, at the data's samples."""
        return self.data.w - self.phi @ np.linalg.solve(self.g, self.b)


def hac_covariance(data: Data, model: Fit, blocks: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """Covariance of the coefficients that holds under coloured residuals.

    Non-overlapping batch means: the score Φᴴr is summed over ``blocks``
    consecutive stretches of the run, and the sandwich
    G⁻¹ (Σ_b s_b s_bᴴ) G⁻¹ uses their scatter instead of a white-noise
    variance. A residual correlated over times much shorter than a block
    (a few seconds for a 300 s run) is covered; with white noise it agrees
    with σ²·G⁻¹ to within the estimator's ~1/√blocks scatter.

    Returns
    -------
    (cov, pseudo) : complex arrays (p, p)
        E[δc δcᴴ] and E[δc δcᵀ] of the coefficient errors, so that a complex
        coefficient's real and imaginary parts have variances
        (cov + Re pseudo)/2 and (cov − Re pseudo)/2.
    """
    p = model.coef.size
    full = np.concatenate([model.coef, model.drift])
    q = full.size  # a drift, if any, is estimated jointly and then marginalised
    n = data.n
    blocks = max(2, min(blocks, n // 8))
    edges = np.linspace(0, n, blocks + 1).astype(int)
    s = np.zeros((blocks, q), complex)
    g = np.zeros((q, q), complex)
    for b in range(blocks):
        sl = slice(edges[b], edges[b + 1])
        phi = design(model.terms, data.theta_c[sl], data.t[sl])
        if model.drift.size:
            phi = np.hstack([phi, drift_basis(data.t[sl], model.drift.size, model.span)])
        r = data.w[sl] - phi @ full
        s[b] = hproj(phi, r)
        g += herm(phi)
    cov, pseudo = sandwich(g, s)
    return cov[:p, :p], pseudo[:p, :p]


def sandwich(g: np.ndarray, scores: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Batch-means covariance G⁻¹ (Σ s_b s_bᴴ) G⁻¹ of least-squares coefficients.

    ``scores`` (blocks, p) are each block's Φ_bᴴ r_b; returns E[δc δcᴴ] and
    E[δc δcᵀ] with the blocks/(blocks − 1) small-sample factor.
    """
    blocks = scores.shape[0]
    ginv = np.linalg.inv(g)
    scale = blocks / (blocks - 1)
    cov = scale * ginv @ (scores.T @ scores.conj()) @ ginv.conj().T
    pseudo = scale * ginv @ (scores.T @ scores) @ ginv.T
    return cov, pseudo


def residual(data: Data, model: Fit) -> np.ndarray:
    """w minus the model, at the data's samples."""
    out = data.w.copy()
    for start in range(0, data.n, CHUNK):
        sl = slice(start, start + CHUNK)
        out[sl] -= design(model.terms, data.theta_c[sl], data.t[sl]) @ model.coef
        out[sl] -= model.drift_at(data.t[sl])
    return out
