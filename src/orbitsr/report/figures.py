"""Figure functions of the report: each returns an inline SVG string.

Dense data are thinned before plotting (max-pooling for spectra, a window of
revolutions for time series) so a 10-minute run's report stays small.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from orbitsr.report.style import color, figure, svg
from orbitsr.signal import BANDS_HZ, Spectra, Spectrum

__all__ = [
    "ablation_bars",
    "buildup_panels",
    "compare_bars",
    "component_panels",
    "gap_bars",
    "heldout_orbits",
    "kgamma_lines",
    "law_panels",
    "line_spectra",
    "orbit_plane",
    "pareto_plot",
    "pin_distribution",
    "spectra_panels",
    "time_series",
    "trend_lines",
    "whirl_panels",
]

UM = 1e6
MODEL_BAND = "#9ecae1"  # light: the grey measurement drawn over it stays readable


def _pool(freq: np.ndarray, amp: np.ndarray, lo: float, hi: float, n: int = 1500):
    """Max-pool a spectrum between lo and hi to about n points (peaks survive)."""
    sel = (freq >= lo) & (freq <= hi)
    f, a = freq[sel], amp[sel]
    if f.size <= n:
        return f, a
    k = math.ceil(f.size / n)
    m = (f.size // k) * k
    fa = f[:m].reshape(-1, k)
    aa = a[:m].reshape(-1, k)
    idx = np.argmax(aa, axis=1)
    rows = np.arange(aa.shape[0])
    return fa[rows, idx], aa[rows, idx]


def _legend_outside(ax: Any, **kwargs: Any) -> Any:
    """The legend to the right of the axes, never on the data (the layout makes room)."""
    legend = ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **kwargs)
    return legend


def _tag_axes(fig: Any, name: str) -> None:
    """Give every axes of ``fig`` an id (``axes-<name>-<k>``) and its legend one
    (``legend-<name>-<k>``): the browser tests check that no legend covers a plotting area."""
    for k, ax in enumerate(fig.axes):
        ax.patch.set_gid(ax.patch.get_gid() or f"axes-{name}-{k}")
        if ax.get_legend() is not None:
            ax.get_legend().set_gid(f"legend-{name}-{k}")


def _renderer(fig: Any) -> Any:
    """Settle the constrained layout, then freeze it, and return a renderer.

    Label boxes are measured against the final axes; a layout pass after they
    are placed would move the axes under them.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw(renderer)
    fig.set_layout_engine("none")
    return renderer


def _overlaps(a: Any, b: Any, pad: float = 1.0) -> bool:
    apart_x = a.x1 + pad <= b.x0 or b.x1 + pad <= a.x0
    apart_y = a.y1 + pad <= b.y0 or b.y1 + pad <= a.y0
    return not (apart_x or apart_y)


def _label_peaks(
    ax: Any, renderer: Any, peaks: Any, channel: str, keep: Any, gid: str
) -> tuple[int, int]:
    """Label every peak ``keep(f)`` accepts; no two labels overlap, none reaches the title.

    Horizontal labels, the largest peak first, each just above its peak or,
    where that spot is taken, beside it or lifted in steps with a leader line;
    all inside the axes, so never on the title. A label that fits nowhere is
    left out (the peak table under the figure lists every peak). Returns
    (placed, left out).
    """
    from matplotlib.transforms import Bbox

    sub = peaks[peaks.channel == channel].sort_values("amplitude_m", ascending=False)
    frame = ax.get_window_extent(renderer)
    to_data = ax.transData.inverted()
    taken: list[Any] = []
    placed = left_out = 0
    for row in sub.itertuples():
        f, a = row.frequency, row.amplitude_m * UM
        if not keep(f):
            continue
        probe = ax.text(0, 0, row.component, fontsize=7)
        size = probe.get_window_extent(renderer)
        probe.remove()
        w, h = size.width + 2, size.height + 1
        px, py = ax.transData.transform((f, a))
        spot = None
        for lift in range(16):
            y0 = py + 3 + lift * (h + 1)
            for x0 in (px - w / 2, px + 3, px - w - 3):
                cand = Bbox.from_bounds(x0, y0, w, h)
                inside = frame.x0 + 1 <= cand.x0 and cand.x1 <= frame.x1 - 1
                inside = inside and cand.y1 <= frame.y1 - 1
                if inside and not any(_overlaps(cand, t) for t in taken):
                    spot = cand
                    break
            if spot is not None:
                break
        if spot is None:
            left_out += 1
            continue
        taken.append(spot)
        anchor = to_data.transform((spot.x0 + 1, spot.y0))
        lifted = spot.y0 > py + 4 or not (spot.x0 <= px <= spot.x1)
        ann = ax.annotate(
            row.component,
            (f, a),
            xytext=(float(anchor[0]), float(anchor[1])),
            textcoords="data",
            ha="left",
            va="bottom",
            fontsize=7,
            color=color(row.component),
            arrowprops={"arrowstyle": "-", "color": color(row.component), "lw": 0.5}
            if lifted
            else None,
        )
        ann.set_gid(f"{gid}-{placed}")
        placed += 1
    return placed, left_out


