"""One colour per source, the same in every figure, and figure helpers."""

from __future__ import annotations

import io
import re

import matplotlib
from matplotlib.figure import Figure

__all__ = ["color", "figure", "svg"]

_FIXED = {
    "carrier_1p": "#1f77b4",
    "main_shaft_2p": "#ff7f0e",
    "sun_2p": "#2ca02c",
    "planet_runout": "#d62728",
    "mesh": "#9467bd",
    "mesh_sideband": "#e377c2",
    "sun_runout": "#17becf",
    "unexplained": "#000000",
    "measured": "#7f7f7f",
    "model": "#111111",
}
_HARMONICS = ["#8c564b", "#bcbd22", "#aec7e8", "#98df8a", "#c5b0d5", "#c49c94"]


def color(component: str) -> str:
    """The colour of a component (stable across figures and runs)."""
    if component in _FIXED:
        return _FIXED[component]
    # "mesh_sideband [..]" and "mesh_sideband_plus_1p" take their family's colour
    base = re.split(r" |_minus_|_plus_", component)[0]
    if base in _FIXED:
        return _FIXED[base]
    return _HARMONICS[sum(map(ord, component)) % len(_HARMONICS)]


def figure(width: float = 8.0, height: float = 3.2, **kwargs: object) -> Figure:
    """A matplotlib figure with no pyplot state (matplotlib's 10 pt default fonts)."""
    return Figure(figsize=(width, height), layout="constrained", **kwargs)  # type: ignore[arg-type]


def svg(fig: Figure) -> str:
    """The figure as an inline SVG element (text kept as text: small and crisp)."""
    buf = io.StringIO()
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "orbitsr"}):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
    text = buf.getvalue()
    start = text.index("<svg")
    return text[start:]
