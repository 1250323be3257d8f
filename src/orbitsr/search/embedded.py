"""The embedded engine: stepwise selection of whirl terms, exact and fast.

It decides which terms are present rather than fitting all of them:

0. Every model has the constant offset and a slow-drift baseline, Legendre
   polynomials P₁…P_L of time over the run; L is chosen by BIC, at most
   ``max_drift_order`` and never so high that the basis reaches the lowest
   library line. Nothing below ``DRIFT_CYCLES``/T (T the run's length) is
   ever a line: it is drift.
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
3. Lines no kinematic source explains: the whirl periodogram of the residual,
   in time (Hz) and, when the speed varies, in carrier angle (orders), gives a
   peak in each; each is refined by least squares over half a resolution
   cell and the one that explains more is the candidate. It is kept, labelled
   ``unexplained``, if it passes the same test at the false-alarm level over
   every cell searched (Bonferroni: it is the largest of them), lies at least
   ``MIN_SEP_CYCLES``/T from every library line and every other such line,
   leaves the Gram matrix well conditioned and is no larger than the orbit.
4. σ is estimated again from the final model (with the unexplained lines),
   the selection is redone at that noise, and backward elimination runs over
   every term. A term larger than the orbit's RMS is a defect, never output.

Everything is deterministic: no random draws, ties broken by library order.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy import fft as sfft
from scipy import optimize, stats

from orbitsr.engines import BUILTIN
from orbitsr.library.base import Term
from orbitsr.library.custom import fixed_frequency_term
from orbitsr.search.augmented import Augmented
from orbitsr.search.base import Candidate, SearchBackend, SearchOutcome, SearchProblem
from orbitsr.search.linear import Data, Fit, Gram, residual
from orbitsr.search.noise import NoiseSpectrum

Threshold = Callable[[Term], float]  # a term's ΔRSS test

__all__ = ["COND_MAX", "DRIFT_CYCLES", "MIN_SEP_CYCLES", "EmbeddedSearch", "drift_floor_hz"]

logger = logging.getLogger(__name__)

# Below this many cycles over the run a line is drift (the Legendre basis's job).
DRIFT_CYCLES = 2.0
# Unexplained lines keep this many beats over the run from each other and from
# every library line: closer, the pair is not resolved and its fit cancels.
MIN_SEP_CYCLES = 1.5
# A model whose unit-diagonal Gram matrix has a larger condition number is
# refused: well-separated lines give < 10, cancelling near-duplicates 10⁶ and up.
COND_MAX = 1e3


def drift_floor_hz(data: Data, sample_rate_hz: float) -> float:
    """DRIFT_CYCLES/T: the frequency at and below which everything is drift, Hz."""
    return DRIFT_CYCLES / (data.span[1] - data.span[0] + 1.0 / sample_rate_hz)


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
    max_drift_order : int
        Highest Legendre order of the drift baseline (0: constant offset only).
    """

    name = "embedded"
    description = BUILTIN["embedded"].description

    def __init__(
        self,
        significance: float = 1e-6,
        min_amplitude_m: float = 5e-8,
        max_unexplained: int = 4,
        max_drift_order: int = 6,
    ) -> None:
        self.significance = significance
        self.min_amplitude_m = min_amplitude_m
        self.max_unexplained = max_unexplained
        self.max_drift_order = max_drift_order

    # -- the test ----------------------------------------------------------
    def _threshold(self, noise_var: float) -> float:
        # ΔRSS of a null term: (E|n|²/2) χ²(4), 4 = two complex coefficients
        return 0.5 * noise_var * float(stats.chi2.isf(self.significance, 4))

    def _tester(self, spec: NoiseSpectrum, problem: SearchProblem) -> Threshold:
        """ΔRSS threshold of each term, against the noise at its own frequency."""
        cache: dict[Term, float] = {}

        def thr(term: Term) -> float:
            if term not in cache:
                level = spec.whirl_level(term.frequency_hz(problem.kin))
                cache[term] = self._threshold(level)
            return cache[term]

        return thr

    def _look_elsewhere(self, cells: float) -> float:
        """How much larger the ΔRSS of the largest of ``cells`` null lines must be."""
        one = float(stats.chi2.isf(self.significance, 4))
        return float(stats.chi2.isf(self.significance / max(cells, 1.0), 4)) / one

    def _large(self, coef: np.ndarray, slot: int) -> bool:
        fwd, bwd = coef[1 + 2 * slot], coef[2 + 2 * slot]
        return max(abs(fwd), abs(bwd)) >= self.min_amplitude_m

    # -- step 0: the drift baseline ------------------------------------------
    def _drift_cap(self, data: Data, problem: SearchProblem) -> int:
        # P_L has L zeros, about L/2 cycles: keep it below half the lowest line
        duration = data.span[1] - data.span[0]
        lowest = min((t.frequency_hz(problem.kin) for t in problem.terms), default=math.inf)
        return int(max(0, min(self.max_drift_order, math.floor(lowest * duration))))

    @staticmethod
    def _drift_order(gram: Gram, chosen: Sequence[int]) -> int:
        """BIC over the drift order, for the selected terms (2n real samples)."""
        n2 = 2 * gram.n
        bic = []
        for order in range(gram.drift_order + 1):
            rss = max(gram.with_drift(order).rss(chosen), 1e-300)
            bic.append(n2 * math.log(rss / n2) + 2 * order * math.log(n2))
        return int(np.argmin(bic))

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
        self, gram: Gram, path: list[list[int]], rss: list[float], thr: Threshold
    ) -> list[int]:
        selected: list[int] = []
        for step in range(1, len(path)):
            coef = gram.fit(path[step]).coef
            added = gram.terms[path[step][-1]]
            if rss[step - 1] - rss[step] <= thr(added) or not self._large(coef, step - 1):
                break
            selected = path[step]
        return _backward(gram, selected, thr)

    # -- step 3 ------------------------------------------------------------
    def _refine(
        self, aug: Augmented, make: Callable[[float], Term], x0: float, half: float, floor: float
    ) -> tuple[Term, float]:
        """Bounded least-squares refinement of one nonlinear constant (Hz or order)."""
        lo = max(x0 - half, floor)
        hi = max(x0 + half, lo + 1e-3 * half)
        res = optimize.minimize_scalar(
            lambda x: aug.rss(make(x)),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": half * 2e-3},
        )
        return make(float(res.x)), float(res.fun)

    def _unexplained(
        self,
        gram: Gram,
        problem: SearchProblem,
        terms: list[Term],
        drift: int,
        thr: Threshold,
        spec: NoiseSpectrum,
        notes: list[str],
    ) -> tuple[list[Term], list[Term]]:
        """Kinematic terms (some added from the residual) and unexplained lines."""
        kin = problem.kin
        data = gram.data
        fs = kin.sample_rate_hz
        fc = abs(kin.carrier_hz)
        duration = data.span[1] - data.span[0] + 1.0 / fs
        revs = abs(data.theta_c[-1] - data.theta_c[0]) / (2 * math.pi)
        cell_hz = 1.0 / duration
        sep_hz = MIN_SEP_CYCLES * cell_hz
        library = list(problem.terms)
        # a line no source explains is sought only where its noise is measurable
        line_floor_hz = max(DRIFT_CYCLES * cell_hz, spec.min_line_hz)

        def seen(term: Term) -> float:  # where the samples show it: an alias above Nyquist
            return term.frequency_hz(kin)

        aug = Augmented(gram.restrict(terms, drift))
        base = aug.base_fit()
        orbit = data.w - base.coef[0] - base.drift_at(data.t)
        orbit_rms = math.sqrt(float(np.mean(np.abs(orbit) ** 2)))
        extra: list[Term] = []
        tried: list[float] = []  # Hz: library lines tried, peaks refused
        varying = _speed_varies(data) and revs > 0
        # the candidate is the largest of ~fs·T resolution cells (per domain searched),
        # so its test holds the false-alarm probability over all of them (Bonferroni)
        cells = fs * duration * (2 if varying else 1)
        look_elsewhere = self._look_elsewhere(cells)
        for _ in range(2 * self.max_unexplained + 2):
            if len(extra) >= self.max_unexplained:
                break
            res = aug.residual()
            taken = [seen(t) for t in (*aug.base,)] + tried
            found: list[tuple[Term, float, float]] = []  # (term, rss, peak Hz)
            f0 = _peak_hz(data, res, fs, taken, sep_hz, line_floor_hz, spec.coarse)
            domains: list[tuple[float, Callable[[float], Term], float]] = [
                (f0, fixed_frequency_term, 1.0)
            ]
            if varying:
                q0 = _peak_order(
                    data,
                    res,
                    [f / fc for f in taken],
                    revs,
                    lambda q: spec.coarse(q * fc),
                    line_floor_hz / fc,
                )
                domains.append((q0 * fc, _order_term, fc))
            for peak, make, unit in domains:
                if not math.isfinite(peak):
                    continue
                near = [t for t in library if abs(seen(t) - peak) < sep_hz]
                untried = [t for t in near if t not in aug.base and seen(t) not in tried]
                if untried:  # a library line the stepwise pass left out: take it as itself
                    lib = untried[0]
                    found.append((lib, aug.rss(lib), seen(lib)))
                elif not near:
                    cand, rss = self._refine(
                        aug, make, peak / unit, 0.5 * cell_hz / unit, line_floor_hz / unit
                    )
                    found.append((cand, rss, peak))
            if not found:
                break
            cand, _, peak = min(found, key=lambda c: c[1])
            rss, coef, cond = aug.trial(cand)
            amp = float(np.abs(coef).max())
            base_rss = aug.base_fit().rss
            need = thr(cand)
            if cand.component == "unexplained":  # the largest of every cell searched
                need *= look_elsewhere
            if base_rss - rss <= need or amp < self.min_amplitude_m:
                break  # the largest residual line is noise: nothing more to find
            f = seen(cand)
            is_extra = cand.component == "unexplained"
            spaced = not is_extra or all(abs(f - seen(t)) >= sep_hz for t in (*library, *extra))
            if cond > COND_MAX or not spaced or amp > orbit_rms:
                why = "larger than the orbit" if amp > orbit_rms else "not resolved"
                logger.info("line at %.5g Hz refused: %s", f, why)
                if amp > orbit_rms:
                    notes.append(
                        f"a line at {f:.5g} Hz fitted larger than the orbit itself "
                        f"({amp:.3g} m against an RMS of {orbit_rms:.3g} m): refused as a defect"
                    )
                tried.append(peak if is_extra else f)
                continue
            aug.add(cand)
            if is_extra:
                extra.append(cand)
            else:
                notes.append(f"{cand.component} added from the residual spectrum")
                terms = [*terms, cand]
                tried.append(f)
        return terms, self._polish(gram, terms, extra, drift, cell_hz, fc, line_floor_hz)

    def _polish(
        self,
        gram: Gram,
        terms: list[Term],
        extra: list[Term],
        drift: int,
        cell_hz: float,
        fc: float,
        floor_hz: float,
    ) -> list[Term]:
        """Refine each unexplained line again beside the others (one coordinate pass)."""
        if len(extra) < 2:
            return extra
        out = list(extra)
        for i, term in enumerate(extra):
            aug = Augmented(gram.restrict([*terms, *out[:i], *out[i + 1 :]], drift))
            unit = 1.0 if term.fixed_hz is not None else fc
            make = fixed_frequency_term if term.fixed_hz is not None else _order_term
            x0 = term.fixed_hz if term.fixed_hz is not None else term.order
            out[i], _ = self._refine(aug, make, x0, 0.25 * cell_hz / unit, floor_hz / unit)
        return out

    # -- the whole search ----------------------------------------------------
    def search(self, problem: SearchProblem) -> SearchOutcome:
        data, terms = problem.data, list(problem.terms)
        cap = self._drift_cap(data, problem)
        gram = Gram(data, terms, cap)
        path, rss = self._greedy(gram, problem.max_terms)
        fs = problem.kin.sample_rate_hz
        floor = drift_floor_hz(data, fs)
        spec = NoiseSpectrum(data, residual(data, gram.fit(path[-1])), fs, floor)
        thr = self._tester(spec, problem)
        chosen = self._select(gram, path, rss, thr)
        drift = self._drift_order(gram, chosen)
        notes: list[str] = []
        kin_terms, extra = self._unexplained(
            gram, problem, [terms[j] for j in chosen], drift, thr, spec, notes
        )
        # the noise again, from the model with every line in it: the unexplained
        # lines no longer count as noise, so the tests and the SEs tighten
        final = gram.restrict([*kin_terms, *extra], drift)
        every = list(range(len(final.terms)))
        spec = NoiseSpectrum(data, residual(data, final.fit(every)), fs, floor)
        thr = self._tester(spec, problem)
        more = [terms[j] for j in self._select(gram, path, rss, thr)]
        more = [t for t in more if t not in kin_terms]
        if more:
            final = gram.restrict([*kin_terms, *more, *extra], drift)
            every = list(range(len(final.terms)))
        keep = _backward(final, every, thr)
        keep = self._not_too_large(data, final, keep, notes)
        model = final.fit(keep)
        noise_var = model.rss / _dof(data, len(keep), drift)
        kinematic = [j for j in keep if final.terms[j].component != "unexplained"]
        unexplained = [j for j in keep if final.terms[j].component == "unexplained"]
        g_path = gram.with_drift(drift)
        models: list[Fit | Candidate] = [g_path.fit(p) for p in path]
        models += [final.fit([*kinematic, *unexplained[:k]]) for k in range(len(unexplained))]
        models.append(model)
        if drift:
            d = model.drift_at(data.t)
            notes.append(
                f"a slow drift was fitted beside the lines and left out of them (Legendre "
                f"order {drift}; {np.ptp(d.real) * 1e6:.3g} µm peak to peak in z, "
                f"{np.ptp(d.imag) * 1e6:.3g} µm in y)"
            )
        logger.info(
            "embedded search: %d candidates, %d selected (%d unexplained), drift order %d",
            len(terms),
            len(model.terms),
            len(unexplained),
            drift,
        )
        return SearchOutcome(
            models=models, selected=model, noise_var=noise_var, notes=notes, gram=final
        )

    @staticmethod
    def _not_too_large(data: Data, gram: Gram, keep: list[int], notes: list[str]) -> list[int]:
        """Drop any term larger than the orbit itself (a defect of the fit, never output)."""
        while keep:
            model = gram.fit(keep)
            orbit = data.w - model.coef[0] - model.drift_at(data.t)
            rms = math.sqrt(float(np.mean(np.abs(orbit) ** 2)))
            amps = [max(abs(f), abs(b)) for f, b in map(model.phasor, range(len(keep)))]
            worst = int(np.argmax(amps))
            if amps[worst] <= rms:
                return keep
            notes.append(
                f"{gram.terms[keep[worst]].component} fitted larger than the orbit itself "
                f"({amps[worst]:.3g} m against an RMS of {rms:.3g} m): left out as a defect"
            )
            keep = [j for k, j in enumerate(keep) if k != worst]
        return keep


