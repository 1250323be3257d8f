"""``orbitsr.discover(run)``: the sun-orbit equations of a run, checked and explained.

This is the library call behind ``orbitsr discover``. It validates the run,
builds the candidate terms, hands them to a search backend, and turns what
the backend found into a Pareto front, a selected equation with R², term
ablation, standard errors and the check against the paper's Eqs. 4–5.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from orbitsr.display import parameter_unit
from orbitsr.exceptions import DiscoverError
from orbitsr.io.jsonout import dump_json
from orbitsr.kinematics import Kinematics, alias_hz
from orbitsr.library.base import RegressorLibrary, Term, display_name
from orbitsr.library.covariate import CovariateLibrary
from orbitsr.library.kinematic import PAPER_COMPONENTS, KinematicLibrary, component_label
from orbitsr.library.modulation import as_sideband, modulation, term_labels
from orbitsr.pareto import ParetoFront, expression
from orbitsr.run import Run
from orbitsr.search import get_engine
from orbitsr.search.base import SearchBackend, SearchOutcome, SearchProblem
from orbitsr.search.embedded import drift_floor_hz
from orbitsr.search.linear import Data, Fit, Gram, residual
from orbitsr.search.noise import NoiseSpectrum
from orbitsr.threads import one_blas_thread
from orbitsr.verify.analytic import AnalyticCheck, check_analytic
from orbitsr.verify.metrics import (
    Goodness,
    TermStats,
    ablation,
    buildup,
    goodness,
    term_stats,
    total_sum_of_squares,
)

__all__ = ["DISCOVER_SCHEMA", "Discovery", "discover", "nearest_source", "orbit_data"]

logger = logging.getLogger(__name__)

DISCOVER_SCHEMA = "orbitsr.discover/1"
# Two lines are separable when the run holds this many beats of their difference.
RESOLUTION_CYCLES = 1.5
MIN_RPM = 0.1


@dataclass
class Discovery:
    """What :func:`discover` found.

    Attributes
    ----------
    run_name, engine : str
    seconds : float
        Wall time of the discovery.
    kinematics : Kinematics
    front : ParetoFront
    selected : Fit
        The model the engine judged present.
    goodness : Goodness
        R² jointly and per channel.
    stats : list of TermStats
        Phasors and standard errors of the selected terms.
    r2_drop : list of float
        Ablation: joint-R² drop when each selected term is left out.
    buildup_order, buildup_r2 : list
        Terms in order of importance and the R² as each is added (Fig. 9).
    analytic : AnalyticCheck
    noise_var : float
        Residual E|n|² per sample, m² (σ per channel = sqrt(noise_var / 2)).
    notes : list of str
    drift : Fit
        The slow baseline fitted beside the lines (Legendre coefficients in
        ``drift.drift``; none: an empty array), left out of ``selected`` and of
        every R²; :meth:`drift_at` evaluates it.
    """

    run_name: str
    engine: str
    seconds: float
    kinematics: Kinematics
    front: ParetoFront
    selected: Fit
    goodness: Goodness
    stats: list[TermStats]
    r2_drop: list[float]
    buildup_order: list[int]
    buildup_r2: list[float]
    analytic: AnalyticCheck
    noise_var: float
    n_samples_used: int
    notes: list[str] = field(default_factory=list)
    drift: Fit | None = None

    def drift_at(self, t: np.ndarray) -> np.ndarray:
        """The fitted slow drift (z + i·y, m) at run times ``t``; zeros without one."""
        return np.zeros(t.size, complex) if self.drift is None else self.drift.drift_at(t)

    @property
    def equations_(self) -> pd.DataFrame:
        """The Pareto front, shaped like PySR's ``equations_``."""
        return self.front.to_frame()

    @property
    def terms_(self) -> pd.DataFrame:
        """The selected terms, one row each (the JSON ``terms``)."""
        return pd.DataFrame(self._terms())

    @property
    def equation(self) -> tuple[str, str]:
        """The selected z and y expressions."""
        return expression(self.selected)

    def _terms(self) -> list[dict[str, Any]]:
        kin = self.kinematics
        out = []
        terms = list(self.selected.terms)
        span = self.n_samples_used / kin.sample_rate_hz
        for k, term in enumerate(terms):
            if term.component == "unexplained":
                # a line at a selected line ± k·1p is that line's modulation
                terms[k] = as_sideband(term, terms, kin, RESOLUTION_CYCLES / span) or term
        pairs = [(s.forward, s.backward) for s in self.stats]
        mods = modulation(terms, pairs, [s.forward_se for s in self.stats])
        for k, term in enumerate(terms):
            s = self.stats[k]
            row: dict[str, Any] = {
                "component": term.component,
                "term": term.name,
                "frequency_hz": term.frequency_hz(kin),
                "order": term.frequency_hz(kin) / abs(kin.carrier_hz),
                "amplitude_m": abs(s.forward),
                "phase_rad": float(np.angle(s.forward)),
                "amplitude_se_m": s.forward_se,
                "phase_se_rad": s.phase_se,
                "backward_amplitude_m": abs(s.backward),
                "backward_phase_rad": float(np.angle(s.backward)),
                "backward_amplitude_se_m": s.backward_se,
                "backward_phase_se_rad": s.backward_phase_se,
                "r2_drop": self.r2_drop[k],
            }
            row.update(term_labels(term, pairs[k], kin))
            if term.covariate is not None:
                # the line's change with a load: its own name, the line it belongs to
                mean = term.covariate_mean or 1.0
                row.update(
                    component=display_name(term),
                    line=term.component,
                    covariate=term.covariate,
                    covariate_mean=mean,
                    slope_per_unit_m=abs(s.forward) / abs(mean),
                    backward_slope_per_unit_m=abs(s.backward) / abs(mean),
                )
            elif row["component"] in mods and "parent" not in row:
                row["modulation"] = mods[row["component"]]
            if term.component == "unexplained":
                row["nearest"] = nearest_source(kin, term.frequency_hz(kin))
                row["locked_to"] = "time" if term.fixed_hz is not None else "shaft"
            out.append(row)
        return out

    def to_dict(self) -> dict[str, Any]:
        """The ``orbitsr.discover/1`` JSON document as Python objects."""
        kin = self.kinematics
        summary = kin.summary()
        a = self.analytic
        best = self.front.best()
        return {
            "schema": DISCOVER_SCHEMA,
            "run": self.run_name,
            "engine": self.engine,
            # how long it took is how it was made, not what was found
            "provenance": {"seconds": self.seconds},
            "n_samples_used": self.n_samples_used,
            "kinematics": {
                k: summary[k]
                for k in (
                    "carrier_hz",
                    "sun_hz",
                    "sun_rel_carrier_hz",
                    "planet_rel_carrier_hz",
                    "mesh_hz",
                )
            },
            "r2": self.goodness.r2,
            "r2_z": self.goodness.r2_z,
            "r2_y": self.goodness.r2_y,
            "noise_m": math.sqrt(self.noise_var / 2),
            "drift": self._drift(),
            "equation": {"z": self.equation[0], "y": self.equation[1]},
            "terms": self._terms(),
            "buildup": [
                {"component": self.selected.terms[k].component, "r2": r2}
                for k, r2 in zip(self.buildup_order, self.buildup_r2, strict=True)
            ],
            "pareto": [
                {
                    "complexity": e.complexity,
                    "loss": e.loss,
                    "score": e.score,
                    "r2": e.r2,
                    # the backend's own text where it gave one, as equations_ prints it
                    "expression": " ; ".join(
                        f"{c} = {x}" for c, x in zip("zy", self.front.expressions(e), strict=True)
                    ),
                    "components": e.components,
                }
                for e in self.front
            ],
            "selection": {
                "rule": "significance",
                "pysr_best": {"complexity": best.complexity, "components": best.components},
            },
            "analytic": {
                "parameters": a.parameters,
                "standard_errors": a.standard_errors,
                # SI unit of each parameter and of its standard error (the same)
                "units": {k: parameter_unit(k) for k in a.parameters},
                "whirl": a.whirl,
                "r2": a.r2,
                "matched": a.matched,
                "missing": a.missing,
                "extra": a.extra,
                "sympy_equal": a.sympy_equal,
                "sympy_check": None if a.identity is None else a.identity.to_dict(),
                "parameters_from": "Eqs. 4-5 and 1-2 fitted on the data (HAC standard errors)",
                "free_parameters": a.free_parameters,
                "eqs_4_5": None if a.constrained is None else a.constrained.to_dict(),
                "eqs_1_2": None if a.eqs_1_2 is None else a.eqs_1_2.to_dict(),
                "neglected_terms": a.neglected,
                "simplest_above_0_97": a.simplest_above_0_97,
                "members": a.members,
            },
            "notes": self.notes,
        }

    def _drift(self) -> dict[str, Any] | None:
        if self.drift is None or not self.drift.drift.size:
            return None
        d = self.drift.drift
        return {
            "basis": "Legendre P_1..P_L of time mapped from span_s to [-1, 1]",
            "order": int(d.size),
            "span_s": list(self.drift.span),
            "z_m": [float(c.real) for c in d],
            "y_m": [float(c.imag) for c in d],
        }

    def to_json(self, path: str | Path | None = None) -> str:
        """The JSON document; written atomically to ``path`` if given."""
        return dump_json(self.to_dict(), path)


