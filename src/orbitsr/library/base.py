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

Each of a term's two columns carries one physical whirl (:class:`Whirl`). In
the carrier frame both are the same source; for housing-fixed probes the
forward whirl of order q shows at q + 1 and the backward one at q − 1, so one
column pair can hold the whirls of two sources (``docs/kinematics.md``).
A term's :meth:`Term.frequency_hz` is where it is *seen*: a line above
Nyquist is seen at its alias, and :meth:`Term.true_hz` is its physical
frequency.
"""

from __future__ import annotations

import abc
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from orbitsr.kinematics import Kinematics, alias_hz

__all__ = ["RegressorLibrary", "Term", "TermLibrary", "Whirl", "display_name"]


@dataclass(frozen=True)
class Whirl:
    """The physical whirl one column of a term carries.

    Attributes
    ----------
    label : str
        Source label (``sun_2p``, ``mesh_sideband``, ...).
    carrier_order : float
        Its order in the carrier frame (0 for a carrier-fixed offset).
    direction : int
        +1 forward, -1 backward, in the carrier frame.
    parent : str or None
        For a modulation sideband, the label of the line it modulates.
    sideband_order : int
        k of a ±k·1p sideband (0 otherwise).
    """

    label: str
    carrier_order: float
    direction: int
    parent: str | None = None
    sideband_order: int = 0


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
    parent : str or None
        For a modulation sideband (``component`` = ``<parent>_sideband``),
        the line it modulates.
    sideband_order : int
        k of a ±k·1p sideband, signed (0 otherwise).
    whirls : (Whirl or None, Whirl or None) or None
        What the forward and backward columns carry when they are not both
        this term's own source (housing-fixed probes); None marks a column
        no kinematic source predicts.
    covariate : str or None
        For a line whose amplitude follows a load within the run, the load
        (``torque``, ``speed``): the columns are e^{±iφ}·x̃(t) with
        x̃ = (x − x̄)/x̄, so the phasor is the line's change per relative change
        of the load (:mod:`orbitsr.library.covariate`).
    envelope : (times, values) or None
        x̃ sampled on the run's time base (not compared: it belongs to the run).
    covariate_mean : float or None
        x̄ in SI units (N·m, rad/s): a slope per unit is the phasor / x̄.
    """

    name: str
    component: str
    parts: tuple[tuple[str, int], ...]
    order: float
    fixed_hz: float | None = None
    parent: str | None = None
    sideband_order: int = 0
    whirls: tuple[Whirl | None, Whirl | None] | None = None
    covariate: str | None = None
    envelope: tuple[np.ndarray, np.ndarray] | None = field(
        default=None, compare=False, hash=False, repr=False
    )
    covariate_mean: float | None = field(default=None, compare=False, hash=False)

    def modulation(self, t: np.ndarray) -> np.ndarray | None:
        """x̃(t) of a covariate term at times ``t`` (None for a plain line)."""
        if self.envelope is None:
            return None
        times, values = self.envelope
        return np.interp(t, times, values)

    def whirl(self, column: int) -> Whirl | None:
        """The whirl the forward (0) or backward (1) column carries."""
        if self.whirls is not None:
            return self.whirls[column]
        return Whirl(self.component, self.order, 1 - 2 * column, self.parent, self.sideband_order)

    @property
    def nodes(self) -> int:
        """PySR's node count of ``c*cos(<angle> + c)`` for this term, in one channel.

        ``c*cos(x + c)`` is 6 nodes; every further angle adds 2 (``+ x``), an
        integer multiple other than ±1 adds 2 (``k*x``); a fixed frequency is
        ``c*cos(c*t + c)``, 8 nodes.
        """
        extra = 2 if self.covariate is not None else 0  # c*x̃*cos(...): one more factor
        if self.fixed_hz is not None or not self.parts:
            return 8 + extra
        n = 4 + 2 * len(self.parts)
        n += sum(2 for _, k in self.parts if abs(k) != 1)
        return n + extra

    def true_hz(self, kin: Kinematics) -> float:
        """Mean physical frequency of the term in ``kin``'s run."""
        if self.fixed_hz is not None:
            return self.fixed_hz
        return self.order * abs(kin.carrier_hz)

    def frequency_hz(self, kin: Kinematics) -> float:
        """Mean frequency at which the term is seen: its alias if above Nyquist."""
        return alias_hz(self.true_hz(kin), kin.sample_rate_hz)

    def aliased_from_hz(self, kin: Kinematics) -> float | None:
        """The physical frequency of a term seen at an alias, else None."""
        f = self.true_hz(kin)
        return f if f > kin.sample_rate_hz / 2 else None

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


def display_name(term: Term) -> str:
    """A unique readable name: sidebands get their side and order.

    ``mesh_sideband`` at +1p is ``mesh_sideband_plus_1p`` (the gap
    diagnosis' naming), ``sun_2p_sideband`` at -1p ``sun_2p_sideband_minus_1p``.
    """
    k = term.sideband_order
    name = term.component
    if k != 0:
        name = f"{name}_{'plus' if k > 0 else 'minus'}_{abs(k)}p"
    return name if term.covariate is None else f"{name}_x_{term.covariate}"


def _key(term: Term) -> tuple[str, float]:
    kind = "hz" if term.fixed_hz is not None else "order"
    if term.covariate is not None:
        kind += f"*{term.covariate}"  # a line and its slope with a load are two terms
    if term.fixed_hz is not None:
        return (kind, round(term.fixed_hz, 9))
    return (kind, round(term.order, 9))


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
