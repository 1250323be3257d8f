"""Which causes, and how sure: cross-validated scores turned into probabilities.

Every model is scored by its cross-validated predictive log-likelihood
(:mod:`orbitsr.diagnose.cv`: fitted on the points a fold trains on, judged on
the point it leaves out) less ½ ln n per fitted parameter, the penalty of the
BIC the search always had (n real observations of the design's points).

A *hypothesis* is the set of missing effects a model adds (the empty set: the
model lacks nothing, its gap is nuisance and model-form error). Each
hypothesis scores as its best model: the best variant of each effect with the
best nuisance causes (angle offset, gains, spurious lines) beside it, so
nuisances compete in the same weighting and a pure offset never needs a
missing effect. Hypotheses are weighted by pseudo-BMA+ (exp(score) averaged
over a Bayesian bootstrap of the folds; equal prior odds); an effect's
probability is the weight of the hypotheses that hold it.

The model space searched: the nuisance causes grown greedily from nothing;
every missing-effect variant added to that, and alone; the best few of those
with their nuisances regrown; then every second effect beside the best
singles, and more beside the best pair one at a time while the score
improves. Models that the fitting points
cannot determine (a singular normal matrix: ``rank_deficient``) or that are
not physics (gravity pointing up) are scored but never weighted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from orbitsr.diagnose.cause import SMALL_SHARE, Cause
from orbitsr.diagnose.cv import Evaluator, Fit, Model, conflicts, model_key

__all__ = ["THRESHOLD", "Design", "Scored", "Selection", "explicit_design", "lopo", "select"]

THRESHOLD = 0.9  # a missing effect is recommended at this probability or above
RESIZED_R2 = 0.9  # a correction this well explained by resizing the model's lines is one
# a resize leaves the line at most this many times the model's, turned by any angle
# (|1 + g| <= RESIZE_BOUND): beyond it a correction adds more than it resizes
RESIZE_BOUND = 2.0
TOP_SINGLES = 3  # single-effect models whose nuisances are regrown, and that get a second
# Effects whose correction has a direction fixed by physics (the sun's weight points
# down): a constant addition to a constant line is a complex gain on it, so only
# that direction tells the effect from a resize, and the resize test cannot apply.
DIRECTED = frozenset({"gravity"})
MORE_EFFECTS = 4  # effects added one by one beyond the best pair (at most)
BOOTSTRAP = 1000  # Bayesian-bootstrap draws of the fold weights (pseudo-BMA+)


@dataclass(frozen=True)
class Design:
    """Folds of (fitting pair indices, judging pair indices) over ``points``."""

    folds: tuple[tuple[tuple[int, ...], tuple[int, ...]], ...]
    points: tuple[int, ...]
    fit_points: tuple[int, ...]
    name: str


def lopo(groups: list[tuple[int, ...]]) -> Design:
    """Leave one operating point (a group of pairs) out, in turn."""
    points = tuple(sorted(i for g in groups for i in g))
    folds = tuple((tuple(i for i in points if i not in g), tuple(g)) for g in groups)
    return Design(folds, points, points, "leave-one-operating-point-out")


def explicit_design(train: tuple[int, ...], held: tuple[int, ...]) -> Design:
    """The pairs named for training fit, the held-out pairs judge."""
    return Design(((train, held),), tuple(sorted(train + held)), train, "train / held-out")


@dataclass
class Scored:
    """A model's cross-validated score and its fit on the design's fitting points."""

    model: Model
    cvll: float
    penalty: float
    fit: Fit
    flags: list[str]
    folds: tuple[float, ...] = ()  # the predictive log-likelihood of each fold's judged points
    cv_ss: float = 0.0  # Σ |measured − corrected|² of the judged points' orbit cells, m²
    # missing effects whose correction is the model's own lines resized (smaller than
    # them, or following them from point to point): the model has the effect,
    # mis-sized or mis-phased; no missing effect
    mis_sized: frozenset[str] = frozenset()

    @property
    def score(self) -> float:
        return self.cvll - self.penalty

    @property
    def hypothesis(self) -> frozenset[str]:
        return frozenset(
            c.effect
            for c in self.model
            if c.kind == "missing_effect" and c.key not in self.mis_sized
        )

    @property
    def usable(self) -> bool:
        return not self.flags


@dataclass
class Selection:
    """What one design's search found."""

    design: Design
    empty: Scored
    scored: dict[frozenset[str], Scored]
    hypotheses: dict[frozenset[str], Scored]
    posterior: dict[frozenset[str], float]
    effect_probability: dict[str, float]
    recommended: Scored
    nuisance_probability: dict[str, float] = field(default_factory=dict)
    # the best-scored model's correction grew the orbit gap of the points it was
    # judged on (cross-validated, unweighted): the model itself is recommended
    held_back: Scored | None = None

    def best_for(self, cause: Cause) -> Scored:
        """The best scored model that contains ``cause`` (usable ones first)."""
        have = [s for s in self.scored.values() if any(c.key == cause.key for c in s.model)]
        return max(have, key=lambda s: (s.usable, s.score))


