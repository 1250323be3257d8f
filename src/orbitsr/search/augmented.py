"""A base model plus one trial line, refitted cheaply for many trials.

Refining the frequency of a line no library term explains asks for the
residual of the base model with one more term, dozens of times. The base's
Gram matrix comes from the search's own (:meth:`Gram.restrict`, no pass); a
trial costs the products of one new column pair with the base's forward
columns (two inner products per column, since a backward column is the
conjugate of its forward one) and a small solve. The forward columns are the
data's cached ones, not copies: a long run holds them once.
"""

from __future__ import annotations

import numpy as np

from orbitsr.library.base import Term
from orbitsr.search.data import drift_basis, forward_column
from orbitsr.search.linear import Fit, Gram, _normalized_cond

__all__ = ["Augmented"]


class Augmented:
    """The model of ``gram`` (all its terms, its active drift) plus trial terms.

    Parameters
    ----------
    gram : Gram
        Over the base terms, with :attr:`Gram.drift` drift columns in the model.
    """

    def __init__(self, gram: Gram) -> None:
        data = self.data = gram.data
        self.base = list(gram.terms)
        cols = gram.columns(range(len(gram.terms)))
        self.g = gram.g[np.ix_(cols, cols)]
        self.b = gram.b[cols]
        self.ww = gram.ww
        k = len(self.base)
        # Gram column of each forward column: term k at 1 + 2k, drift after, added after that
        self._pairs = [1 + 2 * j for j in range(k)]
        self._drift_cols = list(range(1 + 2 * k, 1 + 2 * k + gram.drift))
        self._e = [data.column(term) for term in self.base]
        self._d = drift_basis(data.t, gram.drift, data.span)

    def _system(self, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The Gram matrix and projection with the column pair (e, ē) appended."""
        p = self.g.shape[0]
        a = np.array([np.vdot(c, e) for c in self._e], complex)  # Σ ē_j e: forward j
        s = np.array([np.dot(c, e) for c in self._e], complex)  # Σ e_j e: backward j
        cross = np.empty((p, 2), complex)
        total = e.sum()
        cross[0] = total, np.conj(total)
        cross[self._pairs, 0], cross[self._pairs, 1] = a, np.conj(s)
        back = [c + 1 for c in self._pairs]
        cross[back, 0], cross[back, 1] = s, np.conj(a)
        if self._drift_cols:
            dv = self._d.T @ e
            cross[self._drift_cols, 0], cross[self._drift_cols, 1] = dv, np.conj(dv)
        g = np.empty((p + 2, p + 2), complex)
        g[:p, :p] = self.g
        g[:p, p:] = cross
        g[p:, :p] = cross.conj().T
        ee, e2 = float(np.vdot(e, e).real), complex(np.dot(e, e))
        g[p:, p:] = [[ee, np.conj(e2)], [e2, ee]]
        w = self.data.w
        b = np.concatenate([self.b, [np.vdot(e, w), np.dot(e, w)]])
        return g, b

    def trial(self, trial: Term) -> tuple[float, np.ndarray, float]:
        """(RSS, the trial's [F, B], Gram condition number) with ``trial`` added."""
        e = forward_column(trial, self.data.theta_c, self.data.t)
        g, b = self._system(e)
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
        e = self.data.column(term)
        self.g, self.b = self._system(e)
        self._pairs.append(self.g.shape[0] - 2)
        self._e.append(e)
        self.base.append(term)

    def _order(self) -> list[int]:
        """Gram columns in :class:`Fit` order: offset, terms' pairs, then drift."""
        return [0, *(c + i for c in self._pairs for i in (0, 1)), *self._drift_cols]

    def base_fit(self) -> Fit:
        """The base model alone (as a :class:`Fit`, columns in the usual order)."""
        order = self._order()
        g = self.g[np.ix_(order, order)]
        b = self.b[order]
        sol = np.linalg.solve(g, b)
        rss = max(self.ww - float(np.vdot(b, sol).real), 0.0)
        p = 1 + 2 * len(self.base)
        diag = np.real(np.diag(np.linalg.inv(g)))
        return Fit(tuple(self.base), sol[:p], rss, self.data.n, diag[:p], sol[p:], self.data.span)

    def residual(self) -> np.ndarray:
        """w minus the base model, at the data's samples."""
        coef = np.linalg.solve(self.g, self.b)
        pred = np.full(self.data.n, coef[0])
        for col, c in zip(self._pairs, self._e, strict=True):
            pred += coef[col] * c
            pred += coef[col + 1] * np.conj(c)
        if self._drift_cols:
            pred = pred + self._d @ coef[self._drift_cols]
        return self.data.w - pred
