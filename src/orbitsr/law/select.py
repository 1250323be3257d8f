"""Selecting one law per component: every law scored, none with a pole in reach,
the scatter factor from the law selected, and a word when the runs cannot decide.

Every scored law of both representations (:class:`~orbitsr.law.search.Scored`,
fitted by variable projection) has a description length, in units of
−2 ln L::

    χ²/s² + k·ln n + 2·complexity·ln(symbols)

(data, constants, and the code length of the tree, as Exhaustive Symbolic
Regression's MDL counts it). Laws are visited in order of it; each is
polished and checked over twice the runs' span (:mod:`orbitsr.law.safety`),
and the first without a pole or a domain edge there is selected. Every law
not visited has a longer description than the selected one (polishing a
visited law only shortens it, and every law within :data:`MARGIN` of the
selected is polished), so no pruned law could have won.

The scatter factor s² (≥ 1, the run-to-run scatter the runs' SEs do not hold)
is the reduced χ² of the selected law, found by iterating selection and s² to
a fixed point, not that of the most flexible law (which over-fits and keeps
s² at 1).

The runs cannot separate two laws when their description lengths are within
:data:`MARGIN` (6: below Kass & Raftery's "strong" evidence) while their
predictions within the checked span differ by more than two of the runs'
SEs. The selection then says so, how far apart they are, and where a run
would tell them apart.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from orbitsr.law.names import UNITS, _number, describe, symbol
from orbitsr.law.safety import check_box, check_grid, negative_at, singularity
from orbitsr.law.search import Candidate, Front, Scored

__all__ = ["MARGIN", "Selection", "choose", "select"]

log = logging.getLogger(__name__)
MARGIN = 6.0  # description lengths within this are not told apart (−2 ln L units)
APART_SE = 2.0  # predictions further apart than this many run SEs are different laws
MAX_VISIT = 400  # laws polished and checked before giving up (each one a pole)
MAX_RIVALS = 40  # laws within the margin compared with the selected one


@dataclass
class Selection:
    """What :func:`choose` decided for one component.

    Attributes
    ----------
    selected : Candidate or None
    variance_factor : float
        s², the reduced χ² of the selected law (at least 1).
    dropped : list of Candidate
        Laws with a shorter description than the selected one, not selected
        because of a pole or domain edge within the checked span (their
        ``singular`` says where).
    rivals : list of Candidate
        Laws within :data:`MARGIN` whose predictions differ from the selected
        one's: the runs cannot separate them.
    flags : list of str
        Each sentence the user should read: identifiability, sign changes,
        dropped laws.
    identifiable : bool
        False when rivals exist or the selected law uses every degree of freedom.
    """

    selected: Candidate | None
    variance_factor: float
    dropped: list[Candidate] = field(default_factory=list)
    rivals: list[Candidate] = field(default_factory=list)
    flags: list[str] = field(default_factory=list)
    identifiable: bool = True


def _mdl(
    chi2: np.ndarray, k: np.ndarray, cx: np.ndarray, s2: float, n: int, sym: int
) -> np.ndarray:
    return chi2 / s2 + k * math.log(n) + 2 * cx * math.log(sym)


def choose(
    fronts: list[Front],
    x: np.ndarray,
    se_m: np.ndarray,
    names: list[str],
    n_symbols: int,
) -> Selection:
    """Select one law over every scored law of ``fronts`` (see the module)."""
    entries: list[Scored] = [s for f in fronts for s in f.all_scored() if math.isfinite(s.chi2)]
    n = x.shape[0]
    if not entries:
        return Selection(None, 1.0, flags=["no law fits the runs"])
    grid = check_grid(check_box(x))
    k = np.array([e.n_parameters for e in entries], float)
    cx = np.array([e.complexity for e in entries], float)
    checked: dict[int, str | None] = {}

    def singular(i: int) -> str | None:
        if i not in checked:
            cand = entries[i].candidate()
            if cand is None:
                checked[i] = "it cannot be fitted"
            else:
                cand.singular = singularity(cand, x, grid, names)
                checked[i] = cand.singular
        return checked[i]

    s2, sel_i, order, mdl = 1.0, -1, np.arange(0), np.zeros(0)
    for _ in range(8):
        chi2 = np.array([e.chi2 for e in entries])
        mdl = _mdl(chi2, k, cx, s2, n, n_symbols)
        order = np.argsort(mdl, kind="stable")
        sel_i = -1
        for i in order[:MAX_VISIT]:
            if singular(int(i)) is None:
                sel_i = int(i)
                break
        if sel_i < 0:
            break
        # polishing lowered χ² of the visited laws: re-rank before trusting the order
        chi2 = np.array([e.chi2 for e in entries])
        mdl = _mdl(chi2, k, cx, s2, n, n_symbols)
        better = [int(i) for i in np.flatnonzero(mdl < mdl[sel_i]) if singular(int(i)) is None]
        if better:
            sel_i = min(better, key=lambda i: (mdl[i], cx[i]))
        dof = n - k[sel_i]
        new = max(1.0, chi2[sel_i] / dof) if dof >= 1 else s2
        if abs(new - s2) <= 1e-9 * s2:
            break
        s2 = new
    if sel_i < 0:
        return Selection(
            None,
            s2,
            flags=[
                f"every law of the {min(len(entries), MAX_VISIT)} shortest has a pole or a "
                "domain edge within twice the runs' span: no law selected"
            ],
        )
    chi2 = np.array([e.chi2 for e in entries])
    mdl = _mdl(chi2, k, cx, s2, n, n_symbols)
    for e, m in zip(entries, mdl, strict=True):
        if e._built and e._built[0] is not None:
            e._built[0].bic = float(m)
    for f in fronts:  # every front member shows its description length
        for mem in f.members:
            mem.bic = float(
                _mdl(
                    np.array([mem.chi2]),
                    np.array([mem.n_parameters]),
                    np.array([mem.complexity]),
                    s2,
                    n,
                    n_symbols,
                )[0]
            )
    sel = entries[sel_i].candidate()
    assert sel is not None  # visited and found regular
    sel.bic = float(mdl[sel_i])
    out = Selection(sel, s2)
    out.dropped = [
        c
        for i in np.flatnonzero(mdl < mdl[sel_i])
        if (c := entries[int(i)].candidate()) is not None and c.singular is not None
    ]
    out.dropped.sort(key=lambda c: c.bic)
    for c in out.dropped[:2]:
        out.flags.append(
            f"{describe(c, names)} describes the runs better (MDL {c.bic:.1f} against "
            f"{sel.bic:.1f}) but has {c.singular}: not selected"
        )
    warn = negative_at(sel, grid, names)
    if warn is not None:
        sel.warning = warn
        out.flags.append(f"within twice the runs' span {warn}: read it as 0 there")
    _identifiability(out, entries, mdl, sel_i, x, se_m, names, grid, singular)
    return out


def _identifiability(
    out: Selection,
    entries: list[Scored],
    mdl: np.ndarray,
    sel_i: int,
    x: np.ndarray,
    se_m: np.ndarray,
    names: list[str],
    grid: np.ndarray,
    singular: object,
) -> None:
    sel = out.selected
    assert sel is not None
    n = x.shape[0]
    if n - sel.n_parameters < 1:
        out.identifiable = False
        out.flags.append(
            f"{n} runs leave {describe(sel, names)} no degree of freedom: its fit is exact, "
            "its scatter unknown; add a run"
        )
    # rivals: laws as short (within the margin) with no more constants; a richer law
    # within the margin differs at the span's edges by its unneeded term's noise
    near = [
        int(i)
        for i in np.argsort(mdl)
        if mdl[i] <= mdl[sel_i] + MARGIN
        and int(i) != sel_i
        and entries[int(i)].n_parameters <= sel.n_parameters
    ]
    sigma = math.sqrt(out.variance_factor) * float(np.median(se_m))
    with np.errstate(all="ignore"):
        base = np.asarray(sel.predict(grid), float)
    worst: tuple[float, Candidate, int] | None = None
    for i in near[:MAX_RIVALS]:
        if singular(i) is not None:  # type: ignore[operator]
            continue
        cand = entries[i].candidate()
        if cand is None:
            continue
        cand.bic = float(mdl[i])
        with np.errstate(all="ignore"):
            diff = np.abs(np.asarray(cand.predict(grid), float) - base)
        if not np.isfinite(diff).all():
            continue
        j = int(np.argmax(diff))
        if diff[j] > APART_SE * sigma:
            out.rivals.append(cand)
            if worst is None:  # the shortest rival: the most plausible other law
                worst = (float(diff[j]), cand, j)
    if worst is None:
        return
    out.identifiable = False
    gap, rival, j = worst
    at = grid[j]
    rel = gap / max(abs(base[j]), 1e-12)
    with np.errstate(all="ignore"):
        diff = np.abs(np.asarray(rival.predict(grid), float) - base)
    where = _suggest(grid, diff, x, APART_SE * sigma)
    more = f" (and {len(out.rivals) - 1} more)" if len(out.rivals) > 1 else ""
    # name only the variables either law depends on: the others' grid values are arbitrary
    used = {s.name for c in (sel, rival) for s in c.expression.free_symbols}
    shown = [i for i, v in enumerate(names) if v in used] or list(range(len(names)))
    sub = [names[i] for i in shown]
    out.flags.append(
        f"{n} runs cannot separate {describe(sel, names)} from {describe(rival, names)}{more} "
        f"(MDL {sel.bic:.1f} and {rival.bic:.1f}); they differ by {rel:.0%} "
        f"({gap * 1e6:.3g} µm) at {_point(at[shown], sub)}; add a run at "
        f"{_point(where[shown], sub)}"
    )


def _suggest(grid: np.ndarray, diff: np.ndarray, x: np.ndarray, floor: float) -> np.ndarray:
    """Where a run would separate two laws: the point of largest difference within
    1.5× the runs' span (a run a rig can reach more readily than the far edge), or
    anywhere in the checked span if they agree within it."""
    lo, hi = x.min(axis=0), x.max(axis=0)
    mid, half = (lo + hi) / 2, 0.75 * (hi - lo)
    inside = np.all(np.abs(grid - mid) <= half + 1e-9 * (1 + np.abs(mid)), axis=1)
    pick = np.where(inside & (diff > floor), diff, -np.inf)
    if not np.isfinite(pick).any():
        pick = diff
    return grid[int(np.argmax(pick))]


def _point(p: np.ndarray, names: list[str]) -> str:
    return ", ".join(
        f"{symbol(n)} = {_number(float(v))} {UNITS.get(n, '')}".strip()
        for n, v in zip(names, p, strict=True)
    )


def select(fronts: list[Front], n: int, n_symbols: int) -> tuple[Candidate | None, float]:
    """The law of smallest description length over the fronts' members, and s².

    The older interface, without the span check (it has no variables' values);
    :func:`choose` is what :func:`orbitsr.laws` uses.
    """
    members = [m for f in fronts for m in f.members]
    if not members:
        return None, 1.0
    s2 = 1.0
    best = members[0]
    for _ in range(8):
        for m in members:
            m.bic = (
                m.chi2 / s2 + m.n_parameters * math.log(n) + 2 * m.complexity * math.log(n_symbols)
            )
        best = min(members, key=lambda m: (m.bic, m.complexity))
        dof = n - best.n_parameters
        new = max(1.0, best.chi2 / dof) if dof >= 1 else s2
        if abs(new - s2) <= 1e-9 * s2:
            break
        s2 = new
    return best, s2