class _Search:
    def __init__(self, ev: Evaluator, design: Design) -> None:
        self.ev, self.design = ev, design
        self.scored: dict[frozenset[str], Scored] = {}
        self.log_n = math.log(max(ev.n_obs(design.points), 2))
        ev.anchor = design.points

    def score(self, model: Model) -> Scored:
        key = model_key(model)
        if key in self.scored:
            return self.scored[key]
        ev = self.ev
        folds, deficient, ss = [], False, 0.0
        for train, held in self.design.folds:
            f = ev.fit(model, train)
            deficient |= f.rank_deficient
            judged = [ev.judge(f, i) for i in held]
            folds.append(sum(ll for ll, _ in judged))
            ss += sum(r2 for _, r2 in judged)
        cvll = float(sum(folds))
        full = ev.fit(model, self.design.fit_points)
        flags = []
        if deficient or full.rank_deficient:
            flags.append("rank-deficient: the points cannot determine its parameters")
        for c in model:
            if c.kind == "parameter_error" and abs(1.0 + _gain_change(full, c)) > RESIZE_BOUND:
                # the resize test's bound, for the gains: a line more than twice the
                # model's adds more than it resizes (a missing effect's)
                flags.append("a gain beyond 2 adds more than it resizes")
            up = c.effect == "gravity" and c.kind == "missing_effect"
            if up and full.parameters(c).get("sun_sag_m", (0.0, 0.0))[0] < 0:
                flags.append("gravity would point up")
        k = sum(c.n_params for c in model)
        mis = frozenset(
            c.key
            for c in model
            if c.kind == "missing_effect"
            and c.effect not in DIRECTED
            and self._within_model(full, c)
        )
        s = Scored(model, cvll, 0.5 * k * self.log_n, full, flags, tuple(folds), ss, mis)
        self.scored[key] = s
        return s

    def _within_model(self, fit: Fit, cause: Cause) -> bool:
        """Whether ``cause``'s correction is the model's own lines resized and turned.

        Across the fitting points, one complex gain g on the simulated phasors of
        the cells the cause touches explains its correction (R² ≥ ``RESIZED_R2``)
        and leaves the line at most twice the model's (|1 + g| ≤ 2, any angle):
        the model has the effect, mis-sized or mis-phased. A correction on a line the model
        lacks, or one that does not follow the model's line from point to point,
        is a missing effect; one under half the amplitude of the model's line
        (either whirl) is not. Nor is one whose loads the model carries already
        (``Cause.resizes_model``); one whose loads the gauges show the model lacks
        is a missing effect whatever the size of the line (``Cause.loads_decide``).
        """
        if cause.resizes_model or cause.loads_decide:
            # a moment the model's loads lack is an addition even on a line the model
            # carries larger from other sources; one they carry is a resize
            return cause.resizes_model
        cs, ss, lines = [], [], 0.0
        for i in self.design.fit_points:
            c, own = self.ev.contribution(fit, cause, i, with_load=True)
            cells = np.abs(c) > 0
            cs.append(c[cells])
            ss.append(own[cells])
            # the model's own power on the lines the correction touches, both whirls
            k2 = self.ev.pairs[i].difference.size
            touched = np.repeat(cells[:k2].reshape(-1, 2).any(axis=1), 2)
            lines += float(np.sum(np.abs(own[:k2][touched]) ** 2))
            lines += float(np.sum(np.abs(own[k2:][cells[k2:]]) ** 2))
        cv, sv = np.concatenate(cs), np.concatenate(ss)
        cc, s2 = float(np.vdot(cv, cv).real), float(np.vdot(sv, sv).real)
        if cc and cc < SMALL_SHARE * lines:
            # a correction of under half the model's own line, in either whirl (the
            # split between the whirls is the effect's form): a resize
            return True
        if cc == 0 or s2 < 0.01 * cc:
            return False
        g = np.vdot(sv, cv) / s2
        r2 = 1.0 - float(np.sum(np.abs(cv - g * sv) ** 2)) / cc
        # the corrected line at most twice the model's, turned by any angle: a
        # mis-phase by more than 60° is a correction larger than the line, no addition
        return r2 >= RESIZED_R2 and abs(1.0 + g) <= RESIZE_BOUND

    def greedy(self, start: Model, pool: list[Cause], limit: int = 4) -> Scored:
        """Add causes from ``pool`` while the score improves (at most ``limit``)."""
        current = self.score(start)
        for _ in range(limit):
            best: Scored | None = None
            for c in pool:
                if any(c is d or conflicts(c, d) for d in current.model):
                    continue
                s = self.score((*current.model, c))
                if s.usable and s.score > current.score and (best is None or s.score > best.score):
                    best = s
            if best is None:
                break
            current = best
        return current