def nearest_source(kin: Kinematics, frequency_hz: float, max_harmonic: int = 8) -> dict[str, Any]:
    """The kinematic line (source × harmonic) seen closest to ``frequency_hz``.

    Lines are compared where they are seen: at their alias above Nyquist, and
    for housing-fixed probes one order up (forward) or down (backward).
    """
    best: dict[str, Any] = {}
    shifts = (1.0, -1.0) if kin.frame == "fixed" else (0.0,)
    fc = abs(kin.carrier_hz)
    for name in kin.sources:
        for h in range(1, max_harmonic + 1):
            q = abs(kin.source(name).ratio) * h
            for shift in shifts:
                f = alias_hz(abs(q + shift) * fc, kin.sample_rate_hz)
                if not best or abs(f - frequency_hz) < abs(best["frequency_hz"] - frequency_hz):
                    best = {
                        "component": component_label(name, h),
                        "source": name,
                        "harmonic": h,
                        "frequency_hz": f,
                    }
    best["difference_hz"] = frequency_hz - best["frequency_hz"]
    return best


def orbit_data(run: Run, kin: Kinematics) -> Data:
    """The sun's complex displacement at the samples where both channels are valid."""
    valid = np.isfinite(run.sun_y) & np.isfinite(run.sun_z)
    if not valid.any():
        raise DiscoverError(
            f"{run.name}: /sun/y and /sun/z have no sample where both are valid "
            "(all NaN): there is no orbit to fit"
        )
    if valid.sum() < 16:
        raise DiscoverError(
            f"{run.name}: only {int(valid.sum())} samples have both sun channels: "
            "too few to fit an orbit"
        )
    w = run.sun_z[valid] + 1j * run.sun_y[valid]
    return Data(w=w, theta_c=kin.carrier_angle[valid], t=run.time[valid])


