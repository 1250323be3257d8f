"""A measured and a simulated run decomposed into the same components.

Both runs are fitted on the same kinematic terms (the union of what discovery
finds in either), so every component has a forward and a backward phasor in
each; the simulated run's main-shaft moments (``/loads/bending_*``) are
decomposed on the same terms, for effects that act through structural
compliance; and the load share of each run is summarised per planet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from orbitsr.discover import discover, orbit_data
from orbitsr.exceptions import GapError
from orbitsr.kinematics import Kinematics
from orbitsr.library.base import Term
from orbitsr.loadshare import load_share
from orbitsr.run import Run
from orbitsr.search.linear import Data, fit

__all__ = ["GapError", "Pair", "Phasors", "check_pair", "decompose", "split_in_time"]

SPEED_TOLERANCE = 0.01


Phasors = dict[str, tuple[complex, complex]]


@dataclass
class Pair:
    """Component phasors of a measured and a simulated run of one operating point.

    Attributes
    ----------
    orders : dict of component to order
    measured, simulated : Phasors
        (forward, backward) of every component, m.
    moments : Phasors
        The simulated run's main-shaft moment phasors on the same terms, N·m
        (empty if it has no bending loads).
    load_m, load_s : dict
        Load-share summaries: ``kgamma:<planet>`` (mean ISO Kγ),
        ``cycle:<planet>`` (1p cycle of ISO Kγ, complex), ``row_ratio``.
    noise_m, noise_s : float
        Residual σ per channel of each run, m.
    se : float
        Standard error of a phasor, m (the larger run's).
    origin : float
        Carrier angle at the runs' first sample, rad, relative to the training
        pair's: a phasor fixed to the shaft reads F·e^{iqΔ} in a run that
        starts Δ further round. 0 for separate runs that start at the same
        shaft position (as a model driven by the measured loads does); the
        angle at the split for the held-out part of a run split in time.
    """

    orders: dict[str, float]
    frequencies: dict[str, float]
    measured: Phasors
    simulated: Phasors
    moments: Phasors
    load_m: dict[str, complex]
    load_s: dict[str, complex]
    noise_m: float
    noise_s: float
    se: float
    origin: float = 0.0
    notes: list[str] = field(default_factory=list)

    def with_simulated(self, simulated: Phasors, load_s: dict[str, complex]) -> Pair:
        return replace(self, simulated=simulated, load_s=load_s)


def check_pair(measured: Run, simulated: Run) -> None:
    """Refuse runs of different gearboxes, sample rates or speeds (beyond 1 %)."""
    diff = measured.gearbox.difference(simulated.gearbox)
    if diff is not None:
        key, mine, theirs = diff
        raise GapError(
            f"{simulated.name} models another gearbox than {measured.name}: /gearbox {key} "
            f"is {theirs} there and {mine} in the measurement"
        )
    if measured.sample_rate_hz != simulated.sample_rate_hz:
        raise GapError(
            f"{simulated.name} is sampled at {simulated.sample_rate_hz:g} Hz, {measured.name} "
            f"at {measured.sample_rate_hz:g} Hz: resample the simulation to match"
        )
    rm = Kinematics.from_run(measured).carrier_rpm
    rs = Kinematics.from_run(simulated).carrier_rpm
    if abs(rs - rm) > SPEED_TOLERANCE * abs(rm):
        raise GapError(
            f"{simulated.name} runs at {rs:.4g} rpm, {measured.name} at {rm:.4g} rpm: "
            f"a gap diagnosis needs the same operating point (within {SPEED_TOLERANCE:.0%})"
        )


def _truncate(run: Run, n: int) -> Run:
    data = {p: (a if a.ndim == 0 else a[:n]) for p, a in run.data.items()}
    return run.with_data(data=data)


def overlap(measured: Run, simulated: Run, notes: list[str]) -> tuple[Run, Run]:
    """Both runs cut to their common length (saying so)."""
    n = min(measured.n_samples, simulated.n_samples)
    if measured.n_samples != simulated.n_samples:
        notes.append(
            f"the runs differ in length ({measured.n_samples} and {simulated.n_samples} "
            f"samples): the first {n} of each are compared"
        )
    return _truncate(measured, n), _truncate(simulated, n)


def split_in_time(run: Run, fraction: float = 0.6) -> tuple[Run, Run, float]:
    """The first ``fraction`` of a run, the rest (re-timed from 0), and the carrier
    angle at the split (the rest's phase origin)."""
    n = run.n_samples
    k = int(n * fraction)
    origin = float(Kinematics.from_run(run).carrier_angle[k])
    first = {p: (a if a.ndim == 0 else a[:k]) for p, a in run.data.items()}
    rest = {p: (a if a.ndim == 0 else a[k:]) for p, a in run.data.items()}
    return run.with_data(data=first), run.with_data(data=rest), origin


def _phasors(data: Data, terms: list[Term]) -> tuple[Phasors, float, float]:
    model = fit(data, terms)
    out = {
        t.component + _suffix(terms, t): (
            complex(model.coef[1 + 2 * k]),
            complex(model.coef[2 + 2 * k]),
        )
        for k, t in enumerate(terms)
    }
    dof = max(data.n - model.coef.size, 1)
    var = model.rss / dof
    se = math.sqrt(var * float(model.inv_gram_diag[1:].max()) / 2) if terms else 0.0
    return out, math.sqrt(var / 2), se


def _suffix(terms: list[Term], t: Term) -> str:
    same = [u for u in terms if u.component == t.component]
    return "" if len(same) == 1 else f" ({t.name})"


def _loads(run: Run) -> dict[str, complex]:
    if "/planet_bearing/tangential" not in run:
        return {}
    doc = load_share(run).to_dict()
    out: dict[str, complex] = {}
    for p in doc["planets"]:
        k = doc["kgamma_planet"][p]
        out[f"kgamma:{p}"] = k["mean"]
        c = k["cyclic_1p"]
        out[f"cycle:{p}"] = c["amplitude"] * np.exp(1j * c["phase_rad"])
    if doc["upwind_over_downwind"] is not None:
        out["row_ratio"] = doc["upwind_over_downwind"]
    return out


def terms_of(runs: list[Run]) -> list[Term]:
    """The kinematic terms discovery finds in any of ``runs`` (each order once)."""
    by_order: dict[float, Term] = {}
    for run in runs:
        for t in discover(run).selected.terms:
            if t.component != "unexplained":
                by_order.setdefault(round(t.order, 9), t)
    return sorted(by_order.values(), key=lambda t: t.order)


def decompose(measured: Run, simulated: Run, terms: list[Term], origin: float = 0.0) -> Pair:
    """Both runs (and the simulated moments) on ``terms``."""
    kin_m, kin_s = Kinematics.from_run(measured), Kinematics.from_run(simulated)
    m, noise_m, se_m = _phasors(orbit_data(measured, kin_m), terms)
    s, noise_s, se_s = _phasors(orbit_data(simulated, kin_s), terms)
    moments: Phasors = {}
    if "/loads/bending_y" in simulated and "/loads/bending_z" in simulated:
        w = simulated["/loads/bending_z"] + 1j * simulated["/loads/bending_y"]
        ok = np.isfinite(w)
        data = Data(w=w[ok], theta_c=kin_s.carrier_angle[ok], t=simulated.time[ok])
        moments, _, _ = _phasors(data, terms)
    keys = list(m)
    return Pair(
        orders={k: t.order for k, t in zip(keys, terms, strict=True)},
        frequencies={k: t.frequency_hz(kin_m) for k, t in zip(keys, terms, strict=True)},
        measured=m,
        simulated=s,
        moments=moments,
        load_m=_loads(measured),
        load_s=_loads(simulated),
        noise_m=noise_m,
        noise_s=noise_s,
        se=max(se_m, se_s),
        origin=origin,
    )
