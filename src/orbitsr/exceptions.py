"""The one exception tree of orbitsr.

Every error a user can cause derives from :class:`OrbitsrError`; the CLI turns
each into a single ``Error: ...`` line and exit code 2. Messages name the
thing, what was expected, what was received and, where one exists, the fix.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = [
    "CaseError",
    "CompareError",
    "ConvertError",
    "DiscoverError",
    "GapError",
    "GearboxError",
    "KinematicsError",
    "LawError",
    "LoadShareError",
    "OrbitsrError",
    "RunFileError",
    "SimulationError",
    "did_you_mean",
]


class OrbitsrError(Exception):
    """Base class of every error orbitsr raises on bad input."""


class RunFileError(OrbitsrError, ValueError):
    """A run file (or an in-memory run) breaks a rule of the run-file contract.

    Parameters
    ----------
    file : str
        The file's name as the user gave it (``"<memory>"`` for a run built in
        Python).
    hdf5_path : str or None
        The HDF5 object the rule is about (``"/sun/y"``), or None for the file
        as a whole.
    rule : str
        What is wrong and, where it helps, the rule and the fix.
    """

    def __init__(self, file: str, hdf5_path: str | None, rule: str) -> None:
        self.file = file
        self.hdf5_path = hdf5_path
        self.rule = rule
        where = f"{file}: {hdf5_path} " if hdf5_path else f"{file}: "
        super().__init__(where + rule)


class GearboxError(OrbitsrError, ValueError):
    """A gearbox description that cannot exist (teeth that do not mesh, ...)."""


class KinematicsError(OrbitsrError, ValueError):
    """Kinematic quantities cannot be derived (no usable speed, ...)."""


class CompareError(OrbitsrError):
    """Runs that cannot be compared (another gearbox, sample rate, ...)."""


class CaseError(OrbitsrError):
    """A simulation case that does not exist or does not parse."""


class DiscoverError(OrbitsrError):
    """A run that discovery cannot work on (too short, not turning, no data)."""


class ConvertError(OrbitsrError):
    """A source file or map that cannot be converted to a run file."""


class GapError(OrbitsrError):
    """Runs that cannot be compared for a gap diagnosis."""


class LawError(OrbitsrError):
    """Runs or options from which no law across operating points can be sought."""


class LoadShareError(OrbitsrError):
    """A run whose bearing gauges cannot give a load share."""


class SimulationError(OrbitsrError):
    """A simulation that cannot be completed (a time step that does not converge, ...)."""


def did_you_mean(received: str, choices: Iterable[str]) -> str:
    """Return ``" Did you mean 'x'?"`` for the closest choice, or ``""``.

    Parameters
    ----------
    received : str
        What the user wrote.
    choices : iterable of str
        The accepted spellings.
    """
    choices = list(choices)
    lowered = {c.lower(): c for c in choices}
    if received.lower() in lowered:
        return f" Did you mean '{lowered[received.lower()]}'?"
    close = difflib.get_close_matches(received, choices, n=1, cutoff=0.5)
    return f" Did you mean '{close[0]}'?" if close else ""
