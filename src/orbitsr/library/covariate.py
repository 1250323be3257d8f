"""Lines whose amplitude follows a load within a run (issue 16 item 7).

When ``/loads/torque`` (or the speed) varies within a run, a line whose
amplitude follows it is, in a fixed-amplitude model, a comb of lines around
it: the modulation's sidebands. One more regressor per line says it better:

    w(t) ⊃ (F + F₁·x̃(t)) e^{+iφ(t)} + (B + B₁·x̃(t)) e^{−iφ(t)},
    x̃(t) = (x(t) − x̄) / x̄,

a *covariate term* whose phasors F₁, B₁ are the line's change per relative
change of the load: the slope is F₁/x̄ per unit of x. The load is smoothed
over a second (the line cannot follow faster than its own period anyway, and
the gauge's noise must not become a regressor). A load that varies by less
than :data:`MIN_VARIATION` (relative standard deviation of its 1 s means)
adds nothing.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from orbitsr.kinematics import Kinematics
from orbitsr.library.base import RegressorLibrary, Term
from orbitsr.run import Run

__all__ = ["COVARIATES", "MIN_VARIATION", "CovariateLibrary", "covariate_series"]

MIN_VARIATION = 0.02
COVARIATES = ("torque", "speed")


def covariate_series(run: Run, name: str) -> tuple[np.ndarray, float] | None:
    """x̃(t) of load ``name`` (smoothed over 1 s) and x̄, or None if it does not vary."""
    path = {"torque": "/loads/torque", "speed": "/speed/main_shaft"}[name]
    if path not in run:
        return None
    x = np.asarray(run[path], float)
    if x.ndim != 1 or x.size < 16:
        return None
    ok = np.isfinite(x)
    if ok.sum() < 16:
        return None
    x = np.interp(np.arange(x.size), np.flatnonzero(ok), x[ok])
    mean = float(x.mean())
    if mean == 0.0:
        return None
    width = max(1, round(run.sample_rate_hz))
    kernel = np.ones(width) / width
    smooth = np.convolve(
        np.pad(x, (width // 2, width - 1 - width // 2), mode="edge"), kernel, "valid"
    )
    blocks = smooth[: smooth.size - smooth.size % width].reshape(-1, width).mean(axis=1)
    if blocks.size < 2 or np.std(blocks) / abs(mean) < MIN_VARIATION:
        return None
    return (smooth - mean) / mean, mean


class CovariateLibrary(RegressorLibrary):
    """A base library plus, for every load that varies within ``run``, each of the
    base's kinematic lines with its amplitude following that load.

    Parameters
    ----------
    base : RegressorLibrary
    run : Run
        The run whose loads the terms follow (their envelopes are its samples).
    covariates : sequence of str
        Loads to try, of :data:`COVARIATES`.
    """

    def __init__(self, base: RegressorLibrary, run: Run, covariates: tuple[str, ...] = COVARIATES):
        self.base = base
        self.run = run
        self.covariates = covariates

    def terms(self, kin: Kinematics) -> list[Term]:
        terms = self.base.terms(kin)
        out = list(terms)
        for name in self.covariates:
            got = covariate_series(self.run, name)
            if got is None:
                continue
            values, mean = got
            envelope = (self.run.time, values)
            out += [
                dataclasses.replace(t, covariate=name, envelope=envelope, covariate_mean=mean)
                for t in terms
                if t.fixed_hz is None and t.covariate is None
            ]
        return out
