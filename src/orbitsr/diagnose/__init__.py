"""Sim-to-real gap diagnosis: where, which cause, how far the absolute gap shrinks."""

from orbitsr.diagnose.campaign import match_campaign
from orbitsr.diagnose.causes import KINDS, Cause
from orbitsr.diagnose.decompose import OperatingPoint, Pair, operating_point
from orbitsr.diagnose.gap import GAP_SCHEMA, GapResult, gap
from orbitsr.exceptions import GapError

__all__ = [
    "GAP_SCHEMA",
    "KINDS",
    "Cause",
    "GapError",
    "GapResult",
    "OperatingPoint",
    "Pair",
    "gap",
    "match_campaign",
    "operating_point",
]
