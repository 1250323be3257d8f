"""Fit combinations of causes on the training pairs, score them on the held-out pairs.

A model is a set of causes (at most one variant per effect and kind, at most
one angle offset). Its parameters are fitted on the training pairs by
least squares weighted with each phasor's standard error (linear in every
parameter but the angle offset's, which is found by an outer search:
variable projection). It is scored on the held-out pairs by the χ² of the
gap that remains, in the units of the best model's over-dispersion ĉ (the
model errors no cause removes, QAIC-style), plus ln(n) per fitted parameter:
a free phasor per line never beats a two-parameter cause that carries over.

The search: the best combination of model-error causes (angle offset,
parameter errors, spurious lines); for every missing effect, the best model
that contains it; then the recommended combination, grown greedily from the
best of those while the score improves by more than ``MIN_GAIN``; of the
models within ``TIE`` of it, the one leaving the smallest absolute gap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from orbitsr.diagnose.causes import Cause, Column, Context
from orbitsr.diagnose.decompose import Pair

__all__ = ["MIN_GAIN", "ModelFit", "Ranking", "Search", "rank"]

MIN_GAIN = 6.0  # score units: BIC's "strong evidence"
TIE = 2.0  # score units within which two models are equally supported
MIN_Z = 3.0  # a missing effect's parameters must stand this many SE clear of zero
# a mis-sized effect's gain this many from 1: an effect the model already has needs
# less evidence to be resized than an absent one to be added
MIN_Z_GAIN = 2.0
VAR_FLOOR = 1e-18  # (1 nm)²: a noise-free simulation still has rounding


@dataclass
class ModelFit:
    """One combination of causes, fitted and scored."""

    causes: tuple[Cause, ...]
    theta: np.ndarray
    theta_se: np.ndarray
    x: np.ndarray
    chi2_train: float
    chi2_held: float
    n_params: int
    corrected: dict[str, np.ndarray]  # pair label -> corrected simulated phasors (K, 2)
    corrected_load: dict[str, dict[str, complex]]
    score: float = math.inf
    flags: list[str] = field(default_factory=list)

    def linear(self, cause: Cause) -> slice:
        """Where ``cause``'s linear parameters sit in ``theta`` (causes in model order)."""
        j = 0
        for c in self.causes:
            lin = c.n_params - len(c.nonlinear)
            if c is cause:
                return slice(j, j + lin)
            j += lin
        raise KeyError(cause.key)

    def parameters(self, cause: Cause) -> dict[str, tuple[float, float]]:
        """{name: (value, se)} of ``cause`` in this model."""
        # x belongs to the one nonlinear cause; others have no nonlinear names
        out = {n: (float(v), float("nan")) for n, v in zip(cause.nonlinear, self.x, strict=False)}
        sl = self.linear(cause)
        for name, v, se in zip(
            cause.param_names[len(cause.nonlinear) :],
            self.theta[sl],
            self.theta_se[sl],
            strict=True,
        ):
            out[name] = (float(v), float(se))
        return out


def _conflicts(a: Cause, b: Cause) -> bool:
    if a.kind == "angle_offset" and b.kind == "angle_offset":
        return True
    return a.effect == b.effect


def _weights(var: np.ndarray) -> np.ndarray:
    return 1.0 / np.sqrt(np.maximum(var, VAR_FLOOR))


def _load_var(pair: Pair, key: str) -> float:
    return pair.measured.load[key][1] + pair.simulated.load[key][1]


def _load_diff(pair: Pair, key: str) -> complex:
    return pair.measured.load[key][0] - pair.simulated.load[key][0]


@dataclass
class _Weighted:
    """One pair's observations, weighted once: orbit cells then load keys."""

    orbit_w: np.ndarray  # (K*2,)
    load_keys: list[str]
    load_w: np.ndarray
    load_d: np.ndarray

    def stack(self, cols: list[Column]) -> np.ndarray:
        out = np.empty((self.orbit_w.size + len(self.load_keys), len(cols)), complex)
        n = self.orbit_w.size
        for j, c in enumerate(cols):
            out[:n, j] = c.orbit.ravel() * self.orbit_w
            if self.load_keys:
                out[n:, j] = [c.load.get(k, 0.0) for k in self.load_keys]
                out[n:, j] *= self.load_w
        return out