def _backward(gram: Gram, selected: list[int], thr: Threshold) -> list[int]:
    """Backward elimination: drop the least useful term while its ΔRSS is below its test."""
    while selected:
        base = gram.rss(selected)
        margin = [
            (gram.rss([j for j in selected if j != k]) - base) / thr(gram.terms[k])
            for k in selected
        ]
        worst = int(np.argmin(margin))
        if margin[worst] > 1.0:
            break
        selected = [j for k, j in enumerate(selected) if k != worst]
    return selected


def _dof(data: Data, n_terms: int, drift: int) -> int:
    """Complex residual degrees of freedom: offset, two per term, drift."""
    return max(data.n - (1 + 2 * n_terms + drift), 1)


def _folded_peak(
    series: np.ndarray,
    step: float,
    exclude: Sequence[float],
    half: float,
    floor: float,
    noise: Callable[[np.ndarray], np.ndarray],
) -> float:
    """Location (cycles per unit of ``step``) of the largest whitened periodogram value.

    Each bin is divided by the noise amplitude there (``noise``: level at
    signed locations), so a line in a quiet band beats a bump of coloured
    noise. Forward and backward whirl at the same |f| are one line; bins
    within ``half`` of an ``exclude`` value, and at or below ``floor``, are
    skipped.
    """
    length = series.size
    nfft = sfft.next_fast_len(4 * length)  # 4x zero padding: a peak within 1/8 cell
    spec = np.abs(sfft.fft(series * np.hanning(length), nfft))
    spec /= np.sqrt(np.maximum(noise(np.fft.fftfreq(nfft, step)), 1e-300))
    half_n = nfft // 2
    folded = np.maximum(spec[: half_n + 1], spec[(nfft - np.arange(half_n + 1)) % nfft])
    df = 1.0 / (nfft * step)
    folded[: math.floor(floor / df) + 1] = -1.0
    for f in exclude:
        lo, hi = max(math.ceil((f - half) / df), 0), math.floor((f + half) / df)
        if lo <= half_n:
            folded[lo : min(hi, half_n) + 1] = -1.0
    best = int(np.argmax(folded))
    return float(best * df) if folded[best] >= 0 else float("nan")


