"""The report's sections: a registry of context functions, one template each.

A section is added by writing a function decorated with ``@section(name,
title)`` that returns its template's context (or None when the report has no
data for it) and a template ``templates/sections/<name>.html.j2``. Nothing
else changes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from orbitsr import headline
from orbitsr.comparison import Comparison
from orbitsr.discovery import Discovery
from orbitsr.display import (
    PAPER_TERMS,
    angle,
    length,
    quantity,
    whirl_label,
)
from orbitsr.kinematics import Kinematics
from orbitsr.loadshare import LoadShare
from orbitsr.pareto import complexity, sympy_channels
from orbitsr.report import figures
from orbitsr.report.mathml import mathml, paper_equations
from orbitsr.report.style import color
from orbitsr.run import Run
from orbitsr.signal import Spectra, band_filter, spectra
from orbitsr.signal.spectra import fill_gaps

__all__ = ["SECTIONS", "ReportInputs", "Section", "section"]

# the time window shown in time-domain figures
SHOW_SECONDS = 30.0


@dataclass
class ReportInputs:
    """Everything a section may draw on; missing parts leave their sections out."""

    run: Run
    discovery: Discovery | None = None
    loadshare: LoadShare | None = None
    comparison: Comparison | None = None
    gap: Any = None  # orbitsr.diagnose.GapResult
    batch: Any = None  # orbitsr.batch.BatchResult
    laws: Any = None  # orbitsr.law.Laws
    provenance: dict[str, Any] = field(default_factory=dict)
    _cache: dict[str, Any] = field(default_factory=dict)

    @property
    def kin(self) -> Kinematics:
        if "kin" not in self._cache:
            self._cache["kin"] = Kinematics.from_run(self.run)
        return self._cache["kin"]

    @property
    def spectra(self) -> Spectra:
        if "spectra" not in self._cache:
            self._cache["spectra"] = spectra(self.run)
        return self._cache["spectra"]

    def model_terms(self) -> list[tuple[str, np.ndarray]]:
        """Each selected term's contribution to w = z + i·y at every sample."""
        if "terms" not in self._cache:
            d = self.discovery
            if d is None:
                raise ValueError("the model's terms need a discovery")
            model, theta, t = d.selected, self.kin.carrier_angle, self.run.time
            parts = [("offset", np.full(self.run.n_samples, model.offset))]
            for k, term in enumerate(model.terms):
                parts.append((term.component, model.contribution(k, theta, t)))
            self._cache["terms"] = parts
        return self._cache["terms"]

    def model(self) -> np.ndarray:
        return sum((p for _, p in self.model_terms()), np.zeros(self.run.n_samples, complex))

    def measured(self) -> np.ndarray:
        """The measured w = z + i·y less the slow drift discovery fitted beside the lines,
        so the traces compare what the model and its R² describe."""
        w = self.run.sun_z + 1j * self.run.sun_y
        return w if self.discovery is None else w - self.discovery.drift_at(self.run.time)


@dataclass(frozen=True)
class Section:
    name: str
    title: str
    build: Callable[[ReportInputs], dict[str, Any] | None]

    @property
    def template(self) -> str:
        return f"sections/{self.name}.html.j2"


SECTIONS: list[Section] = []


def section(
    name: str, title: str
) -> Callable[[Callable[[ReportInputs], dict[str, Any] | None]], Any]:
    """Register a section (in definition order)."""

    def register(fn: Callable[[ReportInputs], dict[str, Any] | None]) -> Any:
        SECTIONS.append(Section(name, title, fn))
        return fn

    return register


def _names(terms: Any) -> list[str]:
    """Unique readable names: the two mesh sidebands become ``mesh_sideband_minus_1p``
    and ``mesh_sideband_plus_1p`` (the gap's naming) instead of one name twice."""
    from orbitsr.diagnose.decompose import line_key

    return [line_key(t) for t in terms]


