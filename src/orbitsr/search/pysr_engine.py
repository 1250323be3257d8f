"""PySR (the Eureqa replacement the users asked for), an optional backend.

``import pysr`` resolves Julia at import time and, without one, tries to
download it, which fails (or hangs) on machines without internet. So usability
is decided without importing pysr: the package must be installed and a Julia
executable must already exist. pysr is imported only inside :meth:`search`.
"""

from __future__ import annotations

from typing import Any

from orbitsr.engines import BUILTIN, find_julia, pysr_availability
from orbitsr.exceptions import OrbitsrError
from orbitsr.search.base import Availability, SearchBackend, SearchOutcome, SearchProblem
from orbitsr.search.project import feature_matrix, from_equations_table, outcome_from_channels

__all__ = ["PySRSearch", "find_julia"]


class PySRSearch(SearchBackend):
    """PySR's ``PySRRegressor`` on the kinematic angles, one search per channel.

    Parameters
    ----------
    niterations, maxsize, populations : int
        PySR's budget.
    """

    name = "pysr"
    description = BUILTIN["pysr"].description
    deterministic = True  # with a seed: deterministic=True, parallelism="serial"

    def __init__(self, niterations: int = 40, maxsize: int = 40, populations: int = 8) -> None:
        self.niterations = niterations
        self.maxsize = maxsize
        self.populations = populations

    @classmethod
    def availability(cls) -> Availability:
        return pysr_availability()

    def regressor_options(self, problem: SearchProblem) -> dict[str, Any]:
        """The ``PySRRegressor`` keyword arguments for ``problem``."""
        trig = {"cos": {"cos": 0, "sin": 0}, "sin": {"cos": 0, "sin": 0}}
        opts: dict[str, Any] = {
            "binary_operators": ["+", "-", "*"],
            "unary_operators": ["cos", "sin"],
            "nested_constraints": trig,  # no trig inside trig
            "maxsize": self.maxsize,
            "niterations": self.niterations,
            "populations": self.populations,
            "model_selection": "best",
            "progress": False,
            "verbosity": 0,
            "temp_equation_file": True,
            "random_state": problem.seed,
            "deterministic": True,
            "parallelism": "serial",
        }
        if problem.time_budget_s is not None:
            opts["timeout_in_seconds"] = problem.time_budget_s
        return opts

    def search(self, problem: SearchProblem) -> SearchOutcome:
        avail = self.availability()
        if not avail.usable:
            raise OrbitsrError(f"engine 'pysr' cannot run here: {avail.reason}. {avail.fix}")
        from pysr import PySRRegressor  # imported only here: it resolves Julia

        names, x = feature_matrix(problem.kin, problem.data)
        fronts = []
        for target in (problem.data.w.real, problem.data.w.imag):
            try:
                model = PySRRegressor(**self.regressor_options(problem))
                model.fit(x, target.copy(), variable_names=names)
            except Exception as exc:  # a failure inside Julia or PySR
                raise OrbitsrError(f"engine 'pysr' failed: {exc}") from exc
            fronts.append(from_equations_table(model.equations_, names, x))
        return outcome_from_channels(problem, fronts[0], fronts[1], self.name)
