"""How far the gap shrinks, measured where nothing was chosen: the test figure and its budget.

*Test figure* (nested cross-validation): for every operating point in turn,
the whole selection (model space, weights, recommendation) runs on the other
points alone, the recommended model is fitted on them, and the point left out
is predicted. The point neither fitted nor selected the model, so its gap is
a test figure. The *validation* figure (the recommended model of the full
selection, each point predicted from the others) is named so where shown.

*Budget*: the test gap of every line and in total (µm, RMS over the test
points), split in sequence: explained by the nuisance causes (the
recommended model without its missing effects, fitted alone), explained by
the recommended missing effects on top, the model-form residual left above
the noise floor, and the noise floor (the phasors' own estimation error).
The parts add up to the gap before.

*Naive baseline*: every line's mean measured − simulated difference over the
fitting points added to the simulation of the point predicted: it copies any
constant difference across points, whatever its cause.
"""

from __future__ import annotations

import math
import multiprocessing
import warnings
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from orbitsr.diagnose.cv import Evaluator
from orbitsr.diagnose.posterior import Design, Selection

__all__ = ["Outcome", "Prediction", "averaged", "baseline_remaining", "budget", "predict_points"]

MIN_WEIGHT = 1e-3  # hypotheses lighter than this are left out of the average


@dataclass
class Prediction:
    """One judged point: its orbit gap per line before, after the nuisances, after all,
    after the baseline, and its noise floor (K,) in m, and the model that predicted it."""

    pair: int
    before: np.ndarray
    nuisance: np.ndarray
    after: np.ndarray
    averaged: np.ndarray
    baseline: np.ndarray
    floor: np.ndarray
    recommended: list[str]
    # the orbit gap's standard error from the point's own phasor noise (delta
    # method), m: before, after, after the baseline
    noise_se: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass
class Outcome:
    """Test (or validation) predictions of every judged point."""

    kind: str  # "test" or "validation"
    predictions: list[Prediction]


def _lines(r: np.ndarray) -> np.ndarray:
    """Per line √(|F|² + |B|²) of a (K, 2) array."""
    return np.sqrt(np.sum(np.abs(r) ** 2, axis=1))


def _noise_se(diff: np.ndarray, var: np.ndarray) -> float:
    """SE of √Σ|d|² from each cell's noise variance ``var`` (per real part), m."""
    g2 = float(np.sum(np.abs(diff) ** 2))
    return math.sqrt(float(np.sum(np.abs(diff) ** 2 * var)) / g2) if g2 > 0 else 0.0


def baseline_remaining(ev: Evaluator, train: tuple[int, ...], i: int) -> np.ndarray:
    """Pair ``i``'s orbit difference after adding the mean difference of ``train`` (K, 2)."""
    diff = np.mean([ev.pairs[j].difference * np.conj(ev.pairs[j].rotation) for j in train], axis=0)
    p = ev.pairs[i]
    return p.difference - diff * p.rotation


def averaged(ev: Evaluator, sel: Selection, train: tuple[int, ...], i: int) -> np.ndarray:
    """Pair ``i``'s corrected simulation averaged over the hypotheses by their weights."""
    total = np.zeros_like(ev.pairs[i].simulated.phasor)
    mass = 0.0
    for h, w in sel.posterior.items():
        if w < MIN_WEIGHT:
            continue
        total += w * ev.corrected(ev.fit(sel.hypotheses[h].model, train), i)
        mass += w
    return total / mass


def _predict(ev: Evaluator, sel: Selection, train: tuple[int, ...], i: int) -> Prediction:
    rec = sel.recommended.model
    nuis = tuple(c for c in rec if c.kind != "missing_effect")
    p = ev.pairs[i]
    full, part = ev.fit(rec, train), ev.fit(nuis, train)
    after = p.measured.phasor - ev.corrected(full, i)
    base = baseline_remaining(ev, train, i)
    return Prediction(
        pair=i,
        before=_lines(p.difference),
        nuisance=_lines(p.measured.phasor - ev.corrected(part, i)),
        after=_lines(after),
        averaged=_lines(p.measured.phasor - averaged(ev, sel, train, i)),
        baseline=_lines(base),
        floor=np.sqrt(np.sum(2.0 * p.difference_var, axis=1)),
        recommended=sorted(sel.recommended.hypothesis),
        noise_se=(
            _noise_se(p.difference, p.difference_var),
            _noise_se(after, p.difference_var),
            _noise_se(base, p.difference_var),
        ),
    )


# What the nested selections share (the evaluator and its caches): set before the
# pool forks, so that its workers inherit it instead of receiving it pickled.
_Task = tuple[Evaluator, list[Design], list[tuple[int, ...]], Callable[[Design], Selection]]
_TASK: _Task | None = None


def _nested(k: int) -> list[Prediction]:
    """The predictions of the ``k``-th group, by the selection made without it."""
    assert _TASK is not None, "set by predict_points before any call"
    ev, subs, groups, run_select = _TASK
    sel = run_select(subs[k])
    return [_predict(ev, sel, subs[k].fit_points, i) for i in groups[k]]


