"""A dynamic, nonlinear, lumped-parameter model of the planetary stage.

In the line of Lin & Parker (1999): carrier, ring, sun and every planet each
translate and turn in the carrier frame; the meshes have time-varying
stiffness (single and double tooth contact from the contact ratio, phased
between planets by the geometry) and lose contact across the backlash; the
planet bearings have radial clearance; the floating sun sits on its spline
(a radial support with a stop at the float clearance); gravity pulls on every
body; the main-shaft moments (rotor weight, non-torque load, the gear
coupling's friction and contact-pattern reaction) move the carrier against
the ring through one structural mode. It is integrated in time (Newmark
average acceleration with Newton on the contacts, numba) and writes the same
run-file contract as the quasi-static model.

Use it as ``orbitsr.sim.simulate(case, fidelity="dynamic")`` or
``orbitsr synth CASE --fidelity dynamic``; ``docs/simulator.md`` ("Dynamic
model") has its equations and parameters. Importing this package does not
import numba; the first run does.
"""

from orbitsr.sim.dynamic.assemble import MECHANISMS
from orbitsr.sim.dynamic.params import DynamicSpec
from orbitsr.sim.dynamic.simulate import respond, simulate

__all__ = ["MECHANISMS", "DynamicSpec", "respond", "simulate"]
