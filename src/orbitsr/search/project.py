"""Free-form fronts (PySR, Operon) into orbitsr's whirl basis.

A genetic-programming engine writes 2ω_C as ``sin(θ_C)·sin(θ_C + c)``, or
rescales one angle to stand for another frequency, so what it found is judged
by what its expression *does*: evaluated on the run, each channel's prediction
is projected onto the kinematic library by least squares, and the terms it
projects onto (above a floor) are the model's components, refitted on the data.
The engine's own complexity, loss and expression are kept for the front.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
import sympy as sp

from orbitsr.exceptions import OrbitsrError
from orbitsr.kinematics import Kinematics
from orbitsr.library.base import Term
from orbitsr.search.base import Candidate, SearchOutcome, SearchProblem
from orbitsr.search.linear import Data, Gram

__all__ = [
    "ChannelModel",
    "feature_matrix",
    "from_equations_table",
    "outcome_from_channels",
    "pysr_best",
]

# a projected term counts if it reaches this share of the largest one
RELATIVE_FLOOR = 0.01
ABSOLUTE_FLOOR_M = 5e-8


@dataclass(frozen=True)
class ChannelModel:
    """One channel's expression on an engine's front."""

    complexity: int
    loss: float
    expression: str
    sympy: sp.Expr | None
    predict: Callable[[], np.ndarray]


def feature_matrix(kin: Kinematics, data: Data) -> tuple[list[str], np.ndarray]:
    """The kinematic angles at the data's samples: the engines' input variables."""
    names, cols = [], []
    for src in kin.sources.values():
        names.append(src.symbol)
        cols.append(src.ratio * data.theta_c)
    # writable and Fortran-ordered: pyoperon fails on read-only arrays
    return names, np.array(np.stack(cols, axis=1), order="F", copy=True)


def _lambdify(expr: sp.Expr, names: Sequence[str], x: np.ndarray) -> Callable[[], np.ndarray]:
    symbols = [sp.Symbol(n) for n in names]
    unknown = expr.free_symbols - set(symbols)
    if unknown:
        raise OrbitsrError(
            f"expression {expr} uses {sorted(map(str, unknown))}: expected only {', '.join(names)}"
        )
    f = sp.lambdify(symbols, expr, "numpy")

    def predict() -> np.ndarray:
        return np.broadcast_to(np.asarray(f(*x.T), dtype=float), (x.shape[0],)).copy()

    return predict


def from_equations_table(
    table: pd.DataFrame, names: Sequence[str], x: np.ndarray
) -> list[ChannelModel]:
    """A PySR-style ``equations_`` table (complexity, loss, equation, sympy_format) to models.

    Needs no PySR: ``sympy_format`` (or, if absent, the ``equation`` string
    parsed by sympy) is evaluated on the feature matrix ``x``.
    """
    required = {"complexity", "loss", "equation"}
    missing = required - set(table.columns)
    if missing:
        raise OrbitsrError(
            f"equations table lacks column(s) {sorted(missing)}; PySR's equations_ has "
            "complexity, loss, equation, score and sympy_format"
        )
    out = []
    local = {n: sp.Symbol(n) for n in names}
    for row in table.itertuples(index=False):
        expr = getattr(row, "sympy_format", None)
        if expr is None or (isinstance(expr, float) and np.isnan(expr)):
            expr = sp.sympify(str(row.equation), locals=local)
        elif not isinstance(expr, sp.Basic):
            expr = sp.sympify(str(expr), locals=local)
        out.append(
            ChannelModel(
                complexity=int(row.complexity),
                loss=float(row.loss),
                expression=str(row.equation),
                sympy=expr,
                predict=_lambdify(expr, names, x),
            )
        )
    return out


def _pairs(
    z: list[ChannelModel], y: list[ChannelModel]
) -> list[tuple[ChannelModel, ChannelModel]]:
    """For every complexity on either front, the best z and y models no more complex."""
    levels = sorted({m.complexity for m in z} | {m.complexity for m in y})
    out = []
    for c in levels:
        zs = [m for m in z if m.complexity <= c]
        ys = [m for m in y if m.complexity <= c]
        if zs and ys:
            out.append((min(zs, key=lambda m: m.loss), min(ys, key=lambda m: m.loss)))
    return out


def _project(data: Data, gram: Gram, terms: Sequence[Term], w_pred: np.ndarray) -> list[int]:
    """Indices of the library terms the prediction projects onto."""
    pred = data.with_w(w_pred)
    g = Gram(pred, terms)
    coef = g.fit(range(len(terms))).coef
    amps = np.maximum(np.abs(coef[1::2]), np.abs(coef[2::2]))
    if amps.size == 0:
        return []
    floor = max(ABSOLUTE_FLOOR_M, RELATIVE_FLOOR * float(amps.max()))
    return [j for j in range(len(terms)) if amps[j] >= floor]


def pysr_best(candidates: Sequence[Candidate]) -> Candidate:
    """PySR's "best": highest score among models within 1.5× the lowest loss."""
    front = sorted(candidates, key=lambda c: c.complexity or 0)
    lowest = min(c.loss or 0.0 for c in front)
    best, best_score = front[0], -np.inf
    for prev, cur in itertools.pairwise(front):
        if (cur.loss or 0.0) > 1.5 * lowest:
            continue
        dc = max((cur.complexity or 0) - (prev.complexity or 0), 1)
        score = (
            -(np.log(max(cur.loss or 1e-300, 1e-300)) - np.log(max(prev.loss or 1e-300, 1e-300)))
            / dc
        )
        if score > best_score:
            best, best_score = cur, score
    if best_score == -np.inf:
        best = min(front, key=lambda c: c.loss or 0.0)
    return best


def outcome_from_channels(
    problem: SearchProblem, z: list[ChannelModel], y: list[ChannelModel], engine: str
) -> SearchOutcome:
    """Pair the channel fronts, project each pair, select PySR's "best"."""
    if not z or not y:
        raise OrbitsrError(f"engine '{engine}' returned an empty Pareto front")
    data, terms = problem.data, list(problem.terms)
    gram = Gram(data, terms)
    candidates = []
    for mz, my in _pairs(z, y):
        w_pred = mz.predict() + 1j * my.predict()
        if not np.all(np.isfinite(w_pred)):
            continue
        present = _project(data, gram, terms, w_pred)
        sympy_pair = None if mz.sympy is None or my.sympy is None else (mz.sympy, my.sympy)
        candidates.append(
            Candidate(
                fit=gram.fit(present),
                complexity=max(mz.complexity, my.complexity),
                loss=(mz.loss + my.loss) / 2,
                expressions=(mz.expression, my.expression),
                sympy=sympy_pair,
            )
        )
    if not candidates:
        raise OrbitsrError(
            f"engine '{engine}': no expression on its front evaluates to finite values"
        )
    selected = pysr_best(candidates).fit
    dof = max(data.n - selected.coef.size, 1)
    return SearchOutcome(
        models=list(candidates),
        selected=selected,
        noise_var=selected.rss / dof,
        notes=[f"{engine}: terms are the kinematic lines its expressions project onto"],
    )
