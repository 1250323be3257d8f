"""The built-in search engines by name: what each is and whether it can run here.

Outside :mod:`orbitsr.search` because importing that package loads every engine
(numpy, scipy, sympy, pandas); this module loads none, so ``orbitsr engines``
answers at once. The engine classes take their ``description`` and
``availability`` from here.
Deciding PySR's usability never imports pysr: its import resolves Julia and,
without one, tries to download it.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

__all__ = ["BUILTIN", "Availability", "EngineInfo", "find_julia"]

INSTALL_PYSR = "pip install 'orbitsr[pysr]'"


@dataclass(frozen=True)
class Availability:
    """Whether a backend can run here, and if not, why and how to fix it."""

    usable: bool
    reason: str = ""
    fix: str = ""


def find_julia() -> str | None:
    """A Julia executable that exists already (never downloads one)."""
    for env in ("PYTHON_JULIACALL_EXE", "JULIA_EXE"):
        exe = os.environ.get(env)
        if exe and Path(exe).is_file():
            return exe
    on_path = shutil.which("julia")
    if on_path:
        return on_path
    # where juliapkg installs Julia for a virtual environment or a user
    candidates = [
        Path(sys.prefix) / "julia_env" / "pyjuliapkg" / "install" / "bin" / "julia",
        Path.home() / ".julia" / "juliaup" / "bin" / "julia",
    ]
    for c in candidates:
        if c.is_file():
            return str(c)
    return None


def _always() -> Availability:
    return Availability(True)


def pysr_availability() -> Availability:
    """PySR needs the pysr package and a Julia that exists already."""
    if importlib.util.find_spec("pysr") is None:
        return Availability(
            False, "the pysr package is not installed", f"{INSTALL_PYSR}, then install Julia"
        )
    if find_julia() is None:
        return Availability(
            False,
            "no Julia executable found (PySR would try to download one at import)",
            "install Julia and put it on PATH, or set PYTHON_JULIACALL_EXE",
        )
    return Availability(True)


def operon_availability() -> Availability:
    """Operon needs pyoperon, which has wheels for Linux x86_64 only."""
    if importlib.util.find_spec("pyoperon") is None:
        return Availability(
            False,
            "pyoperon is not installed (it has wheels for Linux x86_64, CPython 3.11-3.13)",
            "pip install pyoperon on a supported platform",
        )
    return Availability(True)


@dataclass(frozen=True)
class EngineInfo:
    """One built-in engine: its name, one line on what it is, its availability check.

    ``default_budget_s`` is the wall-time budget the engine takes when none is
    given (``discover --budget`` states it).
    """

    name: str
    description: str
    availability: Callable[[], Availability]
    default_budget_s: float | None = None  # wall time when none is given; None: unbounded


BUILTIN: dict[str, EngineInfo] = {
    e.name: e
    for e in (
        EngineInfo(
            "embedded",
            "stepwise least squares on the kinematic library (exact, deterministic)",
            _always,
        ),
        EngineInfo(
            "pysr",
            "PySR (SymbolicRegression.jl): free-form genetic programming, needs Julia",
            pysr_availability,
        ),
        EngineInfo(
            "operon",
            "Operon (pyoperon): free-form genetic programming in C++",
            operon_availability,
            default_budget_s=120.0,
        ),
    )
}
