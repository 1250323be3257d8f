"""The samples a search fits, and the sampled columns of its terms.

Design columns are ``[1, e^{+iφ_1}, e^{-iφ_1}, e^{+iφ_2}, ...]`` for terms with
angles φ_k(t) (times x̃(t) for a line that follows a load); the data are
w = z + i·y at the valid samples.

The columns of the terms a search keeps coming back to are computed once per
run and kept with its :class:`Data` (a :class:`ColumnCache`, within a memory
budget): a later pass over the same terms (the final model, its residual, the
HAC scores, the Eqs. 4-5 fits) costs copies and products, not complex
exponentials again.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.polynomial import legendre

from orbitsr.library.base import Term

__all__ = ["CACHE_BYTES", "ColumnCache", "Data", "design", "drift_basis", "forward_column"]

# Memory the sampled columns of one run may keep (ColumnCache): 25 lines of an
# hour at 100 Hz take 144 MB; beyond the budget a column is recomputed per chunk.
CACHE_BYTES = 512 * 2**20


class ColumnCache:
    """The sampled forward columns e^{iφ(t)}·x̃(t) of terms at one run's samples.

    A backward column is the conjugate of its forward one (x̃ is real), so only
    the forward one is kept. A column is computed whole on first use and kept
    while the total stays within ``budget_bytes``; past that :meth:`column`
    returns None and the caller computes the rows it needs, so memory stays
    bounded on long runs. Trial terms (a frequency being refined) are never
    asked for here: they would fill the budget with columns used once.
    """

    def __init__(self, budget_bytes: int = CACHE_BYTES) -> None:
        self.budget_bytes = budget_bytes
        self.nbytes = 0
        self._store: dict[tuple[Term, int], tuple[Term, np.ndarray]] = {}

    @staticmethod
    def key(term: Term) -> tuple[Term, int]:
        """The identity of a term's column (its fields, and its envelope's object)."""
        # a slope term's envelope is not part of its equality: tell envelopes apart
        return term, 0 if term.envelope is None else id(term.envelope)

    def get(self, term: Term, theta_c: np.ndarray, t: np.ndarray) -> np.ndarray | None:
        """The whole forward column of ``term`` at these samples, or None past the budget.

        One cache serves one set of samples (:class:`Data` and its :meth:`Data.with_w`).
        """
        key = self.key(term)
        hit = self._store.get(key)
        if hit is not None:
            return hit[1]
        need = t.size * 16
        if self.nbytes + need > self.budget_bytes:
            return None
        col = forward_column(term, theta_c, t)
        self._store[key] = (term, col)  # the term held too, so its envelope's id stays unique
        self.nbytes += need
        return col


def forward_column(term: Term, theta_c: np.ndarray, t: np.ndarray) -> np.ndarray:
    """e^{iφ(t)}, times x̃(t) for a slope term, at the given samples."""
    e = np.exp(1j * term.phase(theta_c, t))
    m = term.modulation(t)
    if m is not None:  # a line whose amplitude follows a load: e^{iφ}·x̃(t)
        e *= m
    return e


@dataclass(frozen=True)
class Data:
    """The samples a search fits: complex displacement, carrier angle, time.

    ``columns`` caches the terms' sampled columns at these samples; data with
    the same times and angles (:meth:`with_w`) share it.
    """

    w: np.ndarray
    theta_c: np.ndarray
    t: np.ndarray
    columns: ColumnCache = field(default_factory=ColumnCache, compare=False, repr=False)

    def column(self, term: Term) -> np.ndarray:
        """The forward column of ``term`` at every sample: cached, or computed past the budget."""
        col = self.columns.get(term, self.theta_c, self.t)
        return forward_column(term, self.theta_c, self.t) if col is None else col

    def with_w(self, w: np.ndarray) -> Data:
        """Other displacements at the same samples (the column cache shared)."""
        return Data(w=w, theta_c=self.theta_c, t=self.t, columns=self.columns)

    def design(
        self,
        terms: Sequence[Term],
        rows: slice = slice(None),
        *,
        drift: int = 0,
        cache: bool = True,
    ) -> np.ndarray:
        """:func:`design` at ``rows`` (then ``drift`` Legendre columns), from the cache.

        ``cache=False`` computes the columns without keeping them (trial terms).
        """
        start, stop, _ = rows.indices(self.n)
        theta, t = self.theta_c[start:stop], self.t[start:stop]
        phi = np.empty((stop - start, 1 + 2 * len(terms) + drift), complex, order="F")
        phi[:, 0] = 1.0
        for k, term in enumerate(terms):
            col = self.columns.get(term, self.theta_c, self.t) if cache else None
            phi[:, 1 + 2 * k] = forward_column(term, theta, t) if col is None else col[start:stop]
            np.conjugate(phi[:, 1 + 2 * k], out=phi[:, 2 + 2 * k])
        if drift:
            phi[:, 1 + 2 * len(terms) :] = drift_basis(t, drift, self.span)
        return phi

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


def design(terms: Sequence[Term], theta_c: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Design matrix (n, 1 + 2·len(terms)) for the given samples (nothing cached)."""
    # column-major: every column below is written whole, and contiguously
    phi = np.empty((theta_c.size, 1 + 2 * len(terms)), complex, order="F")
    phi[:, 0] = 1.0
    for k, term in enumerate(terms):
        phi[:, 1 + 2 * k] = forward_column(term, theta_c, t)
        np.conjugate(phi[:, 1 + 2 * k], out=phi[:, 2 + 2 * k])
    return phi
