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
from orbitsr.law.select import Selection
from orbitsr.law.table import ComponentData, LawTable

__all__ = ["LAWS_SCHEMA", "Law", "Laws"]

LAWS_SCHEMA = "orbitsr.laws/1"
SELECTED_BY = (
    "mdl: chi2/s2 + k ln(n) + 2 complexity ln(symbols), smallest over every scored law "
    "without a pole within twice the runs' span; s2 the selected law's reduced chi2"
)


@dataclass
class Law:
    """The selected law of one component, with both fronts it was chosen from."""

    data: ComponentData
    fronts: list[Front]
    selected: Candidate | None
    variance_factor: float  # s²: the selected law's reduced χ² (≥ 1), scatter beyond the SEs
    selection: Selection | None = None
    support: np.ndarray | None = None  # (V, 2): each variable's range over the runs

    @property
    def component(self) -> str:
        return self.data.component

    @property
    def flags(self) -> list[str]:
        """What the user must know about this law: runs that cannot separate it from
        another, laws dropped for a pole in reach, where it goes negative."""
        return [] if self.selection is None else list(self.selection.flags)

    @property
    def identifiable(self) -> bool:
        """False when the runs cannot separate the selected law from another (see
        :attr:`flags`), or leave it no degree of freedom."""
        return True if self.selection is None else self.selection.identifiable

    @property
    def checked_range(self) -> np.ndarray | None:
        """(V, 2): the span the law was checked on for poles (twice the runs' span)."""
        if self.support is None:
            return None
        from orbitsr.law.safety import check_box

        return check_box(self.support.T)

    def law_text(self, variables: list[str]) -> str:
        """The selected law in µm with short variable names, e.g. ``0.0298·√(F² + 23200)``."""
        return "" if self.selected is None else _law_um(self.selected, variables)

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

    def to_dict(self, variables: list[str], table: LawTable | None = None) -> dict[str, Any]:
        from orbitsr.law.names import describe, legend

        sel = self.selected
        d = self.data
        sup = self.support
        chk = self.checked_range
        data: list[dict[str, Any]] = [
            {"amplitude_m": float(a), "se_m": float(s)}
            for a, s in zip(d.amplitude_m, d.amplitude_se_m, strict=True)
        ]
        if table is not None:
            for i, row in enumerate(data):
                row["run"] = table.runs[i]
                row.update({v: float(table.variables[v][i]) for v in variables})
        sel_ = self.selection
        return {
            "component": d.component,
            "line": d.line,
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
            "law_um": None if sel is None else self.law_text(variables),
            "form": None if sel is None else describe(sel, variables),
            "symbols": legend(variables),
            "loo_rmse_m": None if sel is None else _num(sel.loo_rmse_m),
            "variance_factor": self.variance_factor,
            "selected_by": SELECTED_BY,
            "support": None
            if sup is None
            else {v: [float(a), float(b)] for v, (a, b) in zip(variables, sup, strict=True)},
            "checked_range": None
            if chk is None
            else {v: [float(a), float(b)] for v, (a, b) in zip(variables, chk, strict=True)},
            "identifiable": self.identifiable,
            "flags": self.flags,
            "dropped": []
            if sel_ is None
            else [
                {"expression": str(c.expression), "mdl": _num(c.bic), "singular": c.singular}
                for c in sel_.dropped
            ],
            "rivals": []
            if sel_ is None
            else [{"expression": str(c.expression), "mdl": _num(c.bic)} for c in sel_.rivals],
            "data": data,
            "pareto": [
                {
                    "quantity": f.quantity,
                    "complexity": m.complexity,
                    "loss": m.chi2,
                    "score": m.score,
                    "bic": _num(m.bic),
                    "n_parameters": m.n_parameters,
                    "expression": str(m.expression),
                    "law_um": _law_um(m, variables),
                    "loo_rmse_m": _num(m.loo_rmse_m),
                    "selected": m is sel,
                }
                for f in self.fronts
                for m in f.members
            ],
        }


def _law_um(cand: Candidate, variables: list[str]) -> str:
    """The law in µm: as its form's tree reads for an amplitude law, else sympy's."""
    from orbitsr.law.names import amplitude_text, law_text

    if cand.fitted is not None:
        return amplitude_text(cand.fitted, variables)
    return law_text(cand.expression, variables)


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
            "laws": [law.to_dict(self.variables, t) for law in self.laws],
            "engine": self.engine,
            "max_complexity": self.max_complexity,
            "notes": [*t.notes, *self.notes],
            "provenance": {"seconds": self.seconds},
        }

    def to_json(self, path: str | Path | None = None) -> str:
        return dump_json(self.to_dict(), path)
