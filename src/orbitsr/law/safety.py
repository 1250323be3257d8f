"""Where a law holds: the runs' span, and what the law does within twice it.

A law is supported on the span of its runs (each variable from its smallest
to its largest value). It is checked on twice that span, centred on it: a
law with a pole there (a denominator that changes sign or reaches zero), or
an edge of its domain (a square root of a negative), would predict nonsense
at a load a user may well ask about, so it is never selected; an amplitude
law that goes negative there is flagged. A variable of one sign in every
run (torque, speed) is not checked across zero: the other sign is another
machine state, not an extrapolation of these runs.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from orbitsr.law.forms import Tree, evaluate
from orbitsr.law.names import UNITS, _number, symbol

__all__ = ["CHECK_FACTOR", "check_box", "check_grid", "negative_at", "singularity"]

CHECK_FACTOR = 2.0  # the span a law is checked on, in multiples of the runs' span
_POINTS = {1: 1601, 2: 121, 3: 31, 4: 13}
_NEAR_ZERO = 1e-3  # |denominator| this small against its smallest at the runs: a pole
_BLOW_UP = 1e3  # |law| this much larger than at the runs: a pole between grid points


def check_box(x: np.ndarray) -> np.ndarray:
    """(V, 2): each variable's checked interval, twice the span about its centre,
    not crossing zero where the runs never do."""
    lo, hi = x.min(axis=0), x.max(axis=0)
    half = CHECK_FACTOR * (hi - lo) / 2
    mid = (lo + hi) / 2
    a, b = mid - half, mid + half
    a = np.where(lo >= 0, np.maximum(a, 0.0), a)
    b = np.where(hi <= 0, np.minimum(b, 0.0), b)
    return np.column_stack([a, b])


def check_grid(box: np.ndarray) -> np.ndarray:
    """(N, V) points filling ``box``: a fine line for one variable, a lattice for more."""
    v = box.shape[0]
    k = _POINTS.get(v, 9)
    axes = [np.linspace(lo, hi, k) for lo, hi in box]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.column_stack([m.ravel() for m in mesh])


def _where(point: np.ndarray, names: list[str]) -> str:
    return ", ".join(
        f"{symbol(n)} = {_number(float(v))} {UNITS.get(n, '')}".strip()
        for n, v in zip(names, point, strict=True)
    )


def _denominators(t: Tree) -> list[tuple[str, Tree]]:
    """Every subtree a law divides by (``/`` and the ``inv`` of a term) or takes the
    square root of, with which it is."""
    out: list[tuple[str, Tree]] = []
    if t[0] == "u":
        if t[1] == "inv":
            out.append(("pole", t[2]))
        elif t[1] == "sqrt":
            out.append(("root", t[2]))
        out += _denominators(t[2])
    elif t[0] == "b":
        if t[1] == "/":
            out.append(("pole", t[3]))
        out += _denominators(t[2]) + _denominators(t[3])
    return out


def _zeros(t: Tree) -> list[Tree]:
    """Subtrees whose sign changes show where ``t`` vanishes: ``|g|`` and ``g²`` reach
    zero without changing sign, exactly where ``g`` changes its; a product where
    either factor does; an exponential never."""
    if t[0] == "u" and t[1] in ("abs", "sq", "sqrt"):
        return _zeros(t[2])
    if t[0] == "u" and t[1] == "exp":
        return []
    if t[0] == "b" and t[1] == "*":
        return _zeros(t[2]) + _zeros(t[3])
    if t[0] == "c":
        return []
    return [t]


def singularity(cand: Any, x: np.ndarray, grid: np.ndarray, names: list[str]) -> str | None:
    """Why ``cand`` cannot be extrapolated over ``grid`` (a pole, a domain edge, a
    value that is not finite), naming where; None if it can."""
    fitted = getattr(cand, "fitted", None)
    if fitted is not None:
        theta = 0.0 if fitted.theta is None else fitted.theta
        terms = list(fitted.form.terms)
        with np.errstate(all="ignore"):
            for h in terms:
                for kind, den in _denominators(h):
                    for sub in [den] if kind == "root" else _zeros(den):
                        at_grid = np.broadcast_to(evaluate(sub, grid, theta), grid.shape[:1])
                        at_runs = np.broadcast_to(evaluate(sub, x, theta), x.shape[:1])
                        bad = _crossing(kind, at_grid, at_runs)
                        if bad is not None:
                            what = "a pole" if kind == "pole" else "the edge of its domain"
                            return f"{what} at {_where(grid[bad], names)}"
    with np.errstate(all="ignore"):
        pred = np.asarray(cand.predict(grid), float)
        runs = np.asarray(cand.predict(x), float)
    if not np.isfinite(pred).all():
        i = int(np.flatnonzero(~np.isfinite(pred))[0])
        return f"no finite value at {_where(grid[i], names)}"
    scale = max(float(np.max(np.abs(runs))), 1e-12)
    if np.max(np.abs(pred)) > _BLOW_UP * scale:
        i = int(np.argmax(np.abs(pred)))
        ratio = float(np.max(np.abs(pred))) / scale
        return f"a pole near {_where(grid[i], names)} (|law| {ratio:.0f}× its value at the runs)"
    return None


def _crossing(kind: str, at_grid: np.ndarray, at_runs: np.ndarray) -> int | None:
    """Index of a grid point where the denominator (or root argument) vanishes or
    changes sign, None if it keeps the sign it has at the runs, clear of zero."""
    ref = at_runs[np.isfinite(at_runs)]
    if ref.size == 0:
        return None
    sign = np.sign(np.median(ref))
    if kind == "root":
        below = np.flatnonzero(~(at_grid >= 0))
        return int(below[0]) if below.size else None
    flipped = np.flatnonzero(~(np.sign(at_grid) == sign))
    if flipped.size:
        return (
            int(flipped[np.argmin(np.abs(at_grid[flipped]))])
            if np.isfinite(at_grid[flipped]).any()
            else int(flipped[0])
        )
    small = np.min(np.abs(ref))
    near = np.abs(at_grid) < _NEAR_ZERO * small
    return int(np.argmin(np.abs(at_grid))) if near.any() else None


def negative_at(cand: Any, grid: np.ndarray, names: list[str]) -> str | None:
    """Where an amplitude law goes below zero on ``grid`` (it cannot be an amplitude
    there), or None."""
    with np.errstate(all="ignore"):
        pred = np.asarray(cand.predict(grid), float)
    neg = np.flatnonzero(pred < 0)
    if neg.size == 0:
        return None
    i = int(neg[np.argmin(pred[neg])])
    return f"it goes negative ({pred[i] * 1e6:.3g} µm at {_where(grid[i], names)})"
