"""R² per channel and jointly, term ablation, the incremental build-up, standard errors."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from orbitsr.search.linear import Data, Fit, Gram, residual

__all__ = ["Goodness", "TermStats", "ablation", "buildup", "goodness", "term_stats"]


@dataclass(frozen=True)
class Goodness:
    """R² of a model: both channels jointly, and each."""

    r2: float
    r2_z: float
    r2_y: float


def _tss(v: np.ndarray) -> float:
    return float(np.sum((v - v.mean()) ** 2))


def total_sum_of_squares(data: Data) -> float:
    """Σ over both channels of the squared deviation from the channel mean."""
    return _tss(data.w.real) + _tss(data.w.imag)


def goodness(data: Data, model: Fit) -> Goodness:
    """R² of ``model`` on ``data``."""
    r = residual(data, model)
    tz, ty = _tss(data.w.real), _tss(data.w.imag)
    sz, sy = float(np.sum(r.real**2)), float(np.sum(r.imag**2))
    joint = 1.0 - (sz + sy) / (tz + ty) if tz + ty > 0 else float("nan")
    return Goodness(
        joint,
        1.0 - sz / tz if tz > 0 else float("nan"),
        1.0 - sy / ty if ty > 0 else float("nan"),
    )


def ablation(data: Data, model: Fit, gram: Gram | None = None) -> list[float]:
    """Drop in joint R² when each term is left out and the rest refitted.

    ``gram``: the Gram matrix of ``model``'s terms on ``data``, if already built.
    """
    tss = total_sum_of_squares(data)
    if tss <= 0:
        return [0.0] * len(model.terms)
    gram = Gram(data, model.terms) if gram is None else gram  # every refit from one pass
    every = range(len(model.terms))
    return [(gram.rss([j for j in every if j != k]) - model.rss) / tss for k in every]


def buildup(data: Data, model: Fit, order: list[int], gram: Gram | None = None) -> list[float]:
    """Joint R² as the terms are added one by one in ``order`` (the paper's Fig. 9)."""
    tss = total_sum_of_squares(data)
    if tss <= 0:
        return [float("nan")] * len(order)
    gram = Gram(data, model.terms) if gram is None else gram
    return [1.0 - gram.rss(order[:k]) / tss for k in range(1, len(order) + 1)]


@dataclass(frozen=True)
class TermStats:
    """Whirl phasors of one term and their standard errors."""

    forward: complex
    backward: complex
    forward_se: float  # standard error of |F| (and of |B|), m
    phase_se: float  # standard error of arg F, rad
    backward_phase_se: float


def term_stats(model: Fit, noise_var: float) -> list[TermStats]:
    """Phasors and standard errors of every term of ``model``.

    The per-axis SE is :meth:`Fit.phasor_se`'s (white noise, the Cramér–Rao
    bound), split evenly between the radial (amplitude) and tangential (phase)
    parts.
    """
    out = []
    for k in range(len(model.terms)):
        f, b = model.phasor(k)
        se_f, se_b = model.phasor_se(k, noise_var)
        out.append(
            TermStats(
                forward=complex(f),
                backward=complex(b),
                forward_se=se_f,
                phase_se=se_f / abs(f) if abs(f) > 0 else float("inf"),
                backward_phase_se=se_b / abs(b) if abs(b) > 0 else float("inf"),
            )
        )
    return out