@section("summary", "Summary")
def _summary(inp: ReportInputs) -> dict[str, Any] | None:
    d = inp.discovery
    if d is None:
        return None
    doc = d.to_dict()
    z, y = sympy_channels(d.selected, d.kinematics)
    a = doc["analytic"]
    p, se = a["parameters"], a["standard_errors"]
    rows = [
        {
            "component": comp,
            "color": color(comp),
            "amp": amp,
            "phase": ph,
            "amplitude": length(p.get(amp), se.get(amp)),
            "phase_text": angle(p.get(ph), se.get(ph)),
            "whirl": whirl_label(a, comp),
        }
        for amp, ph, comp in PAPER_TERMS
    ]
    alpha = inp.run.gearbox.pressure_angle_deg
    e_c = p.get("E_C")
    return {
        "headline": headline.discovery(doc),
        "doc": doc,
        # E_C (Eqs. 4-5 write E_C cos α) reads larger than carrier_1p's amplitude: say why
        "e_c_note": None
        if e_c is None
        else f"E_C is the carrier_1p amplitude / cos α (α = {alpha:g}°, the pressure angle): "
        f"{e_c * np.cos(np.radians(alpha)) * 1e6:.3f} µm / cos {alpha:g}° = {e_c * 1e6:.3f} µm.",
        "equation_z": mathml("z_µm", z, scale=1e6),
        "equation_y": mathml("y_µm", y, scale=1e6),
        "paper": paper_equations(),
        "rows": rows,
    }


@section("kinematics", "Kinematics")
def _kinematics(inp: ReportInputs) -> dict[str, Any] | None:
    if inp.laws is not None and inp.discovery is None:
        return None  # a laws report leads with the laws; each law gives its frequency
    table = inp.kin.table().reset_index()
    return {
        "rows": table.to_dict("records"),
        "rpm": inp.kin.carrier_rpm,
        "gearbox": inp.run.gearbox.to_dict(),
    }


@section("spectra", "Spectra")
def _spectra(inp: ReportInputs) -> dict[str, Any] | None:
    if inp.laws is not None and inp.discovery is None:
        return None  # a laws report leads with the laws, not the first run's spectrum
    s = inp.spectra
    scale = 1.0 if not s.order_tracked else abs(inp.kin.carrier_hz)
    peaks = s.peaks[s.peaks.channel == "whirl"].sort_values("frequency_hz")
    return {
        "spectra": figures.spectra_panels(s, scale),
        "whirl": figures.whirl_panels(s, scale),
        "order_tracked": s.order_tracked,
        "peaks": [{**r, "color": color(r["component"])} for r in peaks.to_dict("records")],
    }


@section("orbit", "Orbit and time series")
def _orbit(inp: ReportInputs) -> dict[str, Any] | None:
    if inp.discovery is None:
        return None
    w, m = inp.model(), inp.measured()
    t, run = inp.run.time, inp.run
    g = inp.discovery.goodness
    revs = min(run.duration_s, 3.0 / max(abs(inp.kin.carrier_hz), 1e-9))
    drift = inp.discovery.drift
    return {
        "drift_order": 0 if drift is None else int(drift.drift.size),
        "orbit": figures.orbit_plane(t, m.imag, m.real, w.imag, w.real, revs),
        "series": figures.time_series(
            t,
            m.imag,
            m.real,
            w.imag,
            w.real,
            min(SHOW_SECONDS, run.duration_s),
            (g.r2_y, g.r2_z),
        ),
    }


@section("components", "Components and build-up")
def _components(inp: ReportInputs) -> dict[str, Any] | None:
    d = inp.discovery
    if d is None or not d.selected.terms:
        return None
    run, kin = inp.run, inp.kin
    names = _names(d.selected.terms)
    terms = [(names[k], part) for k, (_, part) in enumerate(inp.model_terms()[1:])]
    z = fill_gaps(run.sun_z)
    filtered = []
    for k in d.buildup_order[:5]:
        comp, contribution = terms[k]
        f = d.selected.terms[k].frequency_hz(kin)
        half = min(0.15, 0.45 * f)
        if f + half >= run.sample_rate_hz / 2:
            continue  # no room for a band filter below Nyquist
        meas = band_filter(z, run.sample_rate_hz, f, half)
        filtered.append((comp, f, meas, contribution.real))
    steps, acc = [], np.full(run.n_samples, d.selected.coef[0])
    for n, k in enumerate(d.buildup_order[:6]):
        acc = acc + terms[k][1]
        steps.append(
            (
                " + ".join(terms[j][0] for j in d.buildup_order[: n + 1]),
                acc.real.copy(),
                d.buildup_r2[n],
            )
        )
    window = min(SHOW_SECONDS, run.duration_s)
    return {
        "components": figures.component_panels(run.time, filtered, window),
        "buildup": figures.buildup_panels(run.time, run.sun_z, steps, window),
    }


