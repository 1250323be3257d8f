"""Checks of a discovered model: R², ablation, build-up, and the paper's equations."""

from orbitsr.verify.analytic import PAPER_TERMS, AnalyticCheck, check_analytic, paper_parameters
from orbitsr.verify.metrics import Goodness, TermStats, ablation, buildup, goodness, term_stats

__all__ = [
    "PAPER_TERMS",
    "AnalyticCheck",
    "Goodness",
    "TermStats",
    "ablation",
    "buildup",
    "check_analytic",
    "goodness",
    "paper_parameters",
    "term_stats",
]
