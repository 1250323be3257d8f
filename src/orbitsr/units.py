"""Units the run-file contract allows, and their conversion to SI.

The contract lists, per dataset, the SI unit (the default when a dataset has no
``units`` attribute) and a few alternatives. Everything else is refused: a
silent wrong factor of 1000 in a displacement is worse than an error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from orbitsr.exceptions import did_you_mean

__all__ = ["QUANTITIES", "Quantity", "to_si"]


@dataclass(frozen=True)
class Quantity:
    """A physical quantity: its SI unit and the accepted spellings with factors.

    ``factors[name]`` multiplies a value in unit ``name`` to give SI. A factor
    of None means the unit is accepted but cannot be converted (strain gauges
    read in microstrain stay in microstrain).
    """

    name: str
    si: str
    default: str
    factors: dict[str, float | None]

    def factor(self, unit: str | None) -> float | None:
        """Factor to SI of ``unit`` (None = the contract's default unit)."""
        return self.factors[self.default if unit is None else unit]

    def check(self, unit: str | None) -> str | None:
        """Return an error text if ``unit`` is not accepted, else None."""
        if unit is None or unit in self.factors:
            return None
        listed = ", ".join(f"'{u}'" for u in self.factors)
        return (
            f"has units '{unit}': a {self.name} must be in one of {listed}."
            # "µm" is the usual spelling of the contract's ASCII "um"
            + did_you_mean(unit.replace("µ", "u").replace("μ", "u"), self.factors)
        )


_NM = {"N·m": 1.0, "N*m": 1.0, "N.m": 1.0, "Nm": 1.0, "N m": 1.0, "kN·m": 1e3}

QUANTITIES: dict[str, Quantity] = {
    "length": Quantity("length", "m", "m", {"m": 1.0, "um": 1e-6, "mm": 1e-3}),
    "angular_speed": Quantity(
        "speed",
        "rad/s",
        "rpm",
        {"rpm": 2.0 * math.pi / 60.0, "rad/s": 1.0, "Hz": 2.0 * math.pi},
    ),
    "time": Quantity("time", "s", "s", {"s": 1.0}),
    "moment": Quantity("moment", "N·m", "N·m", dict(_NM)),
    "bearing_load": Quantity("bearing load", "N", "N", {"N": 1.0, "kN": 1e3, "microstrain": None}),
}


def to_si(quantity: str, unit: str | None) -> tuple[float | None, str]:
    """Return (factor, unit of the converted values) for ``unit`` of ``quantity``.

    The unit must already have passed :meth:`Quantity.check`.
    """
    q = QUANTITIES[quantity]
    factor = q.factor(unit)
    return factor, (q.si if factor is not None else (unit or q.default))
