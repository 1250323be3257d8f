"""Fit a model of causes on some pairs, predict others: the cross-validated likelihood.

A model is a set of causes (at most one variant per effect, at most one angle
offset). On the pairs that *fit* it, its parameters are found by least squares
weighted with 1/(SE² + τ² + ρ²|S|²) per phasor cell: SE the phasor's own
estimation error, τ² an absolute and ρ² a relative (to the simulated line)
model error that no cause removes. τ and ρ belong to the model: they are
estimated from the model's residual on the fitting pairs (method of moments,
inflated by n/(n − p) for the parameters fitted), never from the pairs it is
then judged on. On the pairs that *judge* it, the prediction's Gaussian
log-likelihood under that same error model is its predictive score: a model
that explains more leaves a smaller τ and scores better on both the residual
and the normaliser.

:class:`Evaluator` owns the pairs' observations (orbit cells then load-share
quantities, unweighted) and caches each cause's columns per pair; a
:class:`Fit` is one model fitted on one set of pairs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import optimize

from orbitsr.diagnose.cause import Cause, Column, Context
from orbitsr.diagnose.decompose import Pair

__all__ = ["VAR_FLOOR", "Evaluator", "Fit", "Model", "conflicts"]

VAR_FLOOR = 1e-18  # (1 nm)²: a noise-free simulation still has rounding
RANK_RCOND = 1e-9  # singular values below this share of the largest: rank-deficient
SCORING_STEPS = 12  # Fisher-scoring steps of the model error's likelihood
PASSES = 1  # re-estimations of the model error after the first fit

Model = tuple[Cause, ...]


def conflicts(a: Cause, b: Cause) -> bool:
    """Two variants of one effect or group, or two angle offsets, never share a model."""
    if a.kind == "angle_offset" and b.kind == "angle_offset":
        return True
    return a.effect == b.effect or bool(a.group and a.group == b.group)


def model_key(model: Model) -> frozenset[str]:
    return frozenset(c.key for c in model)


@dataclass
class Fit:
    """One model fitted on the pairs ``train`` (indices into the evaluator's pairs).

    ``theta``: the linear parameters in model order; ``theta_se``: their
    standard errors (NaN where the fitting pairs cannot determine them:
    ``rank_deficient``); ``x``: the angle offset's nonlinear parameters;
    ``tau2``, ``rho2``, ``tau2_load``: the model error fitted with it.
    """

    model: Model
    train: tuple[int, ...]
    theta: np.ndarray
    theta_se: np.ndarray
    x: np.ndarray
    tau2: float
    rho2: float
    tau2_load: float
    rank_deficient: bool
    n_params: int

    def linear(self, cause: Cause) -> slice:
        """Where ``cause``'s linear parameters sit in ``theta``."""
        j = 0
        for c in self.model:
            lin = c.n_params - len(c.nonlinear)
            if c.key == cause.key:
                return slice(j, j + lin)
            j += lin
        raise KeyError(cause.key)

    def parameters(self, cause: Cause) -> dict[str, tuple[float, float]]:
        """{name: (value, se)} of ``cause`` (a nonlinear parameter's SE is not computed)."""
        out = {n: (float(v), float("nan")) for n, v in zip(cause.nonlinear, self.x, strict=False)}
        sl = self.linear(cause)
        names = cause.param_names[len(cause.nonlinear) :]
        for name, v, se in zip(names, self.theta[sl], self.theta_se[sl], strict=True):
            out[name] = (float(v), float(se))
        return out


@dataclass
class _Obs:
    """One pair's observations: orbit cells (K·2) then load keys, unweighted."""

    d: np.ndarray  # measured − simulated, complex
    var: np.ndarray  # per-axis estimation variance
    s2: np.ndarray  # |simulated|² (0 for load quantities)
    orbit: np.ndarray  # bool: an orbit cell
    keys: list[str]


class Evaluator:
    """Fit and judge models of causes on the pairs of one diagnosis.

    Parameters
    ----------
    pairs : list of Pair
        Every pair of the diagnosis, on the same terms.
    ctx : Context
        What the pairs say (which lines are present, the load keys).
    """

    def __init__(self, pairs: list[Pair], ctx: Context) -> None:
        self.pairs, self.ctx = pairs, ctx
        self.obs = [self._observe(p) for p in pairs]
        self._cols: dict[tuple[str, int], np.ndarray] = {}
        self._fits: dict[tuple[frozenset[str], tuple[int, ...], Any], Fit] = {}
        self._angles: dict[tuple[str, tuple[int, ...]], np.ndarray] = {}
        self._start: dict[tuple[int, ...], tuple[float, float, float]] = {}
        # the pairs an angle offset's grid search runs on (set per design)
        self.anchor: tuple[int, ...] | None = None
        self._combo: dict[tuple[frozenset[str], tuple[int, ...]], np.ndarray] = {}
        self._last_key: tuple[frozenset[str], bytes] | None = None
        self._last: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._static: dict[tuple[int, ...], tuple[np.ndarray, ...]] = {}

    def _observe(self, p: Pair) -> _Obs:
        keys = [
            k
            for k in self.ctx.load_keys
            if k in p.measured.load
            and k in p.simulated.load
            and math.isfinite(p.measured.load[k][1] + p.simulated.load[k][1])
        ]
        ld = [p.measured.load[k][0] - p.simulated.load[k][0] for k in keys]
        lv = [p.measured.load[k][1] + p.simulated.load[k][1] for k in keys]
        n = p.difference.size
        return _Obs(
            d=np.concatenate([p.difference.ravel(), np.array(ld, complex)]),
            var=np.concatenate([p.difference_var.ravel(), np.array(lv, float)]),
            s2=np.concatenate([np.abs(p.simulated.phasor.ravel()) ** 2, np.zeros(len(keys))]),
            orbit=np.concatenate([np.ones(n, bool), np.zeros(len(keys), bool)]),
            keys=keys,
        )

    # -- columns -----------------------------------------------------------
    def _vector(self, col: Column, i: int) -> np.ndarray:
        o = self.obs[i]
        return np.concatenate([col.orbit.ravel(), [col.load.get(k, 0.0) for k in o.keys]])

    def _block(self, cause: Cause, i: int, u: np.ndarray) -> np.ndarray:
        cols = cause.build(self.pairs[i], u, self.ctx)
        if not cols:
            return np.zeros((self.obs[i].d.size, 0), complex)
        return np.stack([self._vector(c, i) for c in cols], axis=1)

    def system(self, model: Model, i: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(target, columns) of pair ``i``, unweighted, for nonlinear parameters ``x``.

        The last model's systems are kept: scoring one model fits it on every fold,
        which asks for each pair's system once per fold it is in.
        """
        key = (model_key(model), x.tobytes())
        if key != self._last_key:
            self._last_key, self._last = key, {}
        got = self._last.get(i)
        if got is None:
            got = self._last[i] = self._build_system(model, i, x)
        return got

    def _build_system(self, model: Model, i: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p, o = self.pairs[i], self.obs[i]
        s = p.simulated.phasor
        nl = next((c for c in model if c.nonlinear), None)
        u = s if nl is None or nl.transform is None else nl.transform(p, x)
        const = np.zeros(o.d.size, complex)
        const[: s.size] = (u - s).ravel()
        blocks = []
        for c in model:
            if c is nl and c.gain_column:
                # the gain multiplies the turned model: the target is the measurement
                blocks.append(self._vector(Column(u), i)[:, None])
                const[: s.size] = -s.ravel()
            elif c.uses_simulation and nl is not None:
                blocks.append(self._block(c, i, u))
            else:
                key = (c.key, i)
                if key not in self._cols:
                    self._cols[key] = self._block(c, i, s)
                blocks.append(self._cols[key])
        cols = np.concatenate(blocks, axis=1) if blocks else np.zeros((o.d.size, 0), complex)
        return o.d - const, cols

    # -- the model error ---------------------------------------------------
    def _variance(self, i: int, tau2: float, rho2: float, tau2_load: float) -> np.ndarray:
        o = self.obs[i]
        extra = np.where(o.orbit, tau2 + rho2 * o.s2, tau2_load)
        return np.maximum(o.var + extra, VAR_FLOOR)

    def _model_error(
        self, resid: list[np.ndarray], train: tuple[int, ...], n_params: int
    ) -> tuple[float, float, float]:
        """(τ², ρ², τ²_load) that make the fitting pairs' residuals most likely.

        Maximum likelihood of var = SE² + τ² + ρ²|S|² per orbit cell (a moments
        fit is dominated by the largest lines and leaves the small ones no
        allowance), inflated by n/(n − p) for the parameters fitted.
        """
        if train not in self._static:
            obs = [self.obs[i] for i in train]
            self._static[train] = (
                np.concatenate([o.var[o.orbit] for o in obs]),
                np.concatenate([o.s2[o.orbit] for o in obs]),
                np.concatenate([o.var[~o.orbit] for o in obs]),
            )
        vv, ss, lv = self._static[train]
        a2 = [np.abs(r) ** 2 for r in resid]
        rr = np.concatenate([a[self.obs[i].orbit] for a, i in zip(a2, train, strict=True)])
        ll = np.concatenate([a[~self.obs[i].orbit] for a, i in zip(a2, train, strict=True)])
        ll = ll / 2 - lv
        n_real = 2 * (rr.size + ll.size)
        inflate = n_real / max(n_real - n_params, 1)
        scale = max(float(np.mean(rr)) / 2, VAR_FLOOR)
        s_mean = max(float(np.mean(ss)), VAR_FLOOR)

        sn = ss / s_mean
        x = np.stack([np.ones_like(sn), sn], axis=1)
        rs, vs = rr / scale, vv / scale
        # Fisher scoring from the moments estimate, kept non-negative
        theta = np.maximum(optimize.nnls(x, rs / 2 - vs)[0], 1e-3)
        for _ in range(SCORING_STEPS):
            var = np.maximum(vs + theta[0] + theta[1] * sn, 1e-12)
            w1, w2 = 1 / var, 1 / var**2
            e = rs * w2 / 2 - w1
            g0, g1 = float(e.sum()), float(e @ sn)
            i00, i01, i11 = float(w2.sum()), float(w2 @ sn), float(w2 @ sn**2)
            det = i00 * i11 - i01 * i01
            if not det > 1e-300 * max(i00 * i11, 1e-300):
                break
            step = np.array([i11 * g0 - i01 * g1, i00 * g1 - i01 * g0]) / det
            theta = np.maximum(theta + step, 0.0)
            if np.all(np.abs(step) <= 1e-4 * (np.abs(theta) + 1e-6)):
                break
        tau2 = scale * float(theta[0]) * inflate
        rho2 = (scale / s_mean) * float(theta[1]) * inflate
        tl = max(float(np.mean(ll)) * inflate, 0.0) if ll.size else 0.0
        return tau2, rho2, tl

    # -- one fit -----------------------------------------------------------
    def _solve(
        self,
        model: Model,
        train: tuple[int, ...],
        x: np.ndarray,
        err: tuple[float, float, float],
        systems: list[tuple[np.ndarray, np.ndarray]] | None = None,
    ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray], float]:
        """(theta, weighted real design, residuals per pair, weighted RSS)."""
        if systems is None:
            systems = [self.system(model, i, x) for i in train]
        ws = [1.0 / np.sqrt(self._variance(i, *err)) for i in train]
        bb = np.concatenate([b * w for (b, _), w in zip(systems, ws, strict=True)])
        aa = np.concatenate([a * w[:, None] for (_, a), w in zip(systems, ws, strict=True)])
        br = np.concatenate([bb.real, bb.imag])
        ar = np.concatenate([aa.real, aa.imag])
        if ar.shape[1]:
            scale = np.linalg.norm(ar, axis=0)
            scale[scale == 0] = 1.0
            theta, *_ = np.linalg.lstsq(ar / scale, br, rcond=None)
            theta = theta / scale
            r = br - ar @ theta
        else:
            theta, r = np.zeros(0), br
        resid = [b - a @ theta if a.shape[1] else b for b, a in systems]
        return theta, ar, resid, float(r @ r)

    def _angle(self, model: Model, nl: Cause, train: tuple[int, ...], err) -> np.ndarray:
        """The angle offset's parameters (variable projection).

        The landscape ripples with the mesh order, so a grid of the variant alone
        on the ``anchor`` pairs (the selection's points) gives the start, refined
        there for each combination. The offset is then held across the folds (one
        to three parameters, fitted on the points of the selection; the linear
        parameters and the model error are fitted per fold).
        """
        anchor = self.anchor or train
        key = (nl.key, anchor)
        hi = self._bounds(nl)
        if key not in self._angles:
            alone = (nl,)
            start = self.start_error(anchor)
            grids = []
            for name, edge in zip(nl.nonlinear, hi, strict=True):
                span = 0.999 * (edge / 2 if name in ("start_time_s", "shaft_angle_rad") else edge)
                grids.append(np.linspace(-span, span, 61 if len(nl.nonlinear) == 1 else 15))
            points = np.array(np.meshgrid(*grids)).reshape(len(grids), -1).T
            wider = [
                v for (k, a), v in self._angles.items() if k == nl.key and set(anchor) < set(a)
            ]
            if wider:
                # a nested selection starts from its parent's optimum (a start, not a fit)
                points = np.array(wider[:1])
            costs = [self._solve(alone, anchor, pt, start)[3] for pt in points]
            best, best_cost = points[int(np.argmin(costs))], math.inf
            for j in np.argsort(costs)[:2]:
                out = optimize.least_squares(
                    lambda v: self._residual(alone, anchor, v, start),
                    points[j],
                    bounds=(-hi, hi),
                    max_nfev=30,
                )
                if out.cost < best_cost:
                    best, best_cost = out.x, out.cost
            self._angles[key] = np.asarray(best, float)
        x0 = self._angles[key]
        if len(model) == 1:
            return x0
        combo = (model_key(model), anchor)
        if combo not in self._combo:
            start = self.start_error(anchor)
            out = optimize.least_squares(
                lambda v: self._residual(model, anchor, v, start), x0, bounds=(-hi, hi), max_nfev=6
            )
            self._combo[combo] = np.asarray(out.x, float)
        return self._combo[combo]

    def _residual(self, model: Model, train, x: np.ndarray, err) -> np.ndarray:
        _, _, resid, _ = self._solve(model, train, x, err)
        out = []
        for i, r in zip(train, resid, strict=True):
            rw = r / np.sqrt(self._variance(i, *err))
            out += [rw.real, rw.imag]
        return np.concatenate(out)

    def _bounds(self, nl: Cause) -> np.ndarray:
        """A signal phase beyond ±π/2 is a sign of the gain: keep the gain positive."""
        fc = min(abs(p.frequency_hz[0] / p.terms[0].order) for p in self.pairs)
        span = {
            "start_time_s": 1.0 / fc,
            "signal_phase_rad": math.pi / 2,
            "probe_angle_rad": math.pi / 2,
        }
        return np.array([span.get(n, 2 * math.pi) for n in nl.nonlinear])

    def start_error(self, train: tuple[int, ...]) -> tuple[float, float, float]:
        """The empty model's error on ``train``: where every fit starts."""
        if train not in self._start:
            resid = [self.obs[i].d for i in train]
            self._start[train] = self._model_error(resid, train, 0)
        return self._start[train]

    def fit(self, model: Model, train: tuple[int, ...]) -> Fit:
        """``model`` fitted on the pairs ``train``, its model error with it."""
        nl = next((c for c in model if c.nonlinear), None)
        # an angle offset is fitted on the anchor (the selection's points): a fit
        # made for another selection holds that selection's angle, and reusing it
        # here would carry a point this selection left out
        key = (model_key(model), train, self.anchor if nl is not None else None)
        if key in self._fits:
            return self._fits[key]
        err = self.start_error(train)
        x = np.zeros(len(nl.nonlinear) if nl else 0)
        k = sum(c.n_params for c in model)
        systems = None
        for step in range(PASSES + 1):
            if nl is not None and step == 0:
                x = self._angle(model, nl, train, err)
            if systems is None:
                systems = [self.system(model, i, x) for i in train]
            theta, ar, resid, _ = self._solve(model, train, x, err, systems)
            if step < PASSES:
                err = self._model_error(resid, train, k)
        se, deficient = self._se(ar)
        fit = Fit(model, train, theta, se, x, *err, rank_deficient=deficient, n_params=k)
        self._fits[key] = fit
        return fit

    @staticmethod
    def _se(ar: np.ndarray) -> tuple[np.ndarray, bool]:
        if not ar.shape[1]:
            return np.zeros(0), False
        scale = np.linalg.norm(ar, axis=0)
        scale[scale == 0] = 1.0
        sv = np.linalg.svd(ar / scale, compute_uv=False)
        if sv[-1] <= RANK_RCOND * sv[0]:
            return np.full(ar.shape[1], np.nan), True
        a_s = ar / scale
        try:
            cov = np.linalg.inv(a_s.T @ a_s)
        except np.linalg.LinAlgError:
            return np.full(ar.shape[1], np.nan), True
        return np.sqrt(np.maximum(np.diag(cov), 0.0)) / scale, False

    # -- prediction --------------------------------------------------------
    def remaining(self, fit: Fit, i: int) -> np.ndarray:
        """Measured − corrected simulation in pair ``i`` (orbit cells then loads)."""
        b, a = self.system(fit.model, i, fit.x)
        return b - a @ fit.theta if a.shape[1] else b

    def contribution(self, fit: Fit, cause: Cause, i: int, with_load: bool = False) -> Any:
        """The orbit correction (K, 2) one additive cause makes in pair ``i``, m.

        ``with_load``: (correction, the model's own value) over every observation,
        orbit cells then load quantities (a load share's own value is its
        deviation from an even share: Kγ − 1, row ratio − 1).
        """
        p = self.pairs[i]
        block = self._cols.get((cause.key, i))
        if block is None:
            block = self._block(cause, i, p.simulated.phasor)
        theta = fit.theta[fit.linear(cause)]
        add = block @ theta if block.shape[1] else np.zeros(block.shape[0], complex)
        if with_load:
            o = self.obs[i]
            own = [
                p.simulated.load[k][0]
                - (1.0 if k.startswith("kgamma") or k == "row_ratio" else 0.0)
                for k in o.keys
            ]
            return add, np.concatenate([p.simulated.phasor.ravel(), np.array(own, complex)])
        return add[: p.difference.size].reshape(p.difference.shape)

    def loglik(self, fit: Fit, i: int) -> float:
        """Gaussian log-likelihood of pair ``i`` under ``fit`` and its model error."""
        return self.judge(fit, i)[0]

    def judge(self, fit: Fit, i: int) -> tuple[float, float]:
        """(log-likelihood, Σ |orbit residual|² in m²) of pair ``i`` under ``fit``."""
        r2 = np.abs(self.remaining(fit, i)) ** 2
        var = self._variance(i, fit.tau2, fit.rho2, fit.tau2_load)
        ll = float(-np.sum(r2 / (2 * var) + np.log(2 * math.pi * var)))
        return ll, float(np.sum(r2[self.obs[i].orbit]))

    def corrected(self, fit: Fit, i: int) -> np.ndarray:
        """The corrected simulated orbit phasors of pair ``i`` (K, 2)."""
        p = self.pairs[i]
        r = self.remaining(fit, i)[: p.difference.size].reshape(p.difference.shape)
        return p.measured.phasor - r

    def n_obs(self, points: tuple[int, ...]) -> int:
        """Real observations in ``points``: what a parameter's penalty counts."""
        return sum(2 * self.obs[i].d.size for i in points)
