"""The embedded engine: stepwise selection of whirl terms, exact and fast.

It decides which terms are present rather than fitting all of them:

1. Greedy forward selection over the candidate library, one term (both whirl
   directions) at a time, each step the term that lowers the residual most;
   fits come from one Gram matrix, so a step costs no pass over the data.
   The path of nested models, 1 term up to ``max_terms``, is the raw material
   of the Pareto front.
2. The selected model is the longest prefix of that path whose every step is
   significant (an F-type test: the drop in residual against the noise
   variance, χ² with 4 degrees of freedom at ``significance``) and large
   (``min_amplitude_m``), followed by backward elimination of any term that is
   no longer significant beside the others.
3. Lines no kinematic source explains: the whirl periodogram of the residual
   gives a peak; its frequency (or, when the speed varies, its order) is
   refined by nonlinear least squares (variable projection: amplitudes linear,
   frequencies nonlinear) and it is kept, labelled ``unexplained``, if it
   passes the same test. Up to ``max_unexplained`` such lines.

Everything is deterministic: no random draws, ties broken by library order.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy import optimize, stats

from orbitsr.library.base import Term
from orbitsr.library.custom import fixed_frequency_term
from orbitsr.search.base import Candidate, SearchBackend, SearchOutcome, SearchProblem
from orbitsr.search.linear import Augmented, Data, Fit, Gram, fit, residual

__all__ = ["EmbeddedSearch"]

logger = logging.getLogger(__name__)


def _order_term(order: float) -> Term:
    return Term(name=f"{order:.6g}*theta_C", component="unexplained", parts=(), order=order)


class EmbeddedSearch(SearchBackend):
    """Stepwise whirl-term selection with an open search for unexplained lines.

    Parameters
    ----------
    significance : float
        False-alarm probability of the per-step test.
    min_amplitude_m : float
        A term smaller than this in both whirl directions is not reported as
        present, however significant (proximity probes resolve about 0.1 µm).
    max_unexplained : int
        Most lines outside the library to look for.
    """

    name = "embedded"
    description = "stepwise least squares on the kinematic library (exact, deterministic)"

    def __init__(
        self,
        significance: float = 1e-6,
        min_amplitude_m: float = 5e-8,
        max_unexplained: int = 4,
    ) -> None:
        self.significance = significance
        self.min_amplitude_m = min_amplitude_m
        self.max_unexplained = max_unexplained

    # -- the test ----------------------------------------------------------
    def _threshold(self, noise_var: float) -> float:
        # ΔRSS of a null term: (E|n|²/2) χ²(4), 4 = two complex coefficients
        return 0.5 * noise_var * float(stats.chi2.isf(self.significance, 4))

    def _large(self, coef: np.ndarray, slot: int) -> bool:
        fwd, bwd = coef[1 + 2 * slot], coef[2 + 2 * slot]
        return max(abs(fwd), abs(bwd)) >= self.min_amplitude_m

    # -- step 1 and 2 ------------------------------------------------------
    def _greedy(self, gram: Gram, max_terms: int) -> tuple[list[list[int]], list[float]]:
        chosen: list[int] = []
        path: list[list[int]] = [[]]
        rss = [gram.rss([])]
        remaining = list(range(len(gram.terms)))
        for _ in range(min(max_terms, len(remaining))):
            scores = [gram.rss([*chosen, j]) for j in remaining]
            best = int(np.argmin(scores))
            chosen = [*chosen, remaining.pop(best)]
            path.append(chosen)
            rss.append(scores[best])
        return path, rss

    def _select(
        self, gram: Gram, path: list[list[int]], rss: list[float], thr: float
    ) -> list[int]:
        selected: list[int] = []
        for step in range(1, len(path)):
            coef = np.linalg.solve(*_sub(gram, path[step]))
            if rss[step - 1] - rss[step] <= thr or not self._large(coef, step - 1):
                break
            selected = path[step]
        while selected:
            base = gram.rss(selected)
            drops = [gram.rss([j for j in selected if j != k]) - base for k in selected]
            worst = int(np.argmin(drops))
            if drops[worst] > thr:
                break
            selected = [j for k, j in enumerate(selected) if k != worst]
        return selected

    # -- step 3 ------------------------------------------------------------
    def _peak(self, data: Data, res: np.ndarray, fs: float, exclude: Sequence[float]) -> float:
        """Frequency (Hz, > 0) of the strongest residual line away from ``exclude``."""
        idx = np.round(data.t * fs).astype(np.int64)
        length = int(idx[-1]) + 1
        full = np.zeros(length, complex)
        full[idx] = res
        window = np.hanning(length)
        nfft = 1 << math.ceil(math.log2(4 * length))
        spec = np.abs(np.fft.fft(full * window, nfft))
        freqs = np.abs(np.fft.fftfreq(nfft, 1.0 / fs))
        duration = length / fs
        mask = freqs > 1.5 / duration
        for f in exclude:
            mask &= np.abs(freqs - f) > 1.0 / duration
        if not mask.any():
            return float("nan")
        return float(freqs[np.argmax(np.where(mask, spec, -1.0))])

    def _refine(
        self,
        data: Data,
        terms: list[Term],
        make: Callable[[float], Term],
        x0: float,
        halfwidth: float,
    ) -> tuple[float, float]:
        """Bounded least-squares refinement of one nonlinear constant."""

        aug = Augmented(data, terms)

        def rss(x: float) -> float:
            return aug.rss(make(x))

        res = optimize.minimize_scalar(
            rss,
            bounds=(x0 - halfwidth, x0 + halfwidth),
            method="bounded",
            options={"xatol": halfwidth * 1e-3},
        )
        return float(res.x), float(res.fun)

    def _joint_refine(self, data: Data, kinematic: list[Term], extra: list[Term]) -> list[Term]:
        """Refine every unexplained frequency together (variable projection)."""
        if len(extra) < 2:
            return extra

        def rebuild(x: np.ndarray) -> list[Term]:
            return [
                fixed_frequency_term(v) if t.fixed_hz is not None else _order_term(v)
                for t, v in zip(extra, x, strict=True)
            ]

        def resid(x: np.ndarray) -> np.ndarray:
            model = fit(data, [*kinematic, *rebuild(x)])
            r = residual(data, model)
            return np.concatenate([r.real, r.imag])

        x0 = np.array([t.fixed_hz if t.fixed_hz is not None else t.order for t in extra])
        out = optimize.least_squares(resid, x0, x_scale=np.maximum(np.abs(x0), 1e-3) * 1e-3)
        return rebuild(out.x)

    def _unexplained(
        self, data: Data, problem: SearchProblem, terms: list[Term], thr: float, notes: list[str]
    ) -> list[Term]:
        kin = problem.kin
        fs = kin.sample_rate_hz
        duration = (data.t[-1] - data.t[0]) + 1.0 / fs
        varying = _speed_varies(data)
        fc = abs(kin.carrier_hz)
        extra: list[Term] = []
        library = {round(t.frequency_hz(kin), 9): t for t in problem.terms}
        for _ in range(self.max_unexplained):
            base = fit(data, [*terms, *extra])
            res = residual(data, base)
            exclude = [t.frequency_hz(kin) for t in (*terms, *extra)]
            f0 = self._peak(data, res, fs, exclude)
            if not math.isfinite(f0):
                break
            near = [t for f, t in library.items() if abs(f - f0) < 0.5 / duration]
            if near and near[0] not in terms:
                # a library line the stepwise pass left out: take it as itself
                cand, cand_rss = near[0], fit(data, [*terms, *extra, near[0]]).rss
            else:
                width = 1.0 / duration
                f_hz, rss_hz = self._refine(
                    data, [*terms, *extra], fixed_frequency_term, f0, width
                )
                cand, cand_rss = fixed_frequency_term(f_hz), rss_hz
                if varying:
                    q, rss_q = self._refine(
                        data, [*terms, *extra], _order_term, f0 / fc, width / fc
                    )
                    if rss_q < rss_hz:
                        cand, cand_rss = _order_term(q), rss_q
            model = fit(data, [*terms, *extra, cand])
            if base.rss - cand_rss <= thr or not self._large(model.coef, len(model.terms) - 1):
                break
            if cand.component == "unexplained":
                extra.append(cand)
            else:
                notes.append(f"{cand.component} added from the residual spectrum")
                terms = [*terms, cand]
        return [*terms, *self._joint_refine(data, terms, extra)]

    def search(self, problem: SearchProblem) -> SearchOutcome:
        data, terms = problem.data, list(problem.terms)
        gram = Gram(data, terms)
        path, rss = self._greedy(gram, problem.max_terms)
        dof = data.n - (1 + 2 * len(path[-1]))
        noise_var = rss[-1] / max(dof, 1)
        thr = self._threshold(noise_var)
        chosen = self._select(gram, path, rss, thr)
        notes: list[str] = []
        selected_terms = self._unexplained(data, problem, [terms[j] for j in chosen], thr, notes)
        models: list[Fit] = [gram.fit(p) for p in path]
        kinematic = [t for t in selected_terms if t.component != "unexplained"]
        for k in range(len(kinematic), len(selected_terms) + 1):
            models.append(fit(data, selected_terms[:k]))
        selected = models[-1]
        candidates: list[Fit | Candidate] = list(models)
        logger.info(
            "embedded search: %d candidates, %d selected (%d unexplained)",
            len(terms),
            len(selected.terms),
            len(selected_terms) - len(kinematic),
        )
        return SearchOutcome(
            models=candidates, selected=selected, noise_var=noise_var, notes=notes
        )


def _sub(gram: Gram, indices: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    cols = gram.columns(indices)
    return gram.g[np.ix_(cols, cols)], gram.b[cols]


def _speed_varies(data: Data) -> bool:
    """True if the carrier angle departs from a constant-speed line by > 1/8 turn."""
    t, theta = data.t, data.theta_c
    slope = (theta[-1] - theta[0]) / max(t[-1] - t[0], 1e-12)
    dev = theta - (theta[0] + slope * (t - t[0]))
    return bool(np.abs(dev).max() > math.pi / 4)