@section("pareto", "Pareto front")
def _pareto(inp: ReportInputs) -> dict[str, Any] | None:
    d = inp.discovery
    if d is None:
        return None
    doc = d.to_dict()
    selected = complexity(d.selected.terms)
    best = doc["selection"]["pysr_best"]["complexity"]
    paper = (doc["analytic"]["simplest_above_0_97"] or {}).get("complexity")
    names = [_names(e.model.terms) for e in d.front]
    rows = [
        {
            **r,
            "components": names[k],
            "mark": ("selected " if r["complexity"] == selected else "")
            + ("PySR best " if r["complexity"] == best else "")
            + ("paper rule" if r["complexity"] == paper else ""),
        }
        for k, r in enumerate(doc["pareto"])
    ]
    return {"figure": figures.pareto_plot(doc["pareto"], selected, best, paper), "rows": rows}


@section("ablation", "Ablation and the analytic check")
def _ablation(inp: ReportInputs) -> dict[str, Any] | None:
    d = inp.discovery
    if d is None or not d.selected.terms:
        return None
    doc = d.to_dict()
    names = _names(d.selected.terms)
    terms = [
        {
            **t,
            "component": names[k],
            "color": color(t["component"]),
            "forward": length(t["amplitude_m"], t["amplitude_se_m"]),
            "phase": angle(t["phase_rad"], t["phase_se_rad"]),
            "backward": length(t["backward_amplitude_m"], t.get("backward_amplitude_se_m")),
        }
        for k, t in enumerate(doc["terms"])
    ]
    a = doc["analytic"]
    parameters = [
        {"name": k, "text": quantity(v, a["standard_errors"].get(k), a["units"][k])}
        for k, v in a["parameters"].items()
    ]
    return {
        "figure": figures.ablation_bars(terms),
        "terms": terms,
        "analytic": a,
        "parameters": parameters,
    }


@section("loadshare", "Planet load share")
def _loadshare(inp: ReportInputs) -> dict[str, Any] | None:
    ls = inp.loadshare
    if ls is None:
        return None
    doc = ls.to_dict()
    return {
        "headline": headline.loadshare(doc),
        "doc": doc,
        "kgamma": figures.kgamma_lines(
            inp.run.time, ls.planet, ls.planets, min(120.0, inp.run.duration_s)
        ),
        "pins": figures.pin_distribution(ls.distribution, ls.planets, ls.rows, ls.units),
    }


@section("compare", "Test cases")
def _compare(inp: ReportInputs) -> dict[str, Any] | None:
    c = inp.comparison
    if c is None:
        return None
    doc = c.to_dict()
    labels = [r["label"] for r in doc["runs"]]
    amps = np.array(
        [[r["components"][k]["amplitude_m"] for k in c.components] for r in doc["runs"]]
    )
    return {
        "headline": headline.comparison(doc),
        "figure": figures.compare_bars(labels, c.components, amps),
        "doc": doc,
        # amplitude ± SE of every run and component, in one unit per cell
        "cells": {
            r["run"]: {
                k: length(v["amplitude_m"], v.get("amplitude_se_m"))
                for k, v in r["components"].items()
            }
            for r in doc["runs"]
        },
        "components": c.components,
        "colors": {k: color(k) for k in c.components},
    }


