"""Every value of a simulation case checked like a run file: type, finite, in range.

A case file is user input: ``probe_noise_um = nan`` gave an all-NaN orbit, a
negative ``seconds`` an empty run (and a hang in the dynamic model),
``dropout_fraction = 2`` 93 % dropouts, all with exit 0. Each value is
checked here against its parameter's annotated type and the range its name
implies, and refused as one :class:`~orbitsr.exceptions.CaseError` that names
the key, what was expected and what was received.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from orbitsr.exceptions import CaseError

__all__ = ["MAX_SAMPLES", "check_fields", "check_size", "check_top"]

# Parameters that must be > 0 (a zero stiffness, rate or tooth count divides by zero).
_POSITIVE = {
    "sample_rate_hz",
    "natural_frequency_hz",
    "speed_period_s",
    "normal_module_mm",
    "rows",
    "gauges_per_bearing",
    "dropout_burst",
    "coupling_teeth",
    "spline_teeth",
    "steps_per_mesh",
    "truth_revolutions",
    "newton_tol_m",
    "seconds",
}
_POSITIVE_SUFFIXES = (
    "_N_per_m",
    "_Nm_per_rad",
    "_inertia_kgm2",
    "_radius_m",
    "_length_m",
    "_lever_m",
    "_velocity_mm_s",
)
# Parameters that must be >= 0 (a σ, a clearance, a seed, a ratio, a spread).
_NON_NEGATIVE = {
    "rpm",
    "probe_noise_um",
    "gauge_noise_N",
    "float_clearance_um",
    "planet_bearing_clearance_um",
    "backlash_um",
    "seed",
    "coupling_seed",
    "warmup_s",
    "compliance_um_per_kNm",
    "damping_ratio",
    "coupling_friction",
    "spline_friction",
}
_NON_NEGATIVE_SUFFIXES = ("_damping_ratio", "_spread", "_mass_kg")
# Fractions: 0 <= x < 1.
_FRACTIONS = {"dropout_fraction", "speed_variation"}
# Values that may be +inf (a sun that floats without a stop).
_MAY_BE_INFINITE = {"float_clearance_um"}
# Samples a synthesised run may hold: it is built whole in memory (about 40 channels).
MAX_SAMPLES = 50_000_000


def _kind(value: Any) -> str:
    names = {bool: "a boolean", int: "an integer", float: "a float", str: "a string"}
    if type(value) in names:
        return names[type(value)]
    return "a table" if isinstance(value, dict) else "an array"


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _matches(value: Any, annotation: str) -> bool:
    """Whether ``value`` (from TOML) is of the dataclass field type ``annotation``."""
    for option in (a.strip() for a in annotation.split("|")):
        if option == "None" and value is None:
            return True
        if option == "float" and _is_number(value):
            return True
        if option == "int" and isinstance(value, int) and not isinstance(value, bool):
            return True
        if option == "bool" and isinstance(value, bool):
            return True
        if option == "str" and isinstance(value, str):
            return True
        if option.startswith("list[") and isinstance(value, list):
            inner = option[5:-1]
            if all(_matches(v, inner) for v in value):
                return True
        if option not in ("None", "float", "int", "bool", "str") and not option.startswith(
            "list["
        ):
            return True  # a type this check does not know: left to the class
    return False


def _expected(annotation: str) -> str:
    words = {
        "float": "a number",
        "int": "an integer",
        "bool": "true or false",
        "str": "a string",
        "None": "nothing",
        "list[float]": "an array of numbers",
    }
    return " or ".join(words.get(a.strip(), a.strip()) for a in annotation.split("|"))


def _range_problem(key: str, number: float) -> str | None:
    if not math.isfinite(number) and not (key in _MAY_BE_INFINITE and number == math.inf):
        return "expected a finite number"
    if key in _POSITIVE or key.endswith(_POSITIVE_SUFFIXES):
        return None if number > 0 else "expected a number > 0"
    if key in _FRACTIONS:
        return None if 0 <= number < 1 else "expected a fraction from 0 to below 1"
    if key in _NON_NEGATIVE or key.endswith(_NON_NEGATIVE_SUFFIXES):
        return None if number >= 0 else "expected a number >= 0"
    return None


def check_value(where: str, key: str, value: Any, annotation: str) -> None:
    """Refuse ``value`` of ``key`` (in ``where``) if of the wrong type or out of range.

    Raises
    ------
    CaseError
        E.g. ``case 'x' [sensors]: probe_noise_um = nan: expected a finite number``.
    """
    if not _matches(value, annotation):
        hint = f"; write it without quotes ({key} = {value})" if isinstance(value, str) else ""
        raise CaseError(
            f"{where}: {key} = {value!r} is {_kind(value)}: expected {_expected(annotation)}"
            + hint
        )
    numbers = value if isinstance(value, list) else [value]
    for number in numbers:
        if _is_number(number):
            problem = _range_problem(key, float(number))
            if problem:
                raise CaseError(f"{where}: {key} = {value!r}: {problem}")


def check_fields(cls: type, values: dict[str, Any], where: str) -> None:
    """Check every value given for dataclass ``cls`` (unknown keys are the caller's)."""
    types = {f.name: str(f.type) for f in dataclasses.fields(cls)}
    for key, value in values.items():
        if key in types:
            check_value(where, key, value, types[key])


_TOP_TYPES = {
    "description": "str",
    "source": "str",
    "test_case": "str",
    "seconds": "float",
    "seed": "int",
}


def check_top(name: str, table: dict[str, Any]) -> None:
    """Check the top-level keys of case ``name`` (``seconds``, ``seed``, ...)."""
    for key, annotation in _TOP_TYPES.items():
        if key in table:
            check_value(f"case '{name}'", key, table[key], annotation)


def check_size(name: str, seconds: float, sample_rate_hz: float) -> None:
    """Refuse a run longer than :data:`MAX_SAMPLES` before anything is allocated."""
    n = seconds * sample_rate_hz
    if not n <= MAX_SAMPLES:
        raise CaseError(
            f"case '{name}': {seconds:g} s at {sample_rate_hz:g} Hz is {n:.3g} samples; synth "
            f"builds a run in memory and writes at most {MAX_SAMPLES:,} samples: give a "
            f"shorter --seconds (at most {MAX_SAMPLES / sample_rate_hz:g} s here)"
        )
