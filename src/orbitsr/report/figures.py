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


def _label_peaks(ax: Any, peaks: Any, channel: str, lo: float, hi: float) -> None:
    sub = peaks[peaks.channel == channel]
    for row in sub.itertuples():
        f = row.frequency
        if not (lo <= f <= hi):
            continue
        ax.annotate(
            row.component,
            (f, row.amplitude_m * UM),
            textcoords="offset points",
            xytext=(0, 4),
            ha="center",
            fontsize=7,
            color=color(row.component),
            rotation=90,
            va="bottom",
        )


def _unit(spec: Spectrum) -> str:
    return "Hz" if spec.unit == "Hz" else "order (cycles per carrier revolution)"


def spectra_panels(s: Spectra, scale: float) -> str:
    """Y and Z amplitude spectra in the paper's two bands (Fig. 5), peaks labelled."""
    fig = figure(9.0, 5.2)
    axes = fig.subplots(2, 2, sharey="row")
    for r, (spec, name) in enumerate(((s.y, "Y (horizontal)"), (s.z, "Z (vertical)"))):
        for c, (lo_hz, hi_hz) in enumerate(BANDS_HZ):
            lo, hi = lo_hz / scale, hi_hz / scale
            ax = axes[r][c]
            f, a = _pool(spec.frequency, spec.amplitude, lo, hi)
            ax.plot(f, a * UM, color=color("measured"), lw=0.8)
            _label_peaks(ax, s.peaks, spec.channel, lo, hi)
            ax.set_xlim(lo, hi)
            ax.set_title(f"sun {name}, {lo_hz:g}–{hi_hz:g} Hz")
            ax.set_xlabel(_unit(spec))
            ax.set_ylabel("amplitude (µm)")
            ax.margins(y=0.25)
    return svg(fig)


def whirl_panels(s: Spectra, scale: float) -> str:
    """Full spectrum of z + i·y: forward whirl right, backward left."""
    fig = figure(9.0, 2.8)
    axes = fig.subplots(1, 2)
    spec = s.whirl
    for ax, (lo_hz, hi_hz) in zip(axes, ((0.0, 7.0), (25.0, 40.0)), strict=True):
        hi = hi_hz / scale
        f, a = _pool(spec.frequency, spec.amplitude, -hi, hi, n=3000)
        if lo_hz > 0:
            keep = np.abs(f) >= lo_hz / scale
            f, a = f[keep], a[keep]
        ax.plot(f, a * UM, ".", ms=1.2, color=color("measured"))
        _label_peaks(ax, s.peaks, "whirl", -hi, hi)
        ax.axvline(0, color="#cccccc", lw=0.8)
        ax.set_xlim(-hi, hi)
        ax.set_title(f"z + i·y, |f| ≤ {hi_hz:g} Hz (← backward | forward →)")
        ax.set_xlabel(f"signed {_unit(spec)}")
        ax.set_ylabel("amplitude (µm)")
        ax.margins(y=0.25)
    return svg(fig)


def _window(t: np.ndarray, seconds: float) -> slice:
    n = int(np.searchsorted(t, t[0] + seconds))
    return slice(0, max(n, 2))


def orbit_plane(t, y, z, y_model, z_model, revolutions_s: float) -> str:
    """The orbit in the Y–Z plane over a few revolutions, measured against the model."""
    sl = _window(t, revolutions_s)
    fig = figure(4.6, 4.4)
    ax = fig.subplots()
    ax.plot(y[sl] * UM, z[sl] * UM, ".", ms=1.5, color=color("measured"), label="measured")
    ax.plot(y_model[sl] * UM, z_model[sl] * UM, color=color("model"), lw=1.0, label="model")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("sun Y, horizontal (µm)")
    ax.set_ylabel("sun Z, vertical (µm)")
    ax.set_title(f"orbit, first {revolutions_s:.0f} s")
    ax.legend(loc="upper right", fontsize=8)
    return svg(fig)


