"""What a candidate cause of a sim-to-real gap is: its columns, its context, its record.

A cause corrects the simulated phasors of every pair the way its physics
would (:mod:`orbitsr.diagnose.causes` has the missing effects,
:mod:`orbitsr.diagnose.nuisance` the angle offsets, gains and spurious lines).
It builds, for each pair, one :class:`Column` per real parameter: the change
of that pair's simulated phasors (K lines × 2 whirls) and load-share
quantities per unit of the parameter.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from orbitsr.diagnose.decompose import Pair

__all__ = ["BWD", "FWD", "KINDS", "SMALL_SHARE", "Builder", "Cause", "Column", "Context"]

# (½)²: a correction under half the model's line amplitude resizes it, and a moment
# the model carries at half the measured amplitude or more is the model's own
SMALL_SHARE = 0.25
KINDS = ("angle_offset", "parameter_error", "missing_effect", "spurious_in_simulation")
FWD, BWD = 0, 1


@dataclass
class Column:
    """The change per unit of one real parameter, in one pair."""

    orbit: np.ndarray  # complex (K, 2)
    load: dict[str, complex] = field(default_factory=dict)


@dataclass
class Context:
    """What the training pairs say, shared by every cause's columns.

    ``measured_present`` / ``simulated_present``: (K, 2) booleans, True where
    any training pair has the line clearly present; ``excess``: lines the
    simulation has well above the measurement (no missing effect acts there);
    ``spurious``: lines the simulation has and the measurement lacks;
    ``torque_ref_kNm``: the first training pair's torque (torque-scaled causes);
    ``load_keys``: load-share quantities every training pair holds.
    """

    measured_present: np.ndarray
    simulated_present: np.ndarray
    excess: np.ndarray
    spurious: np.ndarray
    torque_ref_kNm: float | None
    load_keys: list[str]


# A column builder gets the pair and the simulated phasors after any angle
# offset (U), and returns the columns of its real parameters.
Builder = Callable[[Pair, np.ndarray, Context], list[Column]]


@dataclass
class Cause:
    """One hypothesis (a cause in one parameterisation).

    ``scaling`` says how it carries over to another operating point
    (``constant``, ``non_torque_load``, ``torque``, ``loads``: the runs'
    measured moments, ``simulation``: in proportion to the model's lines).
    """

    effect: str
    kind: str
    variant: str
    description: str
    n_params: int
    param_names: list[str]
    components: list[str]
    scaling: str
    build: Builder
    # nonlinear parameters (angle offset): names, bounds, and U(pair, x)
    nonlinear: list[str] = field(default_factory=list)
    transform: Callable[[Pair, np.ndarray], np.ndarray] | None = None
    gain_column: bool = False
    uses_simulation: bool = False  # its columns follow the (turned) simulated lines
    free_phasor: bool = False  # a free shaft-fixed phasor per line (no fixed direction)
    # the model's own loads hold what the cause adds (a moment the model has, at half
    # the measured size or more): its correction resizes the model, it adds no effect
    resizes_model: bool = False
    # its lines are a moment the gauges show the model's loads lack: the gauges, not
    # the size of the model's line, decide whether it adds an effect or resizes one
    loads_decide: bool = False
    # causes of one group are alternative forms of one response (two effects' names
    # for the sun following the rotor moment at 1p): they never share a model
    group: str = ""

    @property
    def key(self) -> str:
        return f"{self.effect}:{self.variant}"


def mask(pair: Pair, pick: Callable[[tuple[tuple[str, int], ...]], bool]) -> np.ndarray:
    """(K,) booleans: lines whose term parts satisfy ``pick``."""
    return np.array([pick(t.parts) for t in pair.terms])


def is_line(source: str, harmonics: tuple[int, ...]) -> Callable[[tuple], bool]:
    return lambda parts: len(parts) == 1 and parts[0][0] == source and parts[0][1] in harmonics


def mesh(parts: tuple) -> bool:
    return bool(parts) and parts[0] == ("mesh", 1)


def complex_columns(base: np.ndarray, load: dict[str, complex] | None = None) -> list[Column]:
    """Two real parameters (real and imaginary part) of a complex coefficient."""
    load = load or {}
    return [
        Column(base, dict(load)),
        Column(1j * base, {k: 1j * v for k, v in load.items()}),
    ]
