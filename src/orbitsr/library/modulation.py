"""Labels of fitted terms for output: whirl sources, aliases, modulation sidebands.

A line whose amplitude follows the carrier, A (1 + m cos(θ_C + ψ)) e^{iqθ_C},
is the line and two sidebands at q ± 1 with phasors A μ/2 and A μ̄/2,
μ = m e^{iψ}. :func:`modulation` estimates μ for every parent with selected
sidebands from the fitted phasors (``docs/kinematics.md``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

from orbitsr.kinematics import Kinematics
from orbitsr.library.base import Term, Whirl, display_name

__all__ = ["as_sideband", "modulation", "term_labels"]

Phasors = tuple[complex, complex]


def term_labels(term: Term, phasors: Phasors, kin: Kinematics) -> dict[str, Any]:
    """What a result row says about a fitted term's source.

    ``component`` is the label of the larger fitted whirl when the two
    columns carry different sources (housing-fixed probes); ``order`` is the
    physical (not the aliased) frequency over the carrier's.
    """
    whirls = [term.whirl(0), term.whirl(1)]
    sizes = [abs(phasors[0]), abs(phasors[1])]
    labelled = [k for k in (0, 1) if whirls[k] is not None]
    main: Whirl | None = None
    if labelled:
        main = whirls[max(labelled, key=lambda k: sizes[k])]
    if main is None or term.whirls is None:
        row: dict[str, Any] = {
            "component": term.component,
            "display_name": display_name(term),
        }
        if term.parent is not None:
            row.update(parent=term.parent, sideband_order=term.sideband_order)
    else:
        shown = dataclasses.replace(
            term, component=main.label, parent=main.parent, sideband_order=main.sideband_order
        )
        row = {"component": main.label, "display_name": display_name(shown)}
        if main.parent is not None:
            row.update(parent=main.parent, sideband_order=main.sideband_order)
        for key, w in zip(("forward", "backward"), whirls, strict=True):
            row[f"{key}_component"] = None if w is None else w.label
            row[f"{key}_carrier_frame_order"] = None if w is None else w.carrier_order
            row[f"{key}_carrier_frame_whirl"] = (
                None if w is None else ("forward" if w.direction > 0 else "backward")
            )
    fc = abs(kin.carrier_hz)
    row["order"] = term.true_hz(kin) / fc if fc > 0 else float("nan")
    aliased = term.aliased_from_hz(kin)
    if aliased is not None:
        row["aliased_from_hz"] = aliased
    return row


def as_sideband(
    term: Term, selected: Sequence[Term], kin: Kinematics, resolution_hz: float, max_k: int = 2
) -> Term | None:
    """An unexplained line at a selected line ± k·1p, relabelled as its sideband.

    Only lines seen at their own frequency (not aliased) are matched; the
    nearest k within ``resolution_hz`` wins, the smallest |k| on a tie.
    """
    fc = abs(kin.carrier_hz)
    f = term.true_hz(kin)
    best: tuple[float, int, Term] | None = None
    for parent in selected:
        if parent.component == "unexplained" or parent.sideband_order != 0:
            continue
        if parent.aliased_from_hz(kin) is not None:
            continue
        for k in range(1, max_k + 1):
            for side in (-k, k):
                miss = abs(f - (parent.true_hz(kin) + side * fc))
                if miss <= resolution_hz and (best is None or miss < best[0]):
                    best = (miss, side, parent)
    if best is None:
        return None
    _, side, parent = best
    return dataclasses.replace(
        term,
        component=f"{parent.component}_sideband",
        parent=parent.component,
        sideband_order=side,
        whirls=None,
    )


def modulation(
    terms: Sequence[Term], phasors: Sequence[Phasors], amplitude_se: Sequence[float]
) -> dict[str, list[dict[str, float]]]:
    """Modulation index and phase of every parent line with selected sidebands.

    Parameters
    ----------
    terms : sequence of Term
        The selected terms (sidebands carry ``parent`` and ``sideband_order``).
    phasors : sequence of (forward, backward)
        Their fitted phasors, m.
    amplitude_se : sequence of float
        Standard error of each term's phasor amplitude (per component), m.

    Returns
    -------
    dict of parent label to list of dict
        One entry per |k|: ``sideband_order``, ``index`` m_k = |μ_k|,
        ``phase_rad`` ψ_k = arg μ_k and ``index_se``
        ≈ s·sqrt(2 + m²)/|A| (s the sidebands' amplitude SE, A the parent).
        μ_k = (F̄U_f + F L̄_f + B Ū_b + B̄ L_b) / (|F|² + |B|²).
    """
    lines: dict[tuple[str, int, int], complex] = {}  # (label, sideband order, direction)
    ses: dict[tuple[str, int], float] = {}
    for term, pair, se in zip(terms, phasors, amplitude_se, strict=True):
        for col in (0, 1):
            w = term.whirl(col)
            if w is None:
                continue
            label = w.label if w.parent is None else w.parent
            key = (label, w.sideband_order, w.direction)
            lines[key] = lines.get(key, 0j) + pair[col]
            if w.sideband_order:
                ses[(label, abs(w.sideband_order))] = max(
                    se, ses.get((label, abs(w.sideband_order)), 0.0)
                )
    out: dict[str, list[dict[str, float]]] = {}
    for label, k in sorted(ses):
        f, b = lines.get((label, 0, 1), 0j), lines.get((label, 0, -1), 0j)
        power = abs(f) ** 2 + abs(b) ** 2
        if power == 0:
            continue
        uf, ub = lines.get((label, k, 1), 0j), lines.get((label, k, -1), 0j)
        lf, lb = lines.get((label, -k, 1), 0j), lines.get((label, -k, -1), 0j)
        mu = (
            f.conjugate() * uf + f * lf.conjugate() + b * ub.conjugate() + b.conjugate() * lb
        ) / power
        m = abs(mu)
        out.setdefault(label, []).append(
            {
                "sideband_order": k,
                "index": m,
                "phase_rad": math.atan2(mu.imag, mu.real),
                "index_se": ses[(label, k)] * math.sqrt(2 + m * m) / math.sqrt(power),
            }
        )
    return out
