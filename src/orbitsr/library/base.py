"""Regressor terms and the library interface.

Every kinematic source of a planetary stage turns at a fixed ratio to the
carrier, so every kinematic regressor is one *order* q (cycles per carrier
revolution) and the sun's complex displacement w = z + i·y is modelled as

    w(t) = c₀ + Σ_k F_k e^{+i q_k θ_C(t)} + B_k e^{-i q_k θ_C(t)}

(forward and backward whirl of each term). Per channel this is
z = Σ A cos(q θ_C + φ) and y = Σ A' sin(q θ_C + φ'), which is both of the
paper's Y/Z conventions: Eqs. 4-5 are forward circles, Eqs. 1-2 backward ones.
A term that no kinematic source explains runs at a fixed frequency instead
(``Term.fixed_hz``).
"""

from __future__ import annotations

import abc
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import sympy as sp

from orbitsr.kinematics import Kinematics

__all__ = ["RegressorLibrary", "Term", "TermLibrary"]


@dataclass(frozen=True)
class Term:
    """One regressor: a whirl at order ``order`` (or a fixed frequency).

    Attributes
    ----------
    name : str
        Readable angle, e.g. ``2*theta_S`` or ``theta_mesh - theta_C``.
    component : str
        Label in results (``carrier_1p``, ``sun_2p``, ``unexplained``, ...).
    parts : tuple of (str, int)
        The angle as integer multiples of kinematic angles, e.g.
        ``(("mesh", 1), ("carrier", -1))``; empty for a fixed frequency.
    order : float
        Cycles per carrier revolution (> 0) for kinematic terms.
    fixed_hz : float or None
        Frequency of a term that is not locked to the shaft.
    """

    name: str
    component: str
    parts: tuple[tuple[str, int], ...]
    order: float
    fixed_hz: float | None = None

    @property
    def nodes(self) -> int:
        """PySR's node count of ``c*cos(<angle> + c)`` for this term, in one channel.

        ``c*cos(x + c)`` is 6 nodes; every further angle adds 2 (``+ x``), an
        integer multiple other than ±1 adds 2 (``k*x``); a fixed frequency is
        ``c*cos(c*t + c)``, 8 nodes.
        """
        if self.fixed_hz is not None or not self.parts:
            return 8
        n = 4 + 2 * len(self.parts)
        n += sum(2 for _, k in self.parts if abs(k) != 1)
        return n

    def frequency_hz(self, kin: Kinematics) -> float:
        """Mean frequency of the term in ``kin``'s run."""
        if self.fixed_hz is not None:
            return self.fixed_hz
        return self.order * abs(kin.carrier_hz)

    def phase(self, theta_c: np.ndarray, t: np.ndarray) -> np.ndarray:
        """The term's angle at every sample (0 at t = 0), rad."""
        if self.fixed_hz is not None:
            return 2.0 * np.pi * self.fixed_hz * t
        return self.order * theta_c

    def sympy_angle(self, kin: Kinematics) -> sp.Expr:
        """The angle as a sympy expression of the kinematic angle symbols."""
        if self.fixed_hz is not None:
            return sp.Float(2 * np.pi * self.fixed_hz) * sp.Symbol("t")
        expr: sp.Expr = sp.Integer(0)
        for source, k in self.parts:
            expr += k * sp.Symbol(kin.source(source).symbol)
        return expr


def _key(term: Term) -> tuple[str, float]:
    if term.fixed_hz is not None:
        return ("hz", round(term.fixed_hz, 9))
    return ("order", round(term.order, 9))


class RegressorLibrary(abc.ABC):
    """Makes the candidate terms for a run (pysindy's feature-library shape)."""

    @abc.abstractmethod
    def terms(self, kin: Kinematics) -> list[Term]:
        """Candidate terms for a run with kinematics ``kin``, in priority order."""

    def __add__(self, other: RegressorLibrary) -> RegressorLibrary:
        return ConcatLibrary([self, other])


class ConcatLibrary(RegressorLibrary):
    """Terms of several libraries; a term whose order repeats an earlier one is dropped."""

    def __init__(self, libraries: Iterable[RegressorLibrary]) -> None:
        self.libraries = list(libraries)

    def terms(self, kin: Kinematics) -> list[Term]:
        return dedupe(t for lib in self.libraries for t in lib.terms(kin))


class TermLibrary(RegressorLibrary):
    """A fixed list of terms, e.g. the user's own (see :func:`term`)."""

    def __init__(self, terms: Iterable[Term]) -> None:
        self.fixed = list(terms)

    def terms(self, kin: Kinematics) -> list[Term]:
        return dedupe(self.fixed)


def dedupe(terms: Iterable[Term]) -> list[Term]:
    """Drop terms with the same order (or fixed frequency) as an earlier term."""
    seen: set[tuple[str, float]] = set()
    out = []
    for t in terms:
        key = _key(t)
        if key not in seen:
            seen.add(key)
            out.append(t)
    return out