def _unit(spec: Spectrum) -> str:
    return "Hz" if spec.unit == "Hz" else "order (cycles per carrier revolution)"


def _headroom(ax: Any, a: np.ndarray) -> None:
    """The panel's own amplitude scale, with room above the tallest peak for labels."""
    top = float(np.nanmax(a)) if a.size and np.isfinite(a).any() else 0.0
    top = top if top > 0 else 1.0
    ax.set_ylim(0.0, 1.7 * top)  # an amplitude: no negative ticks


def spectra_panels(s: Spectra, scale: float) -> str:
    """Y and Z amplitude spectra in the paper's two bands (Fig. 5), peaks labelled.

    Every panel has its own amplitude scale: on the 0–60 µm axis of the low
    band, the 25–40 Hz band's sub-µm mesh peak would be invisible.
    """
    fig = figure(9.0, 5.6)
    axes = fig.subplots(2, 2)
    drawn = []
    for r, (spec, name) in enumerate(((s.y, "Y (horizontal)"), (s.z, "Z (vertical)"))):
        for c, (lo_hz, hi_hz) in enumerate(BANDS_HZ):
            lo, hi = lo_hz / scale, hi_hz / scale
            ax = axes[r][c]
            f, a = _pool(spec.frequency, spec.amplitude, lo, hi)
            ax.plot(f, a * UM, color=color("measured"), lw=0.8)[0].set_gid(f"spectra-line-{r}{c}")
            ax.patch.set_gid(f"spectra-axes-{r}{c}")
            ax.set_xlim(lo, hi)
            _headroom(ax, a * UM)
            ax.set_title(f"sun {name}, {lo_hz:g}–{hi_hz:g} Hz")
            ax.title.set_gid(f"spectra-title-{r}{c}")
            ax.set_xlabel(_unit(spec))
            ax.set_ylabel("amplitude (µm)")
            drawn.append((ax, spec.channel, lo, hi, f"spectra-label-{r}{c}"))
    renderer = _renderer(fig)
    for ax, channel, lo, hi, gid in drawn:
        _label_peaks(ax, renderer, s.peaks, channel, lambda f, lo=lo, hi=hi: lo <= f <= hi, gid)
    return svg(fig)


def whirl_panels(s: Spectra, scale: float) -> str:
    """Full spectrum of z + i·y: forward whirl right, backward left; own scale per panel."""
    fig = figure(9.0, 3.2)
    axes = fig.subplots(1, 2)
    spec = s.whirl
    drawn = []
    for k, (ax, (lo_hz, hi_hz)) in enumerate(zip(axes, ((0.0, 7.0), (25.0, 40.0)), strict=True)):
        lo, hi = lo_hz / scale, hi_hz / scale
        f, a = _pool(spec.frequency, spec.amplitude, -hi, hi, n=3000)
        keep = np.abs(f) >= lo
        f, a = f[keep], a[keep]
        for side in (f < 0, f > 0):  # a line per side: no stroke across the gap at 0
            ax.plot(f[side], a[side] * UM, color=color("measured"), lw=0.6)
        ax.axvline(0, color="#cccccc", lw=0.8)
        ax.set_xlim(-hi, hi)
        _headroom(ax, a * UM)
        band = f"|f| ≤ {hi_hz:g} Hz" if lo_hz == 0 else f"{lo_hz:g} ≤ |f| ≤ {hi_hz:g} Hz"
        ax.set_title(f"z + i·y, {band} (← backward | forward →)", fontsize=9)
        ax.title.set_gid(f"whirl-title-{k}")
        ax.set_xlabel(f"signed {_unit(spec)}")
        ax.set_ylabel("amplitude (µm)")
        drawn.append((ax, lo, hi, f"whirl-label-{k}"))
    renderer = _renderer(fig)
    for ax, lo, hi, gid in drawn:
        _label_peaks(
            ax, renderer, s.peaks, "whirl", lambda f, lo=lo, hi=hi: lo <= abs(f) <= hi, gid
        )
    return svg(fig)