def predict_points(
    ev: Evaluator,
    selection: Selection,
    groups: list[tuple[int, ...]],
    inner: Callable[[tuple[int, ...]], Design | None],
    run_select: Callable[[Design], Selection],
    n_jobs: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Outcome:
    """Nested predictions of every judged group; validation ones where none can be nested.

    ``inner(group)``: the design without ``group`` (None when too few points
    remain to select on). The nested selections are independent: with
    ``n_jobs`` > 1 they run in that many forked processes (the results are the
    same as in one). ``progress(done, total)`` is called as each one finishes.
    """
    global _TASK
    subs = [inner(g) for g in groups]
    if any(sub is None for sub in subs):
        folds = selection.design.folds
        val = [_predict(ev, selection, train, i) for train, held in folds for i in held]
        return Outcome("validation", val)
    tell = progress or (lambda done, total: None)
    _TASK = (ev, [s for s in subs if s is not None], groups, run_select)
    out: list[Prediction] = []
    try:
        jobs = min(n_jobs or 1, len(groups))
        if jobs > 1 and "fork" in multiprocessing.get_all_start_methods():
            ctx = multiprocessing.get_context("fork")
            with warnings.catch_warnings():
                # Python ≥ 3.12 warns on a fork beside other threads (the CLI's spinner):
                # the workers only compute, never print, and logging re-creates its locks
                # after a fork, so no lock a thread held can stop them
                warnings.filterwarnings("ignore", ".*fork.*", DeprecationWarning)
                with ProcessPoolExecutor(jobs, mp_context=ctx) as pool:
                    for k, preds in enumerate(pool.map(_nested, range(len(groups)))):
                        out += preds
                        tell(k + 1, len(groups))
        else:
            for k in range(len(groups)):
                out += _nested(k)
                tell(k + 1, len(groups))
    finally:
        _TASK = None
    return Outcome("test", out)


def _rms(x: np.ndarray) -> float:
    return float(math.sqrt(np.mean(x**2))) if x.size else 0.0


def _rms_se(x: np.ndarray, noise: np.ndarray | None = None) -> float | None:
    """Standard error of an RMS over points (delta method on the mean square).

    One point has no scatter to judge by: its SE is then its phasors' noise
    (``noise``, the point's own SE), or None without it.
    """
    n = x.size
    if n < 2:
        return float(noise[0]) if noise is not None and noise.size else None
    r = _rms(x)
    if r == 0:
        return 0.0
    return float(np.std(x**2, ddof=1) / math.sqrt(n) / (2 * r))


def _split(before, nuis, after, avg, floor) -> dict[str, Any]:
    """Sequential parts (m) that add up to ``before``: nuisances, recommended causes,
    causes below the threshold (the weighted average's further gain), model-form
    residual, noise floor (each step clipped so that no part is negative)."""
    b, n, a, v, f = (_rms(x) for x in (before, nuis, after, avg, floor))
    f = min(f, b)
    v_c = min(max(v, f), b)
    a_c = min(max(a, v_c), b)
    n_c = min(max(n, a_c), b)
    return {
        "before_m": b,
        "explained_by_nuisances_m": b - n_c,
        "explained_by_causes_m": n_c - a_c,
        "explained_below_threshold_m": a_c - v_c,
        "model_form_residual_m": v_c - f,
        "noise_floor_m": f,
        "after_nuisances_m": n,
        "after_m": a,
        "after_averaged_m": v,
    }


def budget(outcome: Outcome, keys: list[str]) -> dict[str, Any]:
    """The gap budget per line and in total, with the baseline beside it."""
    pr = outcome.predictions
    stack = {
        name: np.array([getattr(p, name) for p in pr])  # (points, K)
        for name in ("before", "nuisance", "after", "averaged", "baseline", "floor")
    }
    lines: list[dict[str, Any]] = []
    for k, key in enumerate(keys):
        cols = {n: v[:, k] for n, v in stack.items()}
        row: dict[str, Any] = {
            "line": key,
            **_split(
                cols["before"], cols["nuisance"], cols["after"], cols["averaged"], cols["floor"]
            ),
        }
        row["baseline_after_m"] = _rms(cols["baseline"])
        if row["before_m"] > 0:
            lines.append(row)
    tot = {n: np.sqrt(np.sum(v**2, axis=1)) for n, v in stack.items()}  # per point
    total = _split(tot["before"], tot["nuisance"], tot["after"], tot["averaged"], tot["floor"])
    noise = np.array([p.noise_se for p in pr]).reshape(-1, 3)
    total |= {
        "before_se_m": _rms_se(tot["before"], noise[:, 0]),
        "after_se_m": _rms_se(tot["after"], noise[:, 1]),
        "after_averaged_se_m": _rms_se(tot["averaged"]),
        "baseline_after_m": _rms(tot["baseline"]),
        "baseline_after_se_m": _rms_se(tot["baseline"], noise[:, 2]),
        # "points": the scatter over the judged points; "noise": one point, its phasors'
        # noise alone (what another record of the same point would move it by)
        "se_from": "points" if len(pr) > 1 else "noise",
        "per_point": [
            {
                "pair": p.pair,
                "before_m": float(tb),
                "after_m": float(ta),
                "after_averaged_m": float(tv),
                "baseline_after_m": float(tl),
                "noise_floor_m": float(tf),
                "recommended": p.recommended,
            }
            for p, tb, ta, tv, tl, tf in zip(
                pr,
                tot["before"],
                tot["after"],
                tot["averaged"],
                tot["baseline"],
                tot["floor"],
                strict=True,
            )
        ],
    }
    lines.sort(key=lambda r: -float(r["before_m"]))
    return {"figure": outcome.kind, "total": total, "lines": lines}
