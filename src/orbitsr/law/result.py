"""The laws of a set of runs: typed results, JSON (``orbitsr.laws/1``) at the edge."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import sympy as sp

from orbitsr.exceptions import LawError
from orbitsr.io.jsonout import dump_json
from orbitsr.law.search import Candidate, Front
from orbitsr.law.table import ComponentData, LawTable

__all__ = ["LAWS_SCHEMA", "Law", "Laws"]

LAWS_SCHEMA = "orbitsr.laws/1"
SELECTED_BY = "mdl: chi2/s2 + k ln(n) + 2 complexity ln(symbols), smallest over both fronts"


@dataclass
class Law:
    """The selected law of one component, with both fronts it was chosen from."""

    data: ComponentData
    fronts: list[Front]
    selected: Candidate | None
    variance_factor: float  # s²: the law's χ² scatter beyond the runs' own SEs

    @property
    def component(self) -> str:
        return self.data.component

    def equations(self, quantity: str | None = None) -> pd.DataFrame:
        """The front(s) as a table like PySR's ``equations_``."""
        rows = []
        for f in self.fronts:
            if quantity is not None and f.quantity != quantity:
                continue
            for m in f.members:
                rows.append(
                    {
                        "quantity": f.quantity,
                        "complexity": m.complexity,
                        "loss": m.chi2,
                        "score": m.score,
                        "bic": m.bic,
                        "equation": str(m.expression),
                        "sympy_format": m.expression,
                        "loo_rmse_m": m.loo_rmse_m,
                        "selected": m is self.selected,
                    }
                )
        return pd.DataFrame(rows)

    def parameters(self) -> list[dict[str, Any]]:
        """The selected law's constants with SEs (inflated by √s²)."""
        if self.selected is None:
            return []
        k = math.sqrt(self.variance_factor)
        return [{**p, "se": p["se"] * k} for p in self.selected.parameters]

    def to_dict(self, variables: list[str]) -> dict[str, Any]:
        sel = self.selected
        d = self.data
        return {
            "component": d.component,
            "frequency_hz": d.frequency_hz,
            "order": d.order,
            "whirl": d.whirl,
            "quantity": None if sel is None else sel.quantity,
            "expression": None if sel is None else str(sel.expression),
            "phasor": None
            if sel is None or sel.phasor_expression is None
            else {"re": str(sel.phasor_expression[0]), "im": str(sel.phasor_expression[1])},
            "variables": variables,
            "parameters": self.parameters(),
            "loo_rmse_m": None if sel is None else _num(sel.loo_rmse_m),
            "variance_factor": self.variance_factor,
            "selected_by": SELECTED_BY,
            "data": [
                {"amplitude_m": float(a), "se_m": float(s)}
                for a, s in zip(d.amplitude_m, d.amplitude_se_m, strict=True)
            ],
            "pareto": [
                {
                    "quantity": f.quantity,
                    "complexity": m.complexity,
                    "loss": m.chi2,
                    "score": m.score,
                    "bic": _num(m.bic),
                    "n_parameters": m.n_parameters,
                    "expression": str(m.expression),
                    "loo_rmse_m": _num(m.loo_rmse_m),
                    "selected": m is sel,
                }
                for f in self.fronts
                for m in f.members
            ],
        }


def _num(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


@dataclass
class Laws:
    """Each component's law across the runs of a table.

    Attributes
    ----------
    table : LawTable
    laws : list of Law
    seconds : float
        Wall time of the search (provenance, not a result).
    """

    table: LawTable
    laws: list[Law]
    engine: str
    max_complexity: int
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)

    @property
    def variables(self) -> list[str]:
        return list(self.table.variables)

    def law(self, component: str) -> Law:
        for law in self.laws:
            if law.component == component:
                return law
        self.table.component(component)  # raises with "Did you mean"
        raise LawError(f"{component!r} has no law")

    @property
    def fronts(self) -> dict[str, pd.DataFrame]:
        """Component -> its fronts as a DataFrame like PySR's ``equations_``."""
        return {law.component: law.equations() for law in self.laws}

    def sympy(self, component: str) -> sp.Expr:
        """The selected amplitude law (m) of ``component``."""
        sel = self.law(component).selected
        if sel is None:
            raise LawError(f"{component!r} has no selected law")
        return sel.expression

    def latex(self, component: str) -> str:
        return sp.latex(self.sympy(component))

    def predict(self, component: str | None = None, **variables: float) -> Any:
        """Amplitude (m) of ``component`` (or a dict of every component) at ``variables``.

        Every variable of the laws must be given, e.g.
        ``laws.predict("carrier_1p", non_torque_load_kN=300)``.
        """
        missing = [v for v in self.variables if v not in variables]
        unknown = [v for v in variables if v not in self.variables]
        if missing or unknown:
            raise LawError(
                f"predict needs exactly the laws' variables {', '.join(self.variables)}; "
                f"missing {', '.join(missing) or '-'}, unknown {', '.join(unknown) or '-'}"
            )
        x = np.array([[float(variables[v]) for v in self.variables]])
        if component is not None:
            sel = self.law(component).selected
            if sel is None:
                raise LawError(f"{component!r} has no selected law")
            return float(sel.predict(x)[0])
        return {
            law.component: float(law.selected.predict(x)[0])
            for law in self.laws
            if law.selected is not None
        }

    def to_dict(self) -> dict[str, Any]:
        t = self.table
        return {
            "schema": LAWS_SCHEMA,
            "variables": {k: [float(v) for v in vals] for k, vals in t.variables.items()},
            "runs": [
                {"run": name, **{k: float(t.variables[k][i]) for k in t.variables}}
                for i, name in enumerate(t.runs)
            ],
            "laws": [law.to_dict(self.variables) for law in self.laws],
            "engine": self.engine,
            "max_complexity": self.max_complexity,
            "notes": [*t.notes, *self.notes],
            "provenance": {"seconds": self.seconds},
        }

    def to_json(self, path: str | Path | None = None) -> str:
        return dump_json(self.to_dict(), path)