def _window(t: np.ndarray, seconds: float) -> slice:
    n = int(np.searchsorted(t, t[0] + seconds))
    return slice(0, max(n, 2))


def orbit_plane(t, y, z, y_model, z_model, revolutions_s: float) -> str:
    """The orbit in the Y–Z plane over a few revolutions, measured against the model.

    The measured dots are drawn over the model line, which would hide them.
    """
    sl = _window(t, revolutions_s)
    fig = figure(4.6, 4.4)
    ax = fig.subplots()
    ax.plot(y_model[sl] * UM, z_model[sl] * UM, color=color("model"), lw=1.0, label="model")
    ax.plot(
        y[sl] * UM, z[sl] * UM, ".", ms=1.5, color=color("measured"), label="measured", zorder=3
    )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("sun Y, horizontal (µm)")
    ax.set_ylabel("sun Z, vertical (µm)")
    ax.set_title(f"orbit, first {revolutions_s:.0f} s")
    _legend_outside(ax, fontsize=8, markerscale=4)
    _tag_axes(fig, "orbit")
    return svg(fig)


def time_series(t, y, z, y_model, z_model, seconds: float, r2: tuple[float, float]) -> str:
    """Measured and model Y and Z against time (the paper's Fig. 8).

    The model is a wide light band and the thin grey measurement is drawn over
    it: both stay visible where they agree, and the band shows where they part.
    """
    sl = _window(t, seconds)
    fig = figure(9.0, 4.2)
    axes = fig.subplots(2, 1, sharex=True)
    for ax, meas, mod, name, q in zip(
        axes, (y, z), (y_model, z_model), ("Y", "Z"), r2, strict=True
    ):
        model = ax.plot(t[sl], mod[sl] * UM, color=MODEL_BAND, lw=2.6, label="model")[0]
        measured = ax.plot(
            t[sl], meas[sl] * UM, color=color("measured"), lw=0.6, label="measured", zorder=3
        )[0]
        model.set_gid(f"series-model-{name}")
        measured.set_gid(f"series-measured-{name}")
        ax.set_ylabel(f"sun {name} (µm)")
        ax.set_title(f"sun {name}: R² = {q:.4f}")
        _legend_outside(ax, fontsize=8)
    axes[-1].set_xlabel("time (s)")
    _tag_axes(fig, "series")
    return svg(fig)


# the component panels show this many periods of each component's own frequency
COMPONENT_PERIODS = 8


def component_window(frequency_hz: float, seconds: float) -> float:
    """Seconds shown for a component: a few of its periods, at most ``seconds``.

    One 30 s window for every panel shows 126 periods of sun_2p, a solid block.
    """
    if frequency_hz <= 0 or not math.isfinite(frequency_hz):
        return seconds
    return min(seconds, COMPONENT_PERIODS / frequency_hz)


def component_panels(
    t, filtered: list[tuple[str, float, np.ndarray, np.ndarray]], seconds: float
) -> str:
    """Each component over a few of its own periods: the band-filtered measurement and the term."""
    n = max(len(filtered), 1)
    fig = figure(9.0, 1.7 * n + 0.4)
    axes = np.atleast_1d(fig.subplots(n, 1))
    for ax, (comp, f, meas, mod) in zip(axes, filtered, strict=False):
        shown = component_window(f, seconds)
        sl = _window(t, shown)
        ax.plot(t[sl], mod[sl] * UM, color=color(comp), lw=1.4, label=f"model {comp}")[0].set_gid(
            f"component-model-{comp}"
        )
        ax.plot(
            t[sl],
            meas[sl] * UM,
            color=color("measured"),
            lw=0.7,
            label="filtered measurement",
            zorder=3,
        )
        ax.set_xlim(t[sl][0], t[sl][-1])
        ax.set_title(f"{comp}, {f:.4g} Hz: first {shown:.3g} s", loc="left", fontsize=9)
        ax.set_ylabel("Z (µm)")
        _legend_outside(ax, fontsize=7)
    axes[-1].set_xlabel("time (s)")
    _tag_axes(fig, "components")
    return svg(fig)