def _without_drift(outcome: SearchOutcome, data: Data) -> tuple[Data, Fit, Gram]:
    """The data with the selected model's slow drift taken out, the model without it,
    and the Gram matrix of its terms there (ablation and build-up refit from it).

    By the normal equations, the lines fitted beside a drift are exactly the
    least-squares lines of the detrended data, so every later step (R²,
    ablation, Eqs. 4-5) sees the orbit and not the baseline. The Gram matrix
    comes from the search's own when it has one (by algebra, no pass).
    """
    model, gram = outcome.selected, outcome.gram
    selected = replace(model, drift=np.zeros(0, complex))
    if gram is not None and gram.drift_order >= model.drift.size:
        flat = gram.detrended(model.drift)
        return flat.data, selected, flat.restrict(selected.terms)
    if model.drift.size:
        data = data.with_w(data.w - model.drift_at(data.t))
    return data, selected, Gram(data, selected.terms)


def _noise_level(data: Data, res: np.ndarray, kin: Kinematics) -> Callable[[Term], float]:
    """E|n|² of the final residual ``res`` near each term's frequency (coloured-noise SEs)."""
    fs = kin.sample_rate_hz
    spec = NoiseSpectrum(data, res, fs, drift_floor_hz(data, fs))
    return lambda term: spec.whirl_level(term.frequency_hz(kin))


def _candidates(
    terms: list[Term], kin: Kinematics, duration: float, notes: list[str]
) -> list[Term]:
    """Seek lines above Nyquist at their alias, drop unresolvable ones.

    Refuses a run too short to separate two of the paper's sources.
    """
    nyquist = kin.sample_rate_hz / 2
    kept: list[Term] = []
    aliases: list[str] = []
    # a line's slope with a load shares the line's frequency: it goes with its line
    slopes = [t for t in terms if t.covariate is not None]
    terms = [t for t in terms if t.covariate is None]
    for term in terms:
        f = term.frequency_hz(kin)  # where it is seen: the alias of a line above Nyquist
        aliased = term.aliased_from_hz(kin)
        if 2 * (nyquist - f) * duration < RESOLUTION_CYCLES:
            # at Nyquist e^{+iφ} and e^{-iφ} are one column: the whirls cannot be told apart
            notes.append(
                f"{term.component} ({term.true_hz(kin):.3f} Hz) is seen at Nyquist "
                f"({nyquist:g} Hz): left out"
            )
            continue
        clash = next(
            (k for k in kept if abs(k.frequency_hz(kin) - f) * duration < RESOLUTION_CYCLES), None
        )
        if f * duration < RESOLUTION_CYCLES:
            clash_name = "the constant offset"
        elif clash is not None:
            clash_name = clash.component
        else:
            if aliased is not None:
                aliases.append(f"{display_name(term)} {aliased:.3f} -> {f:.3f} Hz")
            kept.append(term)
            continue
        other_f = 0.0 if clash is None else clash.frequency_hz(kin)
        need = RESOLUTION_CYCLES / max(abs(f - other_f), 1e-12)
        if (
            term.component in PAPER_COMPONENTS
            and aliased is None
            and (clash is None or clash.component in PAPER_COMPONENTS)
        ):
            raise DiscoverError(
                f"the run is too short to separate {term.component} ({f:.4g} Hz) from "
                f"{clash_name} ({other_f:.4g} Hz): it lasts {duration:.4g} s, they need at "
                f"least {need:.4g} s"
            )
        notes.append(
            f"{term.component} ({f:.4g} Hz) left out: within the resolution of "
            f"{clash_name}; a run of {need:.4g} s would separate them"
        )
    if aliases:
        notes.append(
            f"above Nyquist ({nyquist:g} Hz), sought at their aliases (no anti-alias filter "
            "assumed): " + ", ".join(aliases)
        )
    lines = {(k.component, round(k.order, 9), k.sideband_order) for k in kept}
    kept += [s for s in slopes if (s.component, round(s.order, 9), s.sideband_order) in lines]
    return kept