def _gain_change(fit: Fit, cause: Cause) -> complex:
    """ε of a parameter error's gain 1 + ε (complex for a size and an angle)."""
    p = fit.parameters(cause)
    re = p.get("gain_minus_1", p.get("gain_minus_1_re", (0.0, 0.0)))[0]
    return complex(re, p.get("gain_minus_1_im", (0.0, 0.0))[0])


def _hypotheses(s: _Search) -> dict[frozenset[str], Scored]:
    """The best usable model of every hypothesis reached."""
    hyps: dict[frozenset[str], Scored] = {}
    for x in s.scored.values():
        if x.usable and (x.hypothesis not in hyps or x.score > hyps[x.hypothesis].score):
            hyps[x.hypothesis] = x
    return hyps


def _weights(scored: list[Scored], random_state: int, draws: int = BOOTSTRAP) -> list[float]:
    """Pseudo-BMA+ weights (Yao, Vehtari, Simpson and Gelman 2018, Bayesian Analysis 13).

    exp(score) would weigh the hypotheses as if the folds' log-likelihoods were
    exact; with a few operating points, one point can carry a whole difference.
    The Bayesian bootstrap over the folds (Dirichlet(1, …, 1) weights α, the
    score n Σ α_f ℓ_f − penalty) averages the softmax over that uncertainty, so
    a hypothesis that wins on one point of nine is not stated as certain.
    """
    ll = np.array([s.folds for s in scored], float)  # (hypotheses, folds)
    pen = np.array([s.penalty for s in scored])
    n = ll.shape[1]
    if n <= 1:
        z = ll.sum(axis=1) - pen
        w = np.exp(z - z.max())
        return [float(v) for v in w / w.sum()]
    alpha = np.random.default_rng(random_state).dirichlet(np.ones(n), size=draws)  # (B, folds)
    z = n * alpha @ ll.T - pen  # (B, hypotheses)
    w = np.exp(z - z.max(axis=1, keepdims=True))
    w /= w.sum(axis=1, keepdims=True)
    return [float(v) for v in w.mean(axis=0)]