def _peak_hz(
    data: Data,
    res: np.ndarray,
    fs: float,
    exclude: Sequence[float],
    half: float,
    floor: float,
    noise: Callable[[np.ndarray], np.ndarray],
) -> float:
    """Frequency (Hz) of the strongest residual line; dropouts are zeros in the series."""
    idx = np.round((data.t - data.t[0]) * fs).astype(np.int64)
    full = np.zeros(int(idx[-1]) + 1, complex)
    full[idx] = res
    return _folded_peak(full, 1.0 / fs, exclude, half, floor, noise)


def _peak_order(
    data: Data,
    res: np.ndarray,
    exclude: Sequence[float],
    revs: float,
    noise: Callable[[np.ndarray], np.ndarray],
    floor: float = 0.0,
) -> float:
    """Order (cycles per carrier turn) of the strongest residual line.

    Computed order tracking: the residual is resampled onto a uniform grid of
    carrier angle, where a shaft-locked line is a sharp peak at any speed.
    """
    u = (data.theta_c - data.theta_c[0]) / (2 * math.pi)
    if u[-1] < 0:
        u = -u
    grid = np.linspace(0.0, float(u[-1]), data.n)
    series = np.interp(grid, u, res.real) + 1j * np.interp(grid, u, res.imag)
    cell = 1.0 / revs
    return _folded_peak(
        series, grid[1] - grid[0], exclude, MIN_SEP_CYCLES * cell, max(2 * cell, floor), noise
    )


def _speed_varies(data: Data) -> bool:
    """True if the carrier angle departs from a constant-speed line by > 1/8 turn."""
    t, theta = data.t, data.theta_c
    slope = (theta[-1] - theta[0]) / max(t[-1] - t[0], 1e-12)
    dev = theta - (theta[0] + slope * (t - t[0]))
    return bool(np.abs(dev).max() > math.pi / 4)