@one_blas_thread
def discover(
    run: Run,
    *,
    engine: str | SearchBackend = "embedded",
    max_terms: int = 10,
    seed: int = 0,
    library: RegressorLibrary | None = None,
    time_budget_s: float | None = None,
) -> Discovery:
    """Discover the sun-orbit equation of ``run``.

    Parameters
    ----------
    run : Run
        From :func:`orbitsr.open_run` or the simulator.
    engine : str or SearchBackend
        A registered backend name (``"embedded"``, the default) or an instance.
    max_terms : int
        Largest number of terms (besides the constant offset) on the front.
    seed : int
        Passed to stochastic backends; the embedded engine is deterministic.
    library : RegressorLibrary, optional
        Candidate terms; default :class:`~orbitsr.library.KinematicLibrary`.
    time_budget_s : float, optional
        Wall-time budget for engines that take one (PySR, Operon).

    Returns
    -------
    Discovery
    """
    start = time.perf_counter()
    if isinstance(max_terms, bool) or not isinstance(max_terms, int) or max_terms < 1:
        raise DiscoverError(f"max_terms must be a whole number >= 1, got {max_terms!r}")
    backend = engine if isinstance(engine, SearchBackend) else get_engine(engine)()
    kin = Kinematics.from_run(run)
    if abs(kin.carrier_rpm) < MIN_RPM:
        raise DiscoverError(
            f"{run.name}: the main shaft turns at {kin.carrier_rpm:.3g} rpm on average: "
            f"discovery needs the shaft turning (at least {MIN_RPM} rpm)"
        )
    notes: list[str] = []
    data = orbit_data(run, kin)
    dropped = run.n_samples - data.n
    if dropped:
        notes.append(f"{dropped} samples with a sun-channel dropout were left out of the fit")
    # a load that varies within the run: every line may also follow it (issue 16 item 7)
    lib = CovariateLibrary(KinematicLibrary(), run) if library is None else library
    terms = _candidates(lib.terms(kin), kin, run.duration_s, notes)
    problem = SearchProblem(
        data=data,
        kin=kin,
        terms=tuple(terms),
        max_terms=max_terms,
        seed=seed,
        time_budget_s=time_budget_s,
    )
    outcome = backend.search(problem)
    notes.extend(outcome.notes)
    data, selected, gram = _without_drift(outcome, data)
    drift = outcome.selected if outcome.selected.drift.size else None
    tss = total_sum_of_squares(data)
    front = ParetoFront(outcome.models, kin, tss)
    res = residual(data, selected)  # one pass: the SEs' noise levels and R²
    stats = term_stats(selected, outcome.noise_var, data, _noise_level(data, res, kin))
    drops = ablation(data, selected, gram)
    order = sorted(range(len(selected.terms)), key=lambda k: -drops[k])
    analytic = check_analytic(selected, kin, data, front, stats)
    notes.extend(analytic.notes)
    return Discovery(
        run_name=run.name,
        engine=backend.name,
        seconds=time.perf_counter() - start,
        kinematics=kin,
        front=front,
        selected=selected,
        goodness=goodness(data, selected, res),
        stats=stats,
        r2_drop=drops,
        buildup_order=order,
        buildup_r2=buildup(data, selected, order, gram),
        analytic=analytic,
        noise_var=outcome.noise_var,
        n_samples_used=data.n,
        notes=notes,
        drift=drift,
    )