def buildup_panels(t, z, steps: list[tuple[str, np.ndarray, float]], seconds: float) -> str:
    """The equation built up term by term against the measurement (Fig. 9, bottom)."""
    sl = _window(t, seconds)
    n = max(len(steps), 1)
    fig = figure(9.0, 1.4 * n + 0.6)
    axes = np.atleast_1d(fig.subplots(n, 1, sharex=True))
    for ax, (label, model, r2) in zip(axes, steps, strict=False):
        ax.plot(t[sl], model[sl] * UM, color=color(label.split(" + ")[-1]), lw=1.4)
        ax.plot(t[sl], z[sl] * UM, color=color("measured"), lw=0.6, zorder=3)
        ax.set_title(f"+ {label.split(' + ')[-1]}: R² = {r2:.4f}", loc="left")
        ax.set_ylabel("Z (µm)")
    axes[-1].set_xlabel("time (s)")
    return svg(fig)


def pareto_plot(rows: list[dict[str, Any]], selected: int, best: int, paper: int | None) -> str:
    """Complexity against loss, log scale, with the selections marked."""
    fig = figure(6.5, 3.4)
    ax = fig.subplots()
    c = [r["complexity"] for r in rows]
    loss = [r["loss"] for r in rows]
    ax.step(c, loss, where="post", color="#bbbbbb", lw=0.8)
    ax.plot(c, loss, "o", color=color("model"), ms=4)
    for mark, comp, style in (("selected", selected, "*"), ("PySR best", best, "s")):
        for r in rows:
            if r["complexity"] == comp:
                ax.plot(
                    r["complexity"],
                    r["loss"],
                    style,
                    ms=12 if style == "*" else 8,
                    mfc="none",
                    mec="#d62728" if style == "*" else "#1f77b4",
                    label=mark,
                )
    if paper is not None:
        for r in rows:
            if r["complexity"] == paper:
                ax.plot(
                    r["complexity"],
                    r["loss"],
                    "D",
                    ms=9,
                    mfc="none",
                    mec="#2ca02c",
                    label="paper: simplest R² ≥ 0.97",
                )
    ax.set_yscale("log")
    ax.set_xlabel("complexity (PySR node count)")
    ax.set_ylabel("loss, MSE per channel (m²)")
    ax.set_title("Pareto front")
    _legend_outside(ax, fontsize=8)
    _tag_axes(fig, "pareto")
    return svg(fig)


def ablation_bars(terms: list[dict[str, Any]]) -> str:
    """Drop in R² when each term is left out (log scale)."""
    fig = figure(6.5, 0.35 * max(len(terms), 1) + 1.0)
    ax = fig.subplots()
    names = [t["component"] for t in terms][::-1]
    drops = [max(t["r2_drop"], 1e-12) for t in terms][::-1]
    ax.barh(names, drops, color=[color(n) for n in names])
    ax.set_xscale("log")
    ax.set_xlabel("ΔR² when the term is dropped")
    ax.set_title("term ablation")
    return svg(fig)


