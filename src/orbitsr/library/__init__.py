"""Regressor libraries: the candidate terms a search chooses from."""

from orbitsr.library.base import RegressorLibrary, Term, TermLibrary, Whirl, display_name
from orbitsr.library.custom import fixed_frequency_term, term
from orbitsr.library.frames import OFFSET_LABEL, to_probe_frame
from orbitsr.library.kinematic import (
    DEFAULT_HARMONICS,
    MODULATED_SOURCES,
    PAPER_COMPONENTS,
    KinematicLibrary,
    component_label,
    make_term,
    sideband_term,
)
from orbitsr.library.modulation import as_sideband, modulation, term_labels

__all__ = [
    "DEFAULT_HARMONICS",
    "MODULATED_SOURCES",
    "OFFSET_LABEL",
    "PAPER_COMPONENTS",
    "KinematicLibrary",
    "RegressorLibrary",
    "Term",
    "TermLibrary",
    "Whirl",
    "as_sideband",
    "component_label",
    "display_name",
    "fixed_frequency_term",
    "make_term",
    "modulation",
    "sideband_term",
    "term",
    "term_labels",
    "to_probe_frame",
]
