"""A physics simulator of a floating-sun planetary stage (``orbitsr synth``).

The runs it writes come from one of two physics models, never from the
paper's Eqs. 4-5, so rediscovering those equations from them is a real test:
the quasi-static model of the stage's load paths (:mod:`orbitsr.sim.stage`,
the default) or the nonlinear lumped-parameter dynamic model
(:mod:`orbitsr.sim.dynamic`, ``simulate(case, fidelity="dynamic")``).
``docs/simulator.md`` has the equations of both.

Examples
--------
>>> from orbitsr import sim
>>> result = sim.simulate(sim.load_case("grc-rated"), seconds=10)
>>> result.run.n_samples
1000
"""

from orbitsr.sim.cases import CaseError, list_cases, load_case
from orbitsr.sim.model import Case, Simulation
from orbitsr.sim.sources import SOURCES, Component, ErrorSource
from orbitsr.sim.synth import MODELS, simulate, synth

__all__ = [
    "MODELS",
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