@section("gap", "Sim-to-real gap")
def _gap(inp: ReportInputs) -> dict[str, Any] | None:
    if inp.gap is None:
        return None
    from orbitsr.report.gapfig import budget_bars

    result = inp.gap
    doc = result.to_dict()
    pairs = result.pairs
    first = [w for w in doc["where"] if w["pair"] == pairs[0].label]
    departs = [w for w in first if w["channel"] == "orbit" and w["status"] != "agrees"]
    ev, sel = result.evaluator, result.selection
    orbit = ""
    if ev is not None and sel is not None and sel.design.folds:
        train, held = sel.design.folds[-1]
        fit = ev.fit(sel.recommended.model, train)
        orbit = figures.heldout_orbits(pairs[held[0]], ev.corrected(fit, held[0]))
    a = doc["answer"]
    names = ", ".join(m["effect"] for m in a["missing_effects"]) or "no catalogued missing effect"
    title = (
        f"{names}: orbit gap {a['before_m'] * 1e6:.2f} → {a['after_m'] * 1e6:.2f} µm "
        f"({a['figure']} figure)"
    )
    return {
        "doc": doc,
        "title": title,
        "headline": f"Sim-to-real gap: {title}",
        "where": sorted(departs, key=lambda w: -w["difference_m"])[:16],
        "figure": figures.gap_bars(first),
        "budget": budget_bars(doc["budget"]),
        "spectra": [figures.line_spectra(p) for p in pairs[:3]],
        "orbit": orbit,
        "causes": [c for c in doc["causes"] if c["probability"] >= 0.01 or c["recommended"]],
    }


@section("batch", "Trends across runs and windows")
def _batch(inp: ReportInputs) -> dict[str, Any] | None:
    if inp.batch is None:
        return None
    trends = inp.batch.trends()
    doc = inp.batch.to_dict()
    if not len(trends):
        return {
            "headline": headline.batch(trends, doc["rows"]),
            "doc": doc,
            "figure": "",
            "axis": None,
            "table": None,
            "failures": inp.batch.failures,
        }
    axis = headline.trend_axis(trends)
    table = headline.trend_rows(trends, axis)
    for row in table["rows"]:
        row["color"] = color(row["component"])
    _, name, unit, _ = axis
    return {
        "headline": headline.batch(trends, doc["rows"]),
        "doc": doc,
        "figure": figures.trend_lines(trends, axis),
        "axis": {"name": name, "unit": unit},
        "table": table,
        "failures": inp.batch.failures,
    }


@section("laws", "Laws across operating points")
def _laws(inp: ReportInputs) -> dict[str, Any] | None:
    if inp.laws is None:
        return None
    import sympy as sp

    from orbitsr.law.names import SYMBOLS, amplitude_symbol, legend, range_text
    from orbitsr.report.mathml import mathml

    result = inp.laws
    doc = result.to_dict()
    names = result.variables
    # MathML reads an underscore as a subscript ("non" sub "torque…"): each variable is
    # written as its symbol (F, T, n, M), named in the legend beside the laws
    short = {sp.Symbol(v, real=True): sp.Symbol(SYMBOLS.get(v, v), real=True) for v in names}
    x = result.table.matrix()
    order = sorted(range(len(doc["runs"])), key=lambda i: tuple(doc["runs"][i][v] for v in names))
    laws = []
    for law, d in zip(result.laws, doc["laws"], strict=True):
        sel = law.selected
        amp = amplitude_symbol(d)
        laws.append(
            {
                "doc": d,
                "figure": figures.law_panels(law, x, names),
                "equation": ""
                if sel is None
                else mathml(amp, sel.expression.xreplace(short), scale=1e6),
                "support": ""
                if d["support"] is None
                else "; ".join(range_text(v, *d["support"][v]) for v in names),
                "checked": ""
                if d["checked_range"] is None
                else "; ".join(range_text(v, *d["checked_range"][v]) for v in names),
                "rows": [d["data"][i] for i in order],
            }
        )
    found = [d for d in doc["laws"] if d.get("law_um")]
    head = (
        f"Laws across {len(doc['runs'])} runs: "
        + "; ".join(f"{d['component']} = {d['law_um']}" for d in found[:3])
        if found
        else f"Laws across {len(doc['runs'])} runs: no component varies beyond its SEs"
    )
    return {
        "doc": doc,
        "headline": head,
        "laws": laws,
        "names": names,
        "legend": legend(names),
        "runs": [doc["runs"][i] for i in order],
    }


@section("provenance", "Provenance")
def _provenance(inp: ReportInputs) -> dict[str, Any] | None:
    return {"items": inp.provenance}
