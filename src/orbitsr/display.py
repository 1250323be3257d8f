"""Numbers for people: SI values written in engineering units with their SE in the same unit.

One place decides how a length, an angle or a ratio is written, so the
terminal and the HTML report agree: ``56.872 ± 0.034 µm``, ``-255.2 ± 0.6
mrad``, ``+9.7 ± 0.4 %``. The unit is chosen for the pair (value and standard
error share it), and the digits so that the SE shows two significant figures:
never ``± 0.0000 rad``. The JSON outputs keep the SI values; only text uses
this module. Pure Python (no numpy), so the CLI may import it cheaply.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = [
    "ABSENT",
    "PAPER_TERMS",
    "angle",
    "length",
    "parameter_unit",
    "percent_change",
    "quantity",
    "ratio",
    "whirl_label",
]

#: (amplitude, phase, component) of each of the paper's three terms (Eqs. 4-5), in its order
PAPER_TERMS = (
    ("E_C", "theta_C", "carrier_1p"),
    ("E_M", "theta_M", "main_shaft_2p"),
    ("E_S", "theta_S", "sun_2p"),
)
#: the one word for a paper term the discovered model lacks, in the terminal and the HTML
ABSENT = "absent"

MAX_DECIMALS = 6


def _decimals(se: float | None, default: int) -> int:
    """Decimals that show ``se`` to two significant figures (``default`` without an SE)."""
    if se is None or not math.isfinite(se) or se <= 0:
        return default
    return max(0, min(MAX_DECIMALS, 1 - math.floor(math.log10(se))))


def _pair(value: float | None, se: float | None, scale: float, unit: str, default: int) -> str:
    if value is None or not math.isfinite(value):
        return "–"
    v = value * scale
    s = None if se is None or not math.isfinite(se) else se * scale
    d = _decimals(s, default)
    sign = "+" if unit in ("rad", "mrad", "µrad", "%") else ""
    text = f"{v:{sign}.{d}f}"
    if s is not None:
        # an SE that rounds to nothing at the most decimals shown is written in full
        text += f" ± {s:.{d}f}" if round(s, d) or s == 0 else f" ± {s:.1e}"
    return f"{text} {unit}"


def length(value_m: float | None, se_m: float | None = None) -> str:
    """A length in µm (mm from 1 mm, nm below 0.01 µm), its SE in the same unit."""
    size = max(abs(value_m or 0.0), se_m or 0.0)
    if size >= 1e-3:
        return _pair(value_m, se_m, 1e3, "mm", 3)
    if size >= 1e-8 or size == 0.0:
        return _pair(value_m, se_m, 1e6, "µm", 3)
    return _pair(value_m, se_m, 1e9, "nm", 2)


def angle(value_rad: float | None, se_rad: float | None = None) -> str:
    """An angle in rad, or in mrad / µrad when its SE is below 0.01 rad / 10 µrad."""
    if se_rad is not None and math.isfinite(se_rad) and 0 < se_rad < 1e-5:
        return _pair(value_rad, se_rad, 1e6, "µrad", 1)
    if se_rad is not None and math.isfinite(se_rad) and 0 < se_rad < 1e-2:
        return _pair(value_rad, se_rad, 1e3, "mrad", 1)
    return _pair(value_rad, se_rad, 1.0, "rad", 3)


def ratio(value: float | None, se: float | None = None) -> str:
    """A dimensionless number (a gain, a share) as a percentage."""
    return _pair(value, se, 100.0, "%", 1)


def quantity(value: float | None, se: float | None, unit: str) -> str:
    """``value ± se`` of a quantity in SI ``unit`` ("m", "rad", "1", "m/N"), for people."""
    if unit == "m":
        return length(value, se)
    if unit == "rad":
        return angle(value, se)
    if unit == "1":
        return ratio(value, se)
    if unit == "m/N":  # a compliance: µm per kN
        return _pair(value, se, 1e9, "µm/kN", 3)
    raise ValueError(f"no display rule for unit {unit!r}: use m, rad, 1 or m/N")


def parameter_unit(name: str) -> str:
    """The SI unit of a paper parameter: E_C, epsilon_P are lengths; theta_C, beta_P angles."""
    head = name.split("_", 1)[0]
    if head in ("E", "epsilon"):
        return "m"
    if head in ("theta", "beta", "phi", "alpha"):
        return "rad"
    raise ValueError(f"unknown paper parameter {name!r}: expected E_*, epsilon_*, theta_*, beta_*")


def whirl_label(analytic: dict[str, Any], component: str) -> str:
    """A paper term's whirl as found ("forward", "backward"), or :data:`ABSENT`.

    ``analytic`` is the ``analytic`` block of a discovery's JSON.
    """
    amplitude = next(a for a, _, c in PAPER_TERMS if c == component)
    if component in analytic["missing"] or analytic["parameters"].get(amplitude) is None:
        return ABSENT
    return str(analytic["whirl"].get(component, ABSENT))


def percent_change(change: float | None) -> str:
    """+12 %, 0 % (rounded first, so never "-0 %"), n/a where the baseline lacks the line."""
    if change is None or not math.isfinite(change):
        return "n/a"
    return f"{round(change):+d} %" if round(change) else "0 %"
