"""Operon (pyoperon), the free-form genetic-programming backend that runs everywhere.

pyoperon ships wheels for Linux x86_64 and CPython 3.11-3.13 only; elsewhere
the registry says so. Traps of pyoperon 0.6.2 handled here: constants are
never fitted unless ``optimizer_iterations`` > 0; ``max_evaluations``
(default 10⁶) silently stops a large population early, so it is sized to the
budget; a read-only input array makes ``predict`` fail, so inputs are writable
copies; model strings say X1..Xn unless names are given; MDL statistics warn
without a noise estimate, so one is passed. The search runs in
:func:`orbitsr.search.operon_run.fit` (interruptible, progress as log records)
and stops after :attr:`~orbitsr.engines.EngineInfo.default_budget_s` unless the
problem gives a budget.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp

from orbitsr.engines import BUILTIN, operon_availability
from orbitsr.exceptions import OrbitsrError
from orbitsr.search import operon_run
from orbitsr.search.base import Availability, SearchBackend, SearchOutcome, SearchProblem
from orbitsr.search.project import ChannelModel, feature_matrix, outcome_from_channels

__all__ = ["OperonSearch"]


class OperonSearch(SearchBackend):
    """pyoperon's ``SymbolicRegressor`` (NSGA-II on R² and length), one run per channel.

    Parameters
    ----------
    generations, population_size, max_length : int
        The budget of each channel's run.
    optimizer_iterations : int
        Levenberg-Marquardt steps that fit each model's constants.
    """

    name = "operon"
    description = BUILTIN["operon"].description
    deterministic = True  # with a seed and one thread

    def __init__(
        self,
        generations: int = 100,
        population_size: int = 500,
        max_length: int = 40,
        optimizer_iterations: int = 10,
    ) -> None:
        self.generations = generations
        self.population_size = population_size
        self.max_length = max_length
        self.optimizer_iterations = optimizer_iterations

    @classmethod
    def availability(cls) -> Availability:
        return operon_availability()

    def regressor_options(self, problem: SearchProblem, sigma: float) -> dict[str, Any]:
        """The ``SymbolicRegressor`` keyword arguments for ``problem``."""
        opts: dict[str, Any] = {
            "allowed_symbols": "add,sub,mul,sin,cos,constant,variable",
            "objectives": ["r2", "length"],
            "generations": self.generations,
            "population_size": self.population_size,
            "pool_size": self.population_size,
            # generous: the generation budget, not this, should end the run
            "max_evaluations": 10 * self.population_size * (self.generations + 1) * 10,
            "max_length": self.max_length,
            "optimizer_iterations": self.optimizer_iterations,
            "uncertainty": [max(sigma, 1e-300)],
            "model_selection_criterion": "mean_squared_error",
            "n_threads": 1,
            "random_state": problem.seed,
        }
        # bounded by default: 100 generations of a long run can take the better part of an hour
        budget = problem.time_budget_s
        if budget is None:
            budget = BUILTIN["operon"].default_budget_s
        if budget is not None:
            opts["max_time"] = max(1, int(budget / 2))  # two channels
        return opts

    def search(self, problem: SearchProblem) -> SearchOutcome:
        avail = self.availability()
        if not avail.usable:
            raise OrbitsrError(f"engine 'operon' cannot run here: {avail.reason}. {avail.fix}")
        from pyoperon.sklearn import SymbolicRegressor

        names, x = feature_matrix(problem.kin, problem.data)
        local = {n: sp.Symbol(n) for n in names}
        fronts: list[list[ChannelModel]] = []
        for label, target in (("z", problem.data.w.real), ("y", problem.data.w.imag)):
            y = np.array(target, copy=True)
            sigma = float(np.std(y)) * 0.05
            try:
                reg = SymbolicRegressor(**self.regressor_options(problem, sigma))
                # in a worker thread: Ctrl-C and SIGTERM are not held up by the C++ search
                operon_run.fit(reg, x, y, label=label, generations=self.generations)
            except Exception as exc:  # a failure inside the C++ engine
                raise OrbitsrError(f"engine 'operon' failed: {exc}") from exc
            models = []
            for sol in reg.pareto_front_:
                tree = sol["tree"]
                text = operon_run.model_string(reg, tree, 6, names, label)
                try:
                    expr = sp.sympify(text, locals=local)
                except (sp.SympifyError, SyntaxError, TypeError):
                    expr = None

                def predict(tree: Any = tree, reg: Any = reg) -> np.ndarray:
                    return np.asarray(reg.evaluate_model(tree, np.array(x, copy=True)), float)

                models.append(
                    ChannelModel(
                        complexity=int(sol["length"]),
                        loss=float(sol["mean_squared_error"]),
                        expression=text,
                        sympy=expr,
                        predict=predict,
                    )
                )
            fronts.append(models)
        return outcome_from_channels(problem, fronts[0], fronts[1], self.name)
