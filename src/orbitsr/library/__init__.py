"""Regressor libraries: the candidate terms a search chooses from."""

from orbitsr.library.base import RegressorLibrary, Term, TermLibrary
from orbitsr.library.custom import fixed_frequency_term, term
from orbitsr.library.kinematic import (
    DEFAULT_HARMONICS,
    PAPER_COMPONENTS,
    KinematicLibrary,
    component_label,
    make_term,
)

__all__ = [
    "DEFAULT_HARMONICS",
    "PAPER_COMPONENTS",
    "KinematicLibrary",
    "RegressorLibrary",
    "Term",
    "TermLibrary",
    "component_label",
    "fixed_frequency_term",
    "make_term",
    "term",
]
