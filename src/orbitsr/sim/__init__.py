"""A physics simulator of a floating-sun planetary stage (``orbitsr synth``).

The runs it writes come from a quasi-static model of the stage's load paths
(:mod:`orbitsr.sim.stage`), not from the paper's Eqs. 4-5, so rediscovering
those equations from them is a real test. ``docs/simulator.md`` has the
equations and their small-error limit.

Examples
--------
>>> from orbitsr import sim
>>> result = sim.simulate(sim.load_case("grc-rated"), seconds=10)
>>> result.run.n_samples
1000
"""

from orbitsr.sim.cases import CaseError, list_cases, load_case
from orbitsr.sim.model import Case, Simulation, simulate
from orbitsr.sim.sources import SOURCES, Component, ErrorSource
from orbitsr.sim.synth import synth

__all__ = [
    "SOURCES",
    "Case",
    "CaseError",
    "Component",
    "ErrorSource",
    "Simulation",
    "list_cases",
    "load_case",
    "simulate",
    "synth",
]
