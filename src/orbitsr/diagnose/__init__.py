"""Sim-to-real gap diagnosis: where, which unmodelled effect, how far it shrinks."""

from orbitsr.diagnose.effects import EFFECTS, Effect
from orbitsr.diagnose.gap import GAP_SCHEMA, GapResult, gap
from orbitsr.diagnose.pair import GapError, Pair

__all__ = ["EFFECTS", "GAP_SCHEMA", "Effect", "GapError", "GapResult", "Pair", "gap"]