def _with(model: Model, cause: Cause) -> Model:
    return (cause, *[c for c in model if not conflicts(c, cause)])


def select(
    ev: Evaluator,
    design: Design,
    missing: list[Cause],
    nuisance: list[Cause],
    threshold: float = THRESHOLD,
    random_state: int = 0,
) -> Selection:
    """Search the model space on ``design``; weigh hypotheses; recommend."""
    s = _Search(ev, design)
    empty = s.score(())
    base = s.greedy((), nuisance)
    singles = []
    for m in missing:
        singles += [s.score((m,)), s.score(_with(base.model, m))]
    singles = [x for x in singles if x.usable]
    singles.sort(key=lambda x: -x.score)
    seen: set[frozenset[str]] = set()
    tops: list[Scored] = []
    for x in singles:
        if x.hypothesis in seen:
            continue
        seen.add(x.hypothesis)
        tops.append(s.greedy(x.model, nuisance))
        if len(tops) == TOP_SINGLES:
            break
    pairs: list[Scored] = []
    for t in tops:
        for m in missing:
            if m.effect not in t.hypothesis:
                pairs.append(s.score(_with(t.model, m)))
    pairs = [p for p in pairs if p.usable]
    if pairs:
        # then one effect more beside the best so far while that scores better: a
        # comparison with fewer effects than the data hold weighs the wrong ones
        best = max(pairs, key=lambda p: p.score)
        for _ in range(MORE_EFFECTS):
            more = [
                x
                for m in missing
                if m.effect not in best.hypothesis
                and (x := s.score(_with(best.model, m))).usable
                and x.hypothesis > best.hypothesis
            ]
            top = max(more, key=lambda x: x.score, default=None)
            if top is None or top.score <= best.score:
                break
            best = top

    hyps = _hypotheses(s)
    # every hypothesis gets the best model's nuisances (and its resized lines): the
    # greedy paths reach each one with other company, which is no comparison
    best = max(hyps.values(), key=lambda x: x.score)
    company = tuple(c for c in best.model if c.kind != "missing_effect" or c.key in best.mis_sized)
    for _h, x in list(hyps.items()):
        own = tuple(c for c in x.model if c.kind == "missing_effect" and c.key not in x.mis_sized)
        s.score((*own, *[c for c in company if not any(conflicts(c, d) for d in own)]))
    for m in missing:
        s.score(_with(company, m))
    hyps = _hypotheses(s)
    if frozenset() not in hyps:
        hyps[frozenset()] = empty  # the model itself is always a hypothesis
    names = list(hyps)
    posterior = dict(zip(names, _weights([hyps[h] for h in names], random_state), strict=True))
    effects = sorted({c.effect for c in missing})
    prob = {e: sum(p for h, p in posterior.items() if e in h) for e in effects}
    chosen = frozenset(e for e, p in prob.items() if p >= threshold)
    fallback = [h for h in hyps if h <= chosen]
    rec_h = chosen if chosen in hyps else max(fallback, key=lambda h: hyps[h].score)
    rec, held_back = hyps[rec_h], None
    if rec.cv_ss > empty.cv_ss:
        # the likelihood weighs each line by its own model error: a correction can
        # score well and still grow the gap in µm on the points it did not fit
        rec, held_back = empty, rec
    nuis_p = {}
    for c in rec.model:
        if c.kind != "missing_effect" or c.key in rec.mis_sized:  # the resized lines too
            without = s.score(tuple(d for d in rec.model if d is not c))
            delta = rec.score - without.score
            nuis_p[c.key] = float(1.0 / (1.0 + math.exp(-min(max(delta, -700), 700))))
    return Selection(design, empty, s.scored, hyps, posterior, prob, rec, nuis_p, held_back)
