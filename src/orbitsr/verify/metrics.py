"""R² per channel and jointly, term ablation, the incremental build-up, standard errors."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from orbitsr.library.base import Term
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


def goodness(data: Data, model: Fit, res: np.ndarray | None = None) -> Goodness:
    """R² of ``model`` on ``data`` (``res``: its residual there, if already computed)."""
    r = residual(data, model) if res is None else res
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
    forward_se: float  # standard error of |F|, m
    phase_se: float  # standard error of arg F, rad
    backward_phase_se: float
    backward_se: float = math.nan  # standard error of |B|, m


# A term's own noise level replaces the white variance only when the two differ by
# more than the level's scatter allows: a median of ~200 periodogram bins scatters
# by ~10 %, the larger of two whirls' by +6 ± 8 %, so 1.5 is 5 SD away and white
# noise keeps the exact σ/√N (a coloured SE below that is at most 22 % low).
COLOURED = 1.5


def term_stats(
    model: Fit,
    noise_var: float,
    data: Data | None = None,
    level: Callable[[Term], float] | None = None,
) -> list[TermStats]:
    """Phasors and standard errors of every term of ``model``.

    The per-axis SE is :meth:`Fit.phasor_se`'s, split evenly between the
    radial (amplitude) and tangential (phase) parts. Its noise variance is
    ``noise_var`` (white noise: the Cramér–Rao bound σ/√N), or the noise at
    the term's own frequency, ``level(term)``, where the residual is coloured
    (the two differ by more than ``COLOURED``×): a line's SE is then
    sqrt(S(f)/N), the bound for a sinusoid in coloured noise.

    A line whose frequency was estimated (``unexplained``) has a phase at
    the origin that carries the frequency's error too: its phase SE is
    multiplied by sqrt(1 + x̄²/var(x)), x the samples' times (or carrier
    angles, for an order-locked line), 2 for a run starting at 0 (``data``
    gives the samples; without it the factor is left out).
    """
    out = []
    for k, term in enumerate(model.terms):
        f, b = model.phasor(k)
        var = noise_var
        if level is not None and noise_var > 0:
            ratio = level(term) / noise_var
            if not 1 / COLOURED <= ratio <= COLOURED:
                var = noise_var * ratio
        se_f, se_b = model.phasor_se(k, var)
        turn = 1.0 if data is None else _estimated_frequency_factor(term, data)
        out.append(
            TermStats(
                forward=complex(f),
                backward=complex(b),
                forward_se=se_f,
                phase_se=turn * se_f / abs(f) if abs(f) > 0 else float("inf"),
                backward_phase_se=turn * se_b / abs(b) if abs(b) > 0 else float("inf"),
                backward_se=se_b,
            )
        )
    return out


def _estimated_frequency_factor(term: Term, data: Data) -> float:
    """How much an estimated frequency widens the phase at x = 0 (1 for a known one)."""
    if term.component != "unexplained":
        return 1.0
    x = data.t if term.fixed_hz is not None else data.theta_c
    spread = float(np.var(x))
    return math.sqrt(1.0 + float(np.mean(x)) ** 2 / spread) if spread > 0 else 1.0
