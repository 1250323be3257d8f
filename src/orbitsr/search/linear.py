"""Least squares on whirl terms: the design matrix, its Gram matrix, model fits.

Columns are ``[1, e^{+iφ_1}, e^{-iφ_1}, e^{+iφ_2}, ...]`` for terms with angles
φ_k(t); the data are w = z + i·y at the valid samples. The Gram matrix is built
in chunks, so memory stays bounded on long runs, and any subset of terms is
then fitted without touching the data again.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from orbitsr.library.base import Term

__all__ = ["Data", "Gram", "design", "fit", "hac_covariance"]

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


def design(terms: Sequence[Term], theta_c: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Design matrix (n, 1 + 2·len(terms)) for the given samples."""
    phi = np.empty((theta_c.size, 1 + 2 * len(terms)), complex)
    phi[:, 0] = 1.0
    for k, term in enumerate(terms):
        e = np.exp(1j * term.phase(theta_c, t))
        phi[:, 1 + 2 * k] = e
        np.conjugate(e, out=phi[:, 2 + 2 * k])
    return phi


class Gram:
    """Φᴴ Φ, Φᴴ w and wᴴ w for a set of candidate terms."""

    def __init__(self, data: Data, terms: Sequence[Term]) -> None:
        m = 1 + 2 * len(terms)
        self.terms = list(terms)
        self.g = np.zeros((m, m), complex)
        self.b = np.zeros(m, complex)
        self.ww = float(np.vdot(data.w, data.w).real)
        self.n = data.n
        for start in range(0, data.n, CHUNK):
            sl = slice(start, start + CHUNK)
            phi = design(self.terms, data.theta_c[sl], data.t[sl])
            self.g += phi.conj().T @ phi
            self.b += phi.conj().T @ data.w[sl]

    @staticmethod
    def columns(indices: Sequence[int]) -> list[int]:
        """Gram columns of the offset and the given term indices."""
        cols = [0]
        for j in indices:
            cols += [1 + 2 * j, 2 + 2 * j]
        return cols

    def fit(self, indices: Sequence[int]) -> Fit:
        """The model with the given terms, fitted from the Gram matrix alone."""
        cols = self.columns(indices)
        g = self.g[np.ix_(cols, cols)]
        b = self.b[cols]
        coef = np.linalg.solve(g, b)
        rss = max(self.ww - float(np.vdot(b, coef).real), 0.0)
        terms = tuple(self.terms[j] for j in indices)
        return Fit(terms, coef, rss, self.n, np.real(np.diag(np.linalg.inv(g))))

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
    inv_gram_diag: np.ndarray  # diag((ΦᴴΦ)⁻¹), for standard errors

    @property
    def n_params(self) -> int:
        """Real parameters: 2 per complex coefficient."""
        return 2 * self.coef.size

    @property
    def offset(self) -> complex:
        """The constant term c₀ (z + i y), m."""
        return complex(self.coef[0])

    def phasor(self, k: int) -> tuple[complex, complex]:
        """(forward, backward) whirl phasors of term ``k``, m."""
        return complex(self.coef[1 + 2 * k]), complex(self.coef[2 + 2 * k])

    def contribution(self, k: int, theta_c: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Term ``k``'s part of w = z + i·y at the given samples: F e^{iφ} + B e^{−iφ}."""
        f, b = self.phasor(k)
        e = np.exp(1j * self.terms[k].phase(theta_c, t))
        return f * e + b * np.conj(e)


def fit(data: Data, terms: Sequence[Term]) -> Fit:
    """Least-squares fit of the offset and ``terms`` (both whirl directions)."""
    return Gram(data, terms).fit(range(len(terms)))


class Augmented:
    """A fixed base model plus one trial term, refitted cheaply for many trials.

    The base columns and their Gram matrix are computed once; a trial costs
    one column pair and its inner products with the base (used to refine the
    frequency of a line no library term explains).
    """

    def __init__(self, data: Data, base: Sequence[Term]) -> None:
        self.data = data
        self.base = tuple(base)
        self.phi = design(self.base, data.theta_c, data.t)
        self.g = self.phi.conj().T @ self.phi
        self.b = self.phi.conj().T @ data.w
        self.ww = float(np.vdot(data.w, data.w).real)

    def rss(self, trial: Term) -> float:
        """Residual sum of squares of the base model with ``trial`` added."""
        v = design([trial], self.data.theta_c, self.data.t)[:, 1:]
        p = self.g.shape[0]
        g = np.empty((p + 2, p + 2), complex)
        g[:p, :p] = self.g
        cross = self.phi.conj().T @ v
        g[:p, p:] = cross
        g[p:, :p] = cross.conj().T
        g[p:, p:] = v.conj().T @ v
        b = np.concatenate([self.b, v.conj().T @ self.data.w])
        try:
            coef = np.linalg.solve(g, b)
        except np.linalg.LinAlgError:
            return self.ww
        return max(self.ww - float(np.vdot(b, coef).real), 0.0)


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
    n = data.n
    blocks = max(2, min(blocks, n // 8))
    edges = np.linspace(0, n, blocks + 1).astype(int)
    s = np.zeros((blocks, p), complex)
    g = np.zeros((p, p), complex)
    for b in range(blocks):
        sl = slice(edges[b], edges[b + 1])
        phi = design(model.terms, data.theta_c[sl], data.t[sl])
        r = data.w[sl] - phi @ model.coef
        s[b] = phi.conj().T @ r
        g += phi.conj().T @ phi
    ginv = np.linalg.inv(g)
    scale = blocks / (blocks - 1)
    cov = scale * ginv @ (s.T @ s.conj()) @ ginv.conj().T
    pseudo = scale * ginv @ (s.T @ s) @ ginv.T
    return cov, pseudo


def residual(data: Data, model: Fit) -> np.ndarray:
    """w minus the model, at the data's samples."""
    out = data.w.copy()
    for start in range(0, data.n, CHUNK):
        sl = slice(start, start + CHUNK)
        out[sl] -= design(model.terms, data.theta_c[sl], data.t[sl]) @ model.coef
    return out
