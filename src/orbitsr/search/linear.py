"""Least squares on whirl terms: the Gram matrix, model fits, their covariance.

The Gram matrix is built in chunks over a :class:`~orbitsr.search.data.Data`'s
design (its columns cached with the data), so memory stays bounded on long
runs, and any subset of terms is then fitted without touching the data again.
A Gram matrix is also narrowed to other terms (:meth:`Gram.restrict`) and
detrended (:meth:`Gram.detrended`) by algebra, so the steps after a search
reuse the search's one pass instead of making their own.

A fit may also carry a slow baseline: Legendre polynomials P₁…P_L of time
scaled to [−1, 1] over the run, one complex coefficient each, kept after the
term columns (``Fit.drift``) so ``coef[1 + 2k]`` still indexes term k.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg.blas import zgemm, zgemv

from orbitsr.library.base import Term
from orbitsr.search.data import ColumnCache, Data, design, drift_basis

__all__ = [
    "ColumnCache",
    "Data",
    "Gram",
    "design",
    "drift_basis",
    "fit",
    "hac_covariance",
    "sandwich",
]

CHUNK = 1 << 16


def _normalized_cond(g: np.ndarray) -> float:
    """Condition number of a Gram matrix with unit diagonal (scale-free)."""
    d = np.sqrt(np.real(np.diag(g)))
    if np.any(d <= 0):
        return float("inf")
    return float(np.linalg.cond(g / np.outer(d, d)))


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
        self._shape(data, terms, drift_order)
        for start in range(0, data.n, CHUNK):
            sl = slice(start, start + CHUNK)
            phi = data.design(self.terms, sl, drift=self.drift_order)
            self.g += herm(phi)
            self.b += hproj(phi, data.w[sl])

    def _shape(self, data: Data, terms: Sequence[Term], drift_order: int) -> None:
        self.data = data
        self.terms = list(terms)
        self.n_term_cols = 1 + 2 * len(self.terms)
        self.drift_order = self.drift = max(int(drift_order), 0)
        self.span = data.span
        m = self.n_term_cols + self.drift_order
        self.g = np.zeros((m, m), complex)
        self.b = np.zeros(m, complex)
        self.ww = float(np.vdot(data.w, data.w).real)
        self.n = data.n

    def _gram_cols(self, terms: Sequence[Term], drift: int) -> list[int | None]:
        """Where each column of a Gram over ``terms`` and ``drift`` is in this one."""
        where = {ColumnCache.key(t): j for j, t in enumerate(self.terms)}
        cols: list[int | None] = [0]
        for term in terms:
            j = where.get(ColumnCache.key(term))
            cols += [None, None] if j is None else [1 + 2 * j, 2 + 2 * j]
        return cols + [self.n_term_cols + lvl for lvl in range(drift)]

    def restrict(self, terms: Sequence[Term], drift_order: int = 0) -> Gram:
        """The Gram matrix of ``terms`` and ``drift_order`` drift columns on the same data.

        Entries this one has are copied; the columns of terms it lacks (a line
        found after it was built) cost one pass over the data, for their
        products with every column only.
        """
        if drift_order > self.drift_order:
            raise ValueError(f"drift order {drift_order} above this Gram's {self.drift_order}")
        out = Gram.__new__(Gram)
        out._shape(self.data, terms, drift_order)
        cols = self._gram_cols(out.terms, drift_order)
        have = [i for i, c in enumerate(cols) if c is not None]
        old = [c for c in cols if c is not None]
        out.g[np.ix_(have, have)] = self.g[np.ix_(old, old)]
        out.b[have] = self.b[old]
        new = [i for i, c in enumerate(cols) if c is None]
        if new:
            for start in range(0, self.n, CHUNK):
                sl = slice(start, start + CHUNK)
                phi = self.data.design(out.terms, sl, drift=drift_order)
                fresh = np.asfortranarray(phi[:, new])
                out.g[:, new] += np.asarray(zgemm(1.0, phi, fresh, trans_a=2))
                out.b[new] += hproj(fresh, self.data.w[sl])
            out.g[np.ix_(new, have)] = out.g[np.ix_(have, new)].conj().T
        return out

    def detrended(self, drift: np.ndarray) -> Gram:
        """The Gram matrix, without drift columns, of the data less Σ d_l P_l (no pass).

        By the normal equations, terms fitted to w − D·d are the terms fitted
        beside the drift when d is the drift fitted with them.
        """
        p, k = self.n_term_cols, drift.size
        if k > self.drift_order:
            raise ValueError(f"drift of order {k} above this Gram's {self.drift_order}")
        dc = slice(p, p + k)
        out = copy.copy(self)
        out.b = self.b[:p] - self.g[:p, dc] @ drift
        out.ww = float(
            self.ww
            - 2.0 * np.vdot(drift, self.b[dc]).real
            + np.vdot(drift, self.g[dc, dc] @ drift).real
        )
        out.g = self.g[:p, :p].copy()
        out.drift_order = out.drift = 0
        base = drift_basis(self.data.t, k, self.span) @ drift if k else 0.0
        out.data = self.data.with_w(self.data.w - base)
        return out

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
        phi = data.design(model.terms, sl, drift=model.drift.size)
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
        out[sl] -= data.design(model.terms, sl) @ model.coef
        out[sl] -= model.drift_at(data.t[sl])
    return out
