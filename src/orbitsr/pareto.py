"""The Pareto front (complexity against loss) and model selection.

Models from any backend become :class:`Equation` rows. Complexity is PySR's
node count of one channel's expression (the z and y expressions have the same
shape); loss is the mean squared error per channel (PySR's default L2 loss),
m². The front keeps, for each complexity, the best model, and drops any model
that a simpler one beats. Two selections are offered: PySR's "best" (the
highest score −Δlog(loss)/Δcomplexity among models within 1.5× the lowest
loss) and the paper's rule (the simplest model with R² ≥ 0.97).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np
import pandas as pd
import sympy as sp

from orbitsr.kinematics import Kinematics
from orbitsr.library.base import Term
from orbitsr.search.base import Candidate
from orbitsr.search.linear import Fit

__all__ = ["Equation", "ParetoFront", "channel_terms", "complexity", "sympy_channels"]

PAPER_R2 = 0.97


def complexity(terms: Iterable[Term]) -> int:
    """PySR node count of ``c + Σ c*cos(angle + c)``: 1, plus each term and its ``+``."""
    return 1 + sum(t.nodes + 1 for t in terms)


def channel_terms(fwd: complex, bwd: complex) -> tuple[float, float, float, float]:
    """(A_z, φ_z, A_y, φ_y) with z = A_z cos(φ + φ_z), y = A_y sin(φ + φ_y)."""
    zc = fwd + np.conj(bwd)
    yc = fwd - np.conj(bwd)
    return abs(zc), float(np.angle(zc)), abs(yc), float(np.angle(yc))


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def _plus(phase: float) -> str:
    return f"- {_fmt(-phase)}" if phase < 0 else f"+ {_fmt(phase)}"


def expression(model: Fit) -> tuple[str, str]:
    """Readable z and y expressions of ``model``, e.g. ``4.4e-05*cos(theta_C - 1.57)``."""
    c0 = model.coef[0]
    z, y = [_fmt(c0.real)], [_fmt(c0.imag)]
    for k, term in enumerate(model.terms):
        az, pz, ay, py = channel_terms(*model.phasor(k))
        f = "" if term.covariate is None else f"d_{term.covariate}*"
        z.append(f"{_fmt(az)}*{f}cos({term.name} {_plus(pz)})")
        y.append(f"{_fmt(ay)}*{f}sin({term.name} {_plus(py)})")
    return " + ".join(z), " + ".join(y)


def sympy_channels(model: Fit, kin: Kinematics) -> tuple[sp.Expr, sp.Expr]:
    """The model's z and y as sympy expressions of the kinematic angle symbols."""
    c0 = model.coef[0]
    z: sp.Expr = sp.Float(c0.real)
    y: sp.Expr = sp.Float(c0.imag)
    for k, term in enumerate(model.terms):
        az, pz, ay, py = channel_terms(*model.phasor(k))
        angle = term.sympy_angle(kin)
        # d_torque = (torque(t) − mean)/mean for a line that follows the load
        f = sp.Integer(1) if term.covariate is None else sp.Symbol(f"d_{term.covariate}")
        z += sp.Float(az) * f * sp.cos(angle + sp.Float(pz))
        y += sp.Float(ay) * f * sp.sin(angle + sp.Float(py))
    return z, y


def r2_of(model: Fit, tss: float) -> float:
    """Joint R² of both channels."""
    return 1.0 - model.rss / tss if tss > 0 else float("nan")


@dataclass(frozen=True)
class Equation:
    """One model on the front."""

    model: Fit
    complexity: int
    loss: float
    r2: float
    score: float = 0.0
    expressions: tuple[str, str] | None = None
    sympy: tuple[sp.Expr, sp.Expr] | None = None

    @property
    def components(self) -> list[str]:
        return [t.component for t in self.model.terms]


def _as_candidate(m: Fit | Candidate) -> Candidate:
    return m if isinstance(m, Candidate) else Candidate(fit=m)


class ParetoFront:
    """Non-dominated models, simplest first.

    Parameters
    ----------
    models : iterable of Fit or Candidate
        A candidate's own complexity, loss and expressions are kept; a bare
        Fit's are computed (PySR's node count, MSE per channel).
    kin : Kinematics
    tss : float
        Total sum of squares of both channels about their means (for R²).
    """

    def __init__(self, models: Iterable[Fit | Candidate], kin: Kinematics, tss: float) -> None:
        self.kin = kin
        self.tss = tss
        best: dict[int, tuple[float, Candidate]] = {}
        for m in map(_as_candidate, models):
            c = complexity(m.fit.terms) if m.complexity is None else m.complexity
            loss = m.fit.rss / (2 * m.fit.n) if m.loss is None else m.loss
            if c not in best or loss < best[c][0]:
                best[c] = (loss, m)
        rows: list[Equation] = []
        for c in sorted(best):
            loss, m = best[c]
            if rows and loss >= rows[-1].loss:
                continue  # a simpler model does at least as well
            score = 0.0
            if rows:
                prev = rows[-1]
                score = -(math.log(max(loss, 1e-300)) - math.log(max(prev.loss, 1e-300))) / (
                    c - prev.complexity
                )
            rows.append(Equation(m.fit, c, loss, r2_of(m.fit, tss), score, m.expressions, m.sympy))
        self.equations = rows

    def __len__(self) -> int:
        return len(self.equations)

    def __iter__(self) -> Iterator[Equation]:
        return iter(self.equations)

    def best(self) -> Equation:
        """PySR's ``model_selection="best"``."""
        lowest = min(e.loss for e in self.equations)
        eligible = [e for e in self.equations if e.loss <= 1.5 * lowest]
        return max(eligible, key=lambda e: e.score)

    def simplest_above(self, r2: float = PAPER_R2) -> Equation | None:
        """The simplest model with R² ≥ ``r2`` (the paper's rule), or None."""
        for e in self.equations:
            if e.r2 >= r2:
                return e
        return None

    def expressions(self, e: Equation) -> tuple[str, str]:
        """The z and y expressions of a front member (the backend's own if it gave them)."""
        return e.expressions if e.expressions is not None else expression(e.model)

    def to_frame(self) -> pd.DataFrame:
        """The front as a DataFrame shaped like PySR's ``equations_``."""
        rows = []
        for e in self.equations:
            z, y = self.expressions(e)
            sz, sy = e.sympy if e.sympy is not None else sympy_channels(e.model, self.kin)
            rows.append(
                {
                    "complexity": e.complexity,
                    "loss": e.loss,
                    "score": e.score,
                    "r2": e.r2,
                    "equation": z,
                    "equation_y": y,
                    "sympy_format": sz,
                    "sympy_format_y": sy,
                    "components": e.components,
                    "n_terms": len(e.model.terms),
                }
            )
        return pd.DataFrame(rows)