class Search:
    """Evaluate models of causes on fixed training and held-out pairs.

    Parameters
    ----------
    train, held : list of Pair
    ctx : Context
    """

    def __init__(self, train: list[Pair], held: list[Pair], ctx: Context) -> None:
        self.train, self.held, self.ctx = train, held, ctx
        keys = ctx.load_keys
        self.load_keys = {
            p.label: [k for k in keys if k in p.measured.load and k in p.simulated.load]
            for p in (*train, *held)
        }
        for p in (*train, *held):
            self.load_keys[p.label] = [
                k for k in self.load_keys[p.label] if math.isfinite(_load_var(p, k))
            ]
        self.n_train = sum(2 * (p.difference.size + len(self.load_keys[p.label])) for p in train)
        self.set_model_error(0.0, 0.0)

    def set_model_error(
        self, orbit_var: float, load_var: float, relative_var: float = 0.0
    ) -> None:
        """Weights 1/(SE² + τ² + ρ²|S|²): the model errors no cause removes.

        τ² (absolute) and ρ² (relative to the simulated line) are per-axis
        variances estimated from the best model's held-out residual (method of
        moments), so a line's χ² is its gap in units of its own standard error
        where that dominates, and of the model's typical line error where that does.
        """
        self.tau2 = (orbit_var, load_var)
        self.rho2 = relative_var
        self.weighted = {
            p.label: _Weighted(
                orbit_w=_weights(
                    p.difference_var + orbit_var + relative_var * np.abs(p.simulated.phasor) ** 2
                ).ravel(),
                load_keys=self.load_keys[p.label],
                load_w=np.array(
                    [
                        _weights(np.array(_load_var(p, k) + load_var))
                        for k in self.load_keys[p.label]
                    ]
                ),
                load_d=np.array([_load_diff(p, k) for k in self.load_keys[p.label]], complex),
            )
            for p in (*self.train, *self.held)
        }
        self.columns: dict[tuple[str, str], np.ndarray] = {}
        self.angles: dict[str, np.ndarray] = {}
        self.cache: dict[frozenset[str], ModelFit] = {}

    def model_error(self, fit: ModelFit) -> tuple[float, float, float]:
        """(orbit τ², load τ², ρ²) from ``fit``'s held-out residual, per axis.

        The orbit's excess |R|²/2 − SE² is regressed on |S|² (non-negative
        least squares): an absolute floor and a share of each line's size.
        """
        excess, size, load = [], [], []
        for p in self.held:
            r = p.measured.phasor - fit.corrected[p.label]
            excess.append(np.abs(r.ravel()) ** 2 / 2 - p.difference_var.ravel())
            size.append(np.abs(p.simulated.phasor.ravel()) ** 2)
            for k, v in fit.corrected_load[p.label].items():
                load.append(abs(p.measured.load[k][0] - v) ** 2 / 2 - _load_var(p, k))
        t_load = max(float(np.mean(load)), 0.0) if load else 0.0
        if not excess:
            return 0.0, t_load, 0.0
        e, sz = np.concatenate(excess), np.concatenate(size)
        a = np.stack([np.ones_like(sz), sz], axis=1)
        (tau2, rho2), _ = optimize.nnls(a, e)
        return float(tau2), t_load, float(rho2)

    # -- one model ---------------------------------------------------------
    def _system(
        self, causes: tuple[Cause, ...], pair: Pair, x: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(weighted target, weighted columns) of ``pair`` for parameters after ``x``."""
        s = pair.simulated.phasor
        wt = self.weighted[pair.label]
        nl = next((c for c in causes if c.nonlinear), None)
        u = s if nl is None or nl.transform is None else nl.transform(pair, x)
        const = np.zeros_like(s) if nl is None else u - s
        blocks = []
        for c in causes:
            if c is nl and c.gain_column:
                blocks.append(wt.stack([Column(u)]))  # the gain multiplies the turned model
                const = -s
            elif c.uses_simulation and nl is not None:
                blocks.append(wt.stack(c.build(pair, u, self.ctx)))
            else:
                key = (c.key, pair.label)
                if key not in self.columns:
                    self.columns[key] = wt.stack(c.build(pair, u, self.ctx))
                blocks.append(self.columns[key])
        target = np.concatenate(
            [((pair.difference - const).ravel() * wt.orbit_w), wt.load_d * wt.load_w]
        )
        cols = np.concatenate(blocks, axis=1) if blocks else np.zeros((target.size, 0), complex)
        return target, cols

    def _solve(
        self, causes: tuple[Cause, ...], x: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
        rows = [self._system(causes, p, x) for p in self.train]
        b = np.concatenate([r[0] for r in rows])
        a = np.concatenate([r[1] for r in rows])
        br = np.concatenate([b.real, b.imag])
        ar = np.concatenate([a.real, a.imag])
        if ar.shape[1]:
            # columns differ by orders of magnitude (a gain, a compliance in m/(N·m))
            scale = np.linalg.norm(ar, axis=0)
            scale[scale == 0] = 1.0
            theta, *_ = np.linalg.lstsq(ar / scale, br, rcond=None)
            theta = theta / scale
        else:
            theta = np.zeros(0)
        resid = br - ar @ theta
        return theta, resid, float(resid @ resid), ar

    def evaluate(self, causes: tuple[Cause, ...]) -> ModelFit:
        key = frozenset(c.key for c in causes)
        if key in self.cache:
            return self.cache[key]
        nl = next((c for c in causes if c.nonlinear), None)
        x = np.zeros(len(nl.nonlinear) if nl else 0)
        if nl is not None:
            x = self._outer(causes, nl)
        theta, _, chi2, ar = self._solve(causes, x)
        k = ar.shape[1] + x.size
        scale = np.linalg.norm(ar, axis=0)
        scale[scale == 0] = 1.0
        a_s = ar / scale
        try:
            # the weights hold the model error (τ, ρ): no further over-dispersion factor
            cov = np.linalg.inv(a_s.T @ a_s)
            se = np.sqrt(np.maximum(np.diag(cov), 0.0)) / scale
        except np.linalg.LinAlgError:
            se = np.full(theta.size, np.nan)
        chi2_held, corrected, corrected_load = 0.0, {}, {}
        for p in (*self.train, *self.held):
            target, cols = self._system(causes, p, x)
            r = target - cols @ theta if cols.shape[1] else target
            if p.role == "heldout":
                chi2_held += float(np.sum(np.abs(r) ** 2))
            # corrected simulation: measured − (remaining difference)
            k_orbit = p.difference.size
            wt = self.weighted[p.label]
            remaining = (r[:k_orbit] / wt.orbit_w).reshape(p.difference.shape)
            corrected[p.label] = p.measured.phasor - remaining
            corrected_load[p.label] = {
                k: p.measured.load[k][0] - r[k_orbit + i] / wt.load_w[i]
                for i, k in enumerate(wt.load_keys)
            }
        fit = ModelFit(
            causes=causes,
            theta=theta,
            theta_se=se,
            x=x,
            chi2_train=chi2,
            chi2_held=chi2_held,
            n_params=k,
            corrected=corrected,
            corrected_load=corrected_load,
        )
        fit.score = self.score(fit)
        fit.flags = self._flags(fit)
        self.cache[key] = fit
        return fit

    def _outer(self, causes: tuple[Cause, ...], nl: Cause) -> np.ndarray:
        """The angle offset's nonlinear parameters (variable projection).

        The landscape ripples with the highest order (the mesh, q ≈ 99), so the
        variant alone is searched on a grid first; a combination starts from there.
        """

        def resid(x: np.ndarray) -> np.ndarray:
            return self._solve(causes, x)[1]

        if nl.key not in self.angles:
            alone = (nl,)
            lo, hi = self._bounds(nl)
            grids = []
            for name, edge in zip(nl.nonlinear, hi, strict=True):
                # half a turn of the shaft or half a carrier period, strictly inside the bounds
                span = 0.999 * (edge / 2 if name in ("start_time_s", "shaft_angle_rad") else edge)
                grids.append(np.linspace(-span, span, 73 if len(nl.nonlinear) == 1 else 25))
            points = np.array(np.meshgrid(*grids)).reshape(len(grids), -1).T
            costs = [float(self._solve(alone, p)[2]) for p in points]
            best: np.ndarray | None = None
            best_cost = math.inf
            for i in np.argsort(costs)[:3]:
                out = optimize.least_squares(
                    lambda x: self._solve(alone, x)[1], points[i], bounds=(lo, hi)
                )
                if out.cost < best_cost:
                    best, best_cost = out.x, out.cost
            assert best is not None
            self.angles[nl.key] = np.asarray(best, float)
        x0 = self.angles[nl.key]
        if len(causes) == 1:
            return x0
        lo, hi = self._bounds(nl)
        return np.asarray(optimize.least_squares(resid, x0, max_nfev=12, bounds=(lo, hi)).x, float)

    def _bounds(self, nl: Cause) -> tuple[np.ndarray, np.ndarray]:
        """A signal phase beyond ±π/2 is a sign of the gain: keep the gain positive."""
        fc = min(abs(p.frequency_hz[0] / p.terms[0].order) for p in self.train)
        span = {
            "start_time_s": 1.0 / fc,
            "signal_phase_rad": math.pi / 2,
            "probe_angle_rad": math.pi / 2,
        }
        hi = np.array([span.get(n, 2 * math.pi) for n in nl.nonlinear])
        return -hi, hi

    def score(self, fit: ModelFit) -> float:
        """Held-out χ² plus ln(n) per fitted parameter (BIC).

        Removing lines the measurement lacks is no fit to the training pair (its
        one parameter is an attenuation between 0 and 1), so it costs nothing.
        """
        k = sum(c.n_params for c in fit.causes if c.kind != "spurious_in_simulation")
        return fit.chi2_held + k * math.log(max(self.n_train, 2))

    # -- physics checks ----------------------------------------------------
    def _flags(self, fit: ModelFit) -> list[str]:
        """Reasons a model's causes are not physics, or change nothing (empty: none)."""
        out = []
        for cause in fit.causes:
            if cause.kind == "parameter_error":
                # a gain within noise of 1 changes nothing: recommending it would be
                # rewarding a parameter for the noise it happens to fit
                z = self._z(fit, cause)
                if z < MIN_Z_GAIN:
                    out.append(f"{cause.effect}'s gain stands only {z:.1f} standard errors from 1")
                continue
            if cause.kind != "missing_effect":
                continue
            z = self._z(fit, cause)
            if z < MIN_Z:
                out.append(
                    f"{cause.effect}'s parameters stand only {z:.1f} standard errors from zero"
                )
            if cause.effect == "gravity":
                value = fit.parameters(cause).get("sun_sag_m", (0.0, 0.0))[0]
                if value < 0:
                    out.append("gravity would point up")
        return out

    def absolute_gap(self, fit: ModelFit) -> float:
        """Σ over held-out pairs of |measured − corrected|², m²."""
        return float(
            sum(np.sum(np.abs(p.measured.phasor - fit.corrected[p.label]) ** 2) for p in self.held)
        )

    @staticmethod
    def _z(fit: ModelFit, cause: Cause) -> float:
        """Largest |parameter| / SE of an additive cause in ``fit``."""
        sl = fit.linear(cause)
        th, se = fit.theta[sl], fit.theta_se[sl]
        ok = se > 0
        return float(np.max(np.abs(th[ok]) / se[ok])) if ok.any() else math.inf

    def _contribution(self, fit: ModelFit, cause: Cause) -> dict[str, np.ndarray]:
        """The orbit correction of one additive cause in each pair, m."""
        theta = fit.theta[fit.linear(cause)]
        out: dict[str, np.ndarray] = {}
        for p in (*self.train, *self.held):
            cols = cause.build(p, p.simulated.phasor, self.ctx)
            out[p.label] = sum(
                (t * col.orbit for t, col in zip(theta, cols, strict=True)),
                np.zeros_like(p.simulated.phasor),
            )
        return out


@dataclass
class Ranking:
    """What the search found.

    ``empty``: no cause; ``best_for``: for every cause, the best model that
    contains it; ``recommended``: the best model overall.
    """

    empty: ModelFit
    best_for: dict[str, ModelFit]
    recommended: ModelFit


def _greedy(
    search: Search, start: tuple[Cause, ...], pool: list[Cause], physical: bool = True
) -> ModelFit:
    """Add causes from ``pool`` while the score improves by more than MIN_GAIN."""
    current = search.evaluate(start)
    while True:
        best: ModelFit | None = None
        for c in pool:
            if c in current.causes or any(_conflicts(c, d) for d in current.causes):
                continue
            f = search.evaluate((*current.causes, c))
            if physical and f.flags:
                continue
            need = 0.0 if c.kind == "spurious_in_simulation" else MIN_GAIN
            if f.score < current.score - need and (best is None or f.score < best.score):
                best = f
        if best is None:
            return current
        current = best


def rank(search: Search, missing: list[Cause], nuisance: list[Cause]) -> Ranking:
    """Search the models, twice: the second pass weighted with the first's model error."""
    for attempt in range(2):
        empty = search.evaluate(())
        base = _greedy(search, (), nuisance)
        for m in missing:
            _greedy(search, (m,), nuisance, physical=False)
            with_base = (m, *[c for c in base.causes if not _conflicts(c, m)])
            _greedy(search, with_base, nuisance, physical=False)
        qualified = [f for f in search.cache.values() if not f.flags]
        start = min(qualified, key=lambda f: f.score)
        recommended = _greedy(search, start.causes, [*missing, *nuisance])
        if attempt == 0:
            search.set_model_error(*search.model_error(recommended))
    # Models the held-out χ² cannot tell apart (within TIE of the best) are equally
    # supported; of those, recommend the one leaving the smallest absolute gap (m).
    ties = [f for f in search.cache.values() if not f.flags and f.score <= recommended.score + TIE]
    recommended = min(ties, key=lambda f: (search.absolute_gap(f), f.score))
    best_for: dict[str, ModelFit] = {}
    for fit in search.cache.values():
        for c in fit.causes:
            have = best_for.get(c.key)
            if have is None or (bool(have.flags), have.score) > (bool(fit.flags), fit.score):
                best_for[c.key] = fit
    return Ranking(empty=empty, best_for=best_for, recommended=recommended)