def kgamma_lines(t: np.ndarray, planet: np.ndarray, names: list[str], seconds: float) -> str:
    """ISO Kγ of each planet against time (the paper's Fig. 4 right)."""
    sl = _window(t, seconds)
    fig = figure(9.0, 2.8)
    ax = fig.subplots()
    for i, name in enumerate(names):
        ax.plot(t[sl], planet[sl, i], lw=0.8, label=f"planet {name}")
    ax.axhline(1.0, color="#cccccc", lw=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("Kγ (planet / mean planet)")
    ax.set_title("planet load share")
    _legend_outside(ax, fontsize=8)
    _tag_axes(fig, "kgamma")
    return svg(fig)


def pin_distribution(dist: np.ndarray, planets: list[str], rows: list[str], units: str) -> str:
    """Mean load of every gauge: the axial pin-load distribution (Fig. 4 left)."""
    n_p, n_r, n_g = dist.shape
    fig = figure(9.0, 2.8)
    ax = fig.subplots()
    width = 0.8 / n_p
    x = np.arange(n_r * n_g)
    for i, p in enumerate(planets):
        ax.bar(x + i * width, dist[i].ravel(), width, label=f"planet {p}")
    ax.set_xticks(
        x + 0.4 - width / 2, [f"{r}\n{g + 1}" for r in rows for g in range(n_g)], fontsize=7
    )
    ax.set_ylabel(f"mean gauge load ({units})")
    ax.set_title("axial pin-load distribution (upwind row first)")
    _legend_outside(ax, fontsize=8)
    _tag_axes(fig, "pins")
    return svg(fig)


_STATUS_COLOR = {
    "missing_in_simulation": "#d62728",
    "spurious_in_simulation": "#9467bd",
    "mismatched": "#ff7f0e",
    "agrees": "#2ca02c",
}


def gap_bars(where: list[dict[str, Any]]) -> str:
    """Measured − simulated per line and whirl (one pair), with 2-SE error bars."""
    rows = [w for w in where if w["channel"] == "orbit"]
    fig = figure(8.0, 0.32 * max(len(rows), 1) + 1.3)
    ax = fig.subplots()
    names = [f"{w['component']} ({w['whirl'][0]})" for w in rows][::-1]
    y = np.arange(len(names))
    ax.barh(
        y,
        [w["difference_m"] * UM for w in rows][::-1],
        0.7,
        xerr=[2 * w["difference_se_m"] * UM for w in rows][::-1],
        color=[_STATUS_COLOR[w["status"]] for w in rows][::-1],
        error_kw={"elinewidth": 1, "capsize": 2},
    )
    ax.set_yticks(y, names)
    ax.set_xscale("symlog", linthresh=0.1)
    ax.set_xlim(left=0.0)  # an absolute difference: no negative ticks
    ax.set_xlabel("|measured − simulated| µm (error bar: 2 SE)")
    from matplotlib.patches import Patch

    handles = [Patch(color=c, label=k.replace("_", " ")) for k, c in _STATUS_COLOR.items()]
    ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title("where the model departs (first pair)")
    return svg(fig)


def line_spectra(pair: Any) -> str:
    """Measured and simulated line amplitudes, forward (+f) and backward (−f) whirl."""
    fig = figure(9.0, 3.2)
    ax = fig.subplots()
    f = pair.frequency_hz
    for side, phasor, mk, col in (
        ("measured", pair.measured.phasor, "o", "#444444"),
        ("simulated", pair.simulated.phasor, "x", "#1f77b4"),
    ):
        x = np.concatenate([f, -f])
        a = np.concatenate([np.abs(phasor[:, 0]), np.abs(phasor[:, 1])]) * UM
        ax.vlines(x, 0, a, color=col, lw=1.2 if side == "measured" else 0.8, alpha=0.8)
        ax.plot(x, a, mk, color=col, ms=4, label=side)
    ax.set_yscale("symlog", linthresh=0.1)
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_xlabel("whirl frequency Hz (negative: backward)")
    ax.set_ylabel("amplitude µm")
    ax.set_title(f"lines of {pair.label.rsplit('/', 1)[-1]}")
    ax.legend(fontsize=8)
    return svg(fig)


def heldout_orbits(pair: Any, corrected: np.ndarray, revolutions: float = 2.0) -> str:
    """The held-out pair's deterministic orbits: measured, simulated, corrected simulation."""
    fig = figure(5.2, 5.2)
    ax = fig.subplots()
    q = np.array([t.order for t in pair.terms])
    theta = np.linspace(0, 2 * np.pi * revolutions, 1500)
    e = np.exp(1j * np.outer(theta, q))
    for label, ph, col, lw, ls in (
        ("measured", pair.measured.phasor, "#444444", 2.0, "-"),
        ("simulated", pair.simulated.phasor, "#1f77b4", 1.0, "--"),
        ("corrected", corrected, "#d62728", 1.0, "-"),
    ):
        w = e @ ph[:, 0] + np.conj(e) @ ph[:, 1]
        ax.plot(w.imag * UM, w.real * UM, label=label, color=col, lw=lw, ls=ls)
    ax.set_aspect("equal")
    ax.set_xlabel("Y µm")
    ax.set_ylabel("Z µm")
    ax.set_title("held-out orbit before and after")
    ax.legend(fontsize=8)
    return svg(fig)


def trend_lines(trends: Any, axis: tuple[str, str, str, float]) -> str:
    """Each component's amplitude (larger whirl) against the operating point that varies.

    ``axis`` is (column of ``trends``, name, unit, factor to that unit), from
    :func:`orbitsr.report.sections.trend_axis`: the non-torque load, speed or
    torque when the runs differ in it, the window start when they do not. Every
    window is a dot; the line joins the medians at each point.
    """
    column, name, unit, factor = axis
    fig = figure(9.0, 3.4)
    ax = fig.subplots()
    data = trends.assign(x=(trends[column] * factor).round(6), a=trends["larger_amplitude_m"] * UM)
    for comp, sub in data.groupby("component", sort=False):
        c = color(comp)
        ax.plot(sub["x"], sub["a"], "o", ms=3, color=c, alpha=0.6)
        median = sub.groupby("x")["a"].median()
        ax.plot(median.index, median.to_numpy(), "-", lw=1.2, color=c, label=comp)
    ax.set_yscale("log")
    ax.set_xlabel(f"{name} ({unit})")
    ax.set_ylabel("amplitude, larger whirl (µm)")
    ax.set_title(f"component amplitude against {name}")
    _legend_outside(ax, fontsize=7)
    _tag_axes(fig, "trend")
    return svg(fig)


def compare_bars(labels: list[str], components: list[str], amps: np.ndarray) -> str:
    """Grouped bars: each component's amplitude in every run (the paper's Fig. 7)."""
    fig = figure(9.0, 3.2)
    ax = fig.subplots()
    n = len(labels)
    width = 0.8 / max(n, 1)
    x = np.arange(len(components))
    for i, label in enumerate(labels):
        ax.bar(x + i * width, amps[i] * UM, width, label=label)
    ax.set_xticks(x + 0.4 - width / 2, components, rotation=20, fontsize=8)
    ax.set_ylabel("amplitude (µm)")
    ax.set_title("components by test case")
    _legend_outside(ax, fontsize=8)
    _tag_axes(fig, "compare")
    return svg(fig)


def law_panels(law: Any, x: np.ndarray, names: list[str]) -> str:
    """A component's amplitude (±2 SE) against each variable, and its selected law.

    With one variable the law is drawn over the span it was checked on for poles
    (twice the runs', the runs' own span shaded) with a band of ±2
    leave-one-run-out errors (the error to expect at an untested point);
    with several, the law's value at each run is marked beside the data.
    """
    data = law.data
    sel = law.selected
    fig = figure(3.6 * len(names) + 2.0, 3.0)  # the legend's room to the right
    axes = np.atleast_1d(fig.subplots(1, len(names)))
    amp, se = data.amplitude_m * UM, data.amplitude_se_m * UM
    top = float(np.max(amp + 2 * se))
    for j, (ax, name) in enumerate(zip(axes, names, strict=True)):
        ax.errorbar(x[:, j], amp, yerr=2 * se, fmt="o", ms=4, color="#444", label="runs ±2 SE")
        if sel is not None and len(names) == 1:
            lo, hi = x[:, 0].min(), x[:, 0].max()
            box = getattr(law, "checked_range", None)
            # drawn over the span it was checked on (twice the runs'), the runs' span shaded
            a, b = (lo - 0.25 * (hi - lo), hi + 0.25 * (hi - lo)) if box is None else box[0]
            grid = np.linspace(a, b, 400)[:, None]
            ax.axvspan(lo, hi, color="#f2f2f2", lw=0, zorder=0)
            with np.errstate(all="ignore"):
                curve = np.asarray(sel.predict(grid), float) * UM
            band = 2 * (sel.loo_rmse_m if math.isfinite(sel.loo_rmse_m) else 0.0) * UM
            ax.fill_between(grid[:, 0], curve - band, curve + band, color=MODEL_BAND, lw=0)
            ax.plot(grid[:, 0], curve, color=color(data.line), lw=1.5, label="law ±2 LOO")
            shown = curve[np.isfinite(curve)]
            if shown.size:
                top = max(top, float(np.max(shown + band)))
        elif sel is not None:
            ax.plot(x[:, j], np.asarray(sel.predict(x), float) * UM, "x", color="C3", label="law")
        ax.set_xlabel(name)
    for ax in axes:
        # an amplitude from 0 (a constant law must not look like a spread), with room
        # above the highest point so that none sits on the frame
        ax.set_ylim(0, 1.12 * top if top > 0 else 1.0)
    axes[0].set_ylabel(f"{data.line} {data.whirl} (µm)")
    _legend_outside(axes[-1], fontsize=7)
    _tag_axes(fig, f"law-{data.component}")
    return svg(fig)
