"""Figures of the gap page: the budget of the gap per line, as stacked bars."""

from __future__ import annotations

from typing import Any

from orbitsr.report.style import figure, svg

__all__ = ["budget_bars"]

_PARTS = (
    ("explained_by_causes_m", "explained by the recommended causes", "#1b9e77"),
    ("explained_by_nuisances_m", "explained by nuisances (offset, gains)", "#7570b3"),
    (
        "explained_below_threshold_m",
        "undecided: causes below the threshold, weighted by their p",
        "#a6d8c8",
    ),
    ("model_form_residual_m", "model-form residual", "#d95f02"),
    ("noise_floor_m", "noise floor", "#bbbbbb"),
)


def budget_bars(budget: dict[str, Any], top: int = 12) -> str:
    """Each line's gap before (µm) split into its five parts; the baseline's after as a tick."""
    rows = [{"line": "total", **budget["total"]}, *budget["lines"][:top]][::-1]
    fig = figure(8.0, 0.34 * len(rows) + 1.6)
    ax = fig.subplots()
    y = list(range(len(rows)))
    left = [0.0] * len(rows)
    for key, label, col in _PARTS:
        width = [r[key] * 1e6 for r in rows]
        ax.barh(y, width, left=left, color=col, label=label, height=0.6)
        left = [a + b for a, b in zip(left, width, strict=True)]
    ax.scatter(
        [r["baseline_after_m"] * 1e6 for r in rows],
        y,
        marker="|",
        s=160,
        color="black",
        label="naive baseline: gap after",
        zorder=3,
    )
    ax.set_yticks(y, [r["line"] for r in rows])
    ax.set_xlabel(f"{budget['figure']} gap, µm (RMS over the points)")
    ax.set_xlim(left=0.0)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=2, fontsize=8, frameon=False)
    return svg(fig)