def time_series(t, y, z, y_model, z_model, seconds: float, r2: tuple[float, float]) -> str:
    """Measured and model Y and Z against time (the paper's Fig. 8)."""
    sl = _window(t, seconds)
    fig = figure(9.0, 4.2)
    axes = fig.subplots(2, 1, sharex=True)
    for ax, meas, mod, name, q in zip(
        axes, (y, z), (y_model, z_model), ("Y", "Z"), r2, strict=True
    ):
        ax.plot(t[sl], meas[sl] * UM, color=color("measured"), lw=0.6, label="measured")
        ax.plot(t[sl], mod[sl] * UM, color=color("model"), lw=1.0, label="model")
        ax.set_ylabel(f"sun {name} (µm)")
        ax.set_title(f"sun {name}: R² = {q:.4f}")
        ax.legend(loc="upper right", fontsize=8, ncols=2)
    axes[-1].set_xlabel("time (s)")
    return svg(fig)


def component_panels(t, filtered: list[tuple[str, np.ndarray, np.ndarray]], seconds: float) -> str:
    """Each component: the measurement band-filtered around it against the model term."""
    sl = _window(t, seconds)
    n = max(len(filtered), 1)
    fig = figure(9.0, 1.5 * n + 0.6)
    axes = np.atleast_1d(fig.subplots(n, 1, sharex=True))
    for ax, (comp, meas, mod) in zip(axes, filtered, strict=False):
        ax.plot(
            t[sl], meas[sl] * UM, color=color("measured"), lw=0.8, label="filtered measurement"
        )
        ax.plot(t[sl], mod[sl] * UM, color=color(comp), lw=1.0, label=f"model {comp}")
        ax.set_ylabel("Z (µm)")
        ax.legend(loc="upper right", fontsize=7, ncols=2)
    axes[-1].set_xlabel("time (s)")
    return svg(fig)


def buildup_panels(t, z, steps: list[tuple[str, np.ndarray, float]], seconds: float) -> str:
    """The equation built up term by term against the measurement (Fig. 9, bottom)."""
    sl = _window(t, seconds)
    n = max(len(steps), 1)
    fig = figure(9.0, 1.4 * n + 0.6)
    axes = np.atleast_1d(fig.subplots(n, 1, sharex=True))
    for ax, (label, model, r2) in zip(axes, steps, strict=False):
        ax.plot(t[sl], z[sl] * UM, color=color("measured"), lw=0.6)
        ax.plot(t[sl], model[sl] * UM, color=color(label.split(" + ")[-1]), lw=1.0)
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
    ax.legend(fontsize=8)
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
    ax.legend(fontsize=8, ncols=len(names))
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
    ax.legend(fontsize=8, ncols=n_p)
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
    ax.set_xlabel("|measured − simulated| µm (error bar: 2 SE)")
    from matplotlib.patches import Patch

    handles = [Patch(color=c, label=k.replace("_", " ")) for k, c in _STATUS_COLOR.items()]
    ax.legend(handles=handles, fontsize=7, loc="lower right")
    ax.set_title("where the model departs (first training pair)")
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


def trend_lines(trends: Any) -> str:
    """Each component's amplitude (larger whirl) against window start, one line per run."""
    fig = figure(9.0, 3.4)
    ax = fig.subplots()
    amp = np.maximum(trends["amplitude_m"], trends["backward_amplitude_m"]) * UM
    for (run, comp), sub in trends.assign(a=amp).groupby(["run", "component"], sort=False):
        ax.plot(
            sub["start_s"],
            sub["a"],
            "o-",
            ms=3,
            lw=1,
            color=color(comp),
            label=f"{comp}" if run == trends["run"].iloc[0] else None,
        )
    ax.set_yscale("log")
    ax.set_xlabel("window start (s)")
    ax.set_ylabel("amplitude (µm)")
    ax.set_title("component amplitude over time")
    ax.legend(fontsize=7, ncols=4)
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
    ax.legend(fontsize=8)
    return svg(fig)
