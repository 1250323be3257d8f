"""The kinematic library seen by housing-fixed probes.

A vector fixed in the carrier turns forward in the housing, so the housing
frame sees w_F = e^{+iθ_C} w_C. A carrier-frame forward whirl F e^{+iqθ_C}
becomes F e^{+i(q+1)θ_C}; a backward one B e^{−iqθ_C} becomes B e^{−i(q−1)θ_C}
(the constant for q = 1: gravity; forward at 1 − q for q < 1); the
carrier-frame constant becomes a forward 1p. The phasors keep their values,
only their columns move, so every column is labelled with the whirl it
carries (``docs/kinematics.md`` derives it).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from orbitsr.exceptions import KinematicsError
from orbitsr.kinematics import Kinematics
from orbitsr.library.base import Term, Whirl

__all__ = ["OFFSET_LABEL", "probe_term", "probe_whirls", "to_probe_frame"]

# The carrier-frame constant (a sun offset fixed in the carrier, e.g. carrier
# runout): a forward 1p from the housing.
OFFSET_LABEL = "carrier_frame_offset"
_EPS = 1e-9

Part = tuple[str, int]


def _shift(parts: Iterable[Part], k: int) -> tuple[Part, ...]:
    """``parts`` with k·θ_C added (merged into an existing carrier part)."""
    out = dict(parts)
    out["carrier"] = out.get("carrier", 0) + k
    return tuple((s, m) for s, m in out.items() if m != 0)


def _name(parts: tuple[Part, ...], kin: Kinematics) -> str:
    text = ""
    for s, m in parts:
        sym = kin.source(s).symbol
        mag = sym if abs(m) == 1 else f"{abs(m)}*{sym}"
        if not text:
            text = mag if m > 0 else f"-{mag}"
        else:
            text += f" {'+' if m > 0 else '-'} {mag}"
    return text


def probe_whirls(term: Term) -> list[tuple[int, float, tuple[Part, ...], Whirl]]:
    """Where a carrier-frame term's whirls land for housing probes.

    Returns
    -------
    list of (column, order, parts, whirl)
        Column 0 (forward) or 1 (backward) of a housing-frame term of that
        order and angle; a backward 1p is the constant and is not listed.
    """
    q = term.order
    fwd, bwd = term.whirl(0), term.whirl(1)
    out = []
    if fwd is not None:
        out.append((0, q + 1.0, _shift(term.parts, 1), fwd))
    if bwd is not None and abs(q - 1.0) > _EPS:
        if q > 1.0:
            out.append((1, q - 1.0, _shift(term.parts, -1), bwd))
        else:
            neg = tuple((s, -m) for s, m in term.parts)
            out.append((0, 1.0 - q, _shift(neg, 1), bwd))
    return out


def _term(
    order: float, parts: tuple[Part, ...], whirls: list[Any], kin: Kinematics, first: int = 0
) -> Term:
    fwd, bwd = whirls
    # the label is the whirl placed first, i.e. the higher-priority source
    main = whirls[first] if whirls[first] is not None else (fwd if fwd is not None else bwd)
    return Term(
        name=_name(parts, kin),
        component=main.label,
        parts=parts,
        order=order,
        parent=main.parent,
        sideband_order=main.sideband_order,
        whirls=(fwd, bwd),
    )


def probe_term(term: Term, whirl: int, kin: Kinematics) -> Term:
    """The housing-frame term that carries ``term``'s ``whirl`` (+1 or -1) alone."""
    for c, order, parts, w in probe_whirls(term):
        if w.direction == whirl:
            whirls: list[Whirl | None] = [None, None]
            whirls[c] = w
            return _term(order, parts, whirls, kin)
    raise KinematicsError(
        f"{term.component}: a backward 1p is the constant offset for housing-fixed probes, "
        "not a line"
    )


def to_probe_frame(terms: Iterable[Term], kin: Kinematics, offset: bool = True) -> list[Term]:
    """Carrier-frame terms rebuilt for housing probes, in priority order.

    Whirls that land at one order share a term (its forward column carries
    one source, its backward column another); a fixed-frequency term is
    already in the probe frame and is kept as it is.

    Parameters
    ----------
    terms : iterable of Term
        Carrier-frame terms, highest priority first.
    kin : Kinematics
    offset : bool
        Add the carrier-frame constant (``carrier_frame_offset``, forward 1p).
    """
    slots: dict[tuple[str, float], list[Any]] = {}
    if offset:
        slots[("order", 1.0)] = [1.0, (("carrier", 1),), [Whirl(OFFSET_LABEL, 0.0, 1), None], 0]
    for term in terms:
        if term.fixed_hz is not None:
            slots.setdefault(("hz", round(term.fixed_hz, 9)), [term])
            continue
        for col, order, parts, whirl in probe_whirls(term):
            slot = slots.setdefault(("order", round(order, 9)), [order, parts, [None, None], col])
            if slot[2][col] is None:
                slot[2][col] = whirl
    out = []
    for key, slot in slots.items():
        if key[0] == "hz":
            out.append(slot[0])
        else:
            out.append(_term(slot[0], slot[1], slot[2], kin, slot[3]))
    return out
