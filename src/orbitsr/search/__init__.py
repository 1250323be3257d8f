"""Search backends behind one registry (xarray's backend-registry shape).

``get_engine(name)`` returns a backend class; ``engines()`` says which are
usable here and, if not, why and how to fix it. Backends that need optional
packages import them only when used.
"""

from __future__ import annotations

from orbitsr.exceptions import OrbitsrError, did_you_mean
from orbitsr.search.base import (
    Availability,
    SearchBackend,
    SearchOutcome,
    SearchProblem,
)
from orbitsr.search.embedded import EmbeddedSearch
from orbitsr.search.operon_engine import OperonSearch
from orbitsr.search.pysr_engine import PySRSearch

__all__ = [
    "ENGINES",
    "Availability",
    "EmbeddedSearch",
    "OperonSearch",
    "PySRSearch",
    "SearchBackend",
    "SearchOutcome",
    "SearchProblem",
    "engines",
    "get_engine",
    "register_engine",
]

ENGINES: dict[str, type[SearchBackend]] = {}


def register_engine(cls: type[SearchBackend]) -> type[SearchBackend]:
    """Add a backend class to the registry under ``cls.name``."""
    ENGINES[cls.name] = cls
    return cls


register_engine(EmbeddedSearch)
register_engine(PySRSearch)
register_engine(OperonSearch)


def engines() -> dict[str, Availability]:
    """Every registered backend and whether it is usable on this machine."""
    return {name: cls.availability() for name, cls in ENGINES.items()}


def get_engine(name: str) -> type[SearchBackend]:
    """The backend class called ``name``; a clear error if unknown or unusable."""
    if name not in ENGINES:
        usable = [n for n, a in engines().items() if a.usable]
        raise OrbitsrError(
            f"unknown engine '{name}'."
            + did_you_mean(name, ENGINES)
            + f" Available here: {', '.join(usable)}"
        )
    cls = ENGINES[name]
    avail = cls.availability()
    if not avail.usable:
        raise OrbitsrError(f"engine '{name}' cannot run here: {avail.reason}. {avail.fix}".strip())
    return cls
