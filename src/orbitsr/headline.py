"""The answer of each command in one line, with its numbers and units.

The same sentence opens the terminal output and titles the HTML page, so the
two never disagree: the discovered orbit and Eqs. 4-5 (``discovery``), the
planet that carries most (``loadshare``), the largest change of Table 2
(``comparison``) and the component that moves most across a batch's operating
points (``batch``). Each takes the command's JSON document (a batch its
trends table), never the fitted objects, and imports nothing heavy.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from orbitsr.display import ABSENT, PAPER_TERMS, length, percent_change, ratio, whirl_label

__all__ = [
    "MAX_TREND_COLUMNS",
    "TIME_AXIS",
    "TREND_AXES",
    "batch",
    "comparison",
    "discovery",
    "loadshare",
    "trend_axis",
    "trend_rows",
]


def discovery(doc: dict[str, Any]) -> str:
    """R² of the discovered orbit and the Eqs. 4-5 amplitudes found, with their SEs."""
    a = doc["analytic"]
    p, se = a["parameters"], a["standard_errors"]
    found = ", ".join(
        f"{amp} = {length(p.get(amp), se.get(amp))}"
        for amp, _, comp in PAPER_TERMS
        if whirl_label(a, comp) != ABSENT
    )
    return (
        f"Sun orbit of {Path(doc['run']).name}: R² = {doc['r2']:.4f} with "
        f"{len(doc['terms'])} terms; Eqs. 4–5: {found or 'no paper term found'}"
    )


def loadshare(doc: dict[str, Any]) -> str:
    """The planet that carries most (``worst_planet``), its mean and largest Kγ."""
    worst = doc["worst_planet"]
    k = doc["kgamma_planet"][worst]
    return (
        f"Planet load share of {Path(doc['run']).name}: planet {worst} carries the most, "
        f"Kγ = {k['mean']:.3f} on average ({ratio(k['mean'] - 1.0)} against an equal share), "
        f"up to {k['max']:.3f}"
    )


def comparison(doc: dict[str, Any]) -> str:
    """Table 2's largest change in µm (a 385 % change of a 0.5 µm harmonic is not the news)."""
    runs = doc["runs"]
    base = next(r for r in runs if r["run"] == doc["baseline"])
    changes = []
    for r in runs:
        if r is base:
            continue
        for comp, c in r["components"].items():
            pct = c.get("pct_change")
            if comp in base["components"] and pct is not None and math.isfinite(pct):
                delta = abs(c["amplitude_m"] - base["components"][comp]["amplitude_m"])
                changes.append((delta, comp, r))
    if not changes:
        return f"Table 2 against {base['label']}: no component found in both"
    _, comp, most = max(changes, key=lambda x: x[0])
    a0 = base["components"][comp]["amplitude_m"]
    a1 = most["components"][comp]
    return (
        f"Table 2 against {base['label']}: {comp} changes most, {a0 * 1e6:.2f} → "
        f"{a1['amplitude_m'] * 1e6:.2f} µm ({percent_change(a1['pct_change'])}) in "
        f"{most['label']}"
    )


# operating variables a batch's trends are drawn against, the first that varies:
# (trends column, name, unit, factor from the column's unit to that unit)
TREND_AXES = (
    ("non_torque_load_kN", "non-torque load", "kN", 1.0),
    ("rpm", "speed", "rpm", 1.0),
    ("torque_Nm", "torque", "kN·m", 1e-3),
)
TIME_AXIS = ("start_s", "window start", "s", 1.0)
MAX_TREND_COLUMNS = 8


def trend_axis(trends: Any) -> tuple[str, str, str, float]:
    """The operating variable that varies across a batch's trends, or the window start.

    ``trends`` is :meth:`orbitsr.batch.BatchResult.trends`.
    """
    for axis in TREND_AXES:
        column = axis[0]
        known = column in trends and trends[column].notna().all()
        if known and trends[column].round(6).nunique() > 1:
            return axis
    return TIME_AXIS


def trend_rows(trends: Any, axis: tuple[str, str, str, float]) -> dict[str, Any]:
    """Each component's amplitude (larger whirl, median of its windows) at each point."""
    column, _, _, factor = axis
    x = (trends[column] * factor).round(6)
    points = sorted(set(x))
    table = trends.assign(x=x, a=trends["larger_amplitude_m"])
    rows = []
    for comp, sub in table.groupby("component", sort=False):
        at = sub.groupby("x")["a"].median()
        rows.append(
            {
                "component": comp,
                "whirl": sub["larger_whirl"].mode().iloc[0],
                "at": {p: at.get(p) for p in points},
                "low": float(at.min()),
                "high": float(at.max()),
                "n_points": len(at),
            }
        )
    # a long run in many windows: its first, middle and last point, not a column per window
    shown = (
        points
        if len(points) <= MAX_TREND_COLUMNS
        else [points[0], points[len(points) // 2], points[-1]]
    )
    return {"points": points, "shown": shown, "rows": rows}


def batch(trends: Any, rows: list[dict[str, Any]]) -> str:
    """The component whose amplitude moves most in µm over the batch's operating points."""
    good = [r for r in rows if not r.get("error")]
    n_runs = len({r["run"] for r in good})
    if not len(trends):
        return f"Trends across {n_runs} runs: no component found"
    axis = trend_axis(trends)
    table = trend_rows(trends, axis)
    _, name, unit, _ = axis
    shared = [r for r in table["rows"] if r["n_points"] == len(table["points"])]
    top = max(shared or table["rows"], key=lambda r: r["high"] - r["low"])
    lo, hi = table["points"][0], table["points"][-1]
    signed = "+g" if lo < 0 else "g"
    windows = f" ({len(good)} windows)" if len(good) > n_runs else ""
    return (
        f"Trends across {n_runs} runs{windows} against {name}: "
        f"{top['component']} varies most, {top['low'] * 1e6:.2f} to {top['high'] * 1e6:.2f} µm "
        f"over {lo:{signed}} to {hi:{signed}} {unit}"
    )
