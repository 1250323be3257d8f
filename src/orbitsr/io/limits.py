"""Bounds on what orbitsr accepts from a file: a regular file, a gearbox that could exist.

Reading a FIFO or a device blocks or never ends (``/dev/zero``); only regular
files are read.

A run file or a convert map can claim any tooth count or number of planets at
no cost; a claim of 10⁸ planets then costs minutes and gigabytes. The contract
asks for positive integers; these bounds (far beyond any wind-turbine stage)
turn an absurd claim into one clear error.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Mapping
from typing import Any

__all__ = [
    "GEARBOX_RANGES",
    "SAMPLE_RATE_RANGE",
    "VALUE_LIMITS",
    "gearbox_problem",
    "not_a_regular_file",
]

# Hz: no probe samples slower than once in 1000 s or faster than 10 MHz. Beyond, a run's
# length in seconds, its number of windows or its frequency grid overflow.
SAMPLE_RATE_RANGE = (1e-3, 1e7)
# The largest magnitude (SI units) a channel can hold: a sun orbit of a kilometre or a
# shaft at 10^4 rad/s (95 000 rpm) is a broken writer, not a measurement. (Generous: the
# contract takes any finite displacement; these only keep sums of squares finite.)
VALUE_LIMITS: dict[str, tuple[float, str]] = {
    "/sun/y": (1e3, "m"),
    "/sun/z": (1e3, "m"),
    "/speed/main_shaft": (1e4, "rad/s"),
}

# name -> (smallest, largest) accepted, inclusive
GEARBOX_RANGES: dict[str, tuple[int, int]] = {
    "ring_teeth": (3, 3000),
    "planet_teeth": (1, 1000),
    "sun_teeth": (3, 1000),
    "n_planets": (1, 24),
}


def gearbox_problem(values: Mapping[str, Any]) -> str | None:
    """What is out of range among ``values`` (the ``/gearbox`` attributes), or None.

    Only integers are checked (other types are the caller's to refuse), so
    the answer names the first value outside :data:`GEARBOX_RANGES`.

    Parameters
    ----------
    values : mapping
        Attribute name -> value.

    Returns
    -------
    str or None
        E.g. ``"n_planets = 100000000 is outside the accepted range 1 to 24"``.
    """
    for name, (low, high) in GEARBOX_RANGES.items():
        value = values.get(name)
        if isinstance(value, int) and not isinstance(value, bool) and not low <= value <= high:
            return f"{name} = {value} is outside the accepted range {low} to {high}"
    return None


_KINDS = (
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def not_a_regular_file(path: str | os.PathLike[str]) -> str | None:
    """What ``path`` is if it exists and is neither a regular file nor a folder, else None.

    Never opens ``path`` (opening a FIFO blocks until a writer comes).

    Parameters
    ----------
    path : path
        A file about to be read.

    Returns
    -------
    str or None
        E.g. ``"a FIFO (named pipe)"``.
    """
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return None  # missing or unreadable: the caller's own message says so
    if stat.S_ISREG(mode) or stat.S_ISDIR(mode):
        return None
    return next((what for test, what in _KINDS if test(mode)), "a special file")
