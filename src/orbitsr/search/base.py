"""What every search backend takes and returns.

A backend receives a :class:`SearchProblem` (the sun's complex displacement at
the valid samples, the kinematic angles, the candidate terms, a budget and a
seed) and returns a :class:`SearchOutcome`: the models it found, as fits of
terms, from which the shared code builds the Pareto front, selects, checks
against the paper's equations and reports. Complexity is PySR's node count for
every backend (see :attr:`orbitsr.library.base.Term.nodes`).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field

import sympy as sp

from orbitsr.engines import Availability
from orbitsr.kinematics import Kinematics
from orbitsr.library.base import Term
from orbitsr.search.linear import Data, Fit, Gram

__all__ = ["Availability", "Candidate", "SearchBackend", "SearchOutcome", "SearchProblem"]


@dataclass(frozen=True)
class SearchProblem:
    """The inputs every backend gets."""

    data: Data
    kin: Kinematics
    terms: tuple[Term, ...]
    max_terms: int = 10
    seed: int = 0
    time_budget_s: float | None = None


@dataclass(frozen=True)
class Candidate:
    """One model a backend found.

    ``fit`` is the model in orbitsr's whirl basis (for a free-form engine, the
    kinematic terms its expression projects onto, refitted by least squares);
    ``complexity``, ``loss`` and ``expressions`` are the backend's own when it
    has them (None: computed from ``fit``).
    """

    fit: Fit
    complexity: int | None = None
    loss: float | None = None
    expressions: tuple[str, str] | None = None
    sympy: tuple[sp.Expr, sp.Expr] | None = None


@dataclass
class SearchOutcome:
    """The models a backend found and the one it selects.

    Attributes
    ----------
    models : list of Fit or Candidate
        Candidate models (any number, any order); the Pareto front is built
        from them.
    selected : Fit
        The model the backend decided on (the terms it judges present), in
        the whirl basis.
    noise_var : float
        Estimated E|n|² of the residual per sample (complex), m².
    notes : list of str
        What the backend wants the user to know (dropped candidates, ...).
    gram : Gram, optional
        The Gram matrix ``selected`` was fitted from (over its terms or more,
        with its drift columns), if the backend built one: the steps after the
        search reuse it instead of passing over the data again.
    """

    models: list[Fit | Candidate]
    selected: Fit
    noise_var: float
    notes: list[str] = field(default_factory=list)
    gram: Gram | None = None


class SearchBackend(abc.ABC):
    """A symbolic-regression engine behind the common interface."""

    name: str = ""
    description: str = ""
    deterministic: bool = True

    @classmethod
    def availability(cls) -> Availability:
        """Whether this backend can run on this machine (fast, never downloads)."""
        return Availability(True)

    @abc.abstractmethod
    def search(self, problem: SearchProblem) -> SearchOutcome:
        """Find models of ``problem``'s data."""
