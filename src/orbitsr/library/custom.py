"""User-defined terms: any integer combination of kinematic angles, or a fixed frequency."""

from __future__ import annotations

from collections.abc import Sequence

from orbitsr.exceptions import OrbitsrError
from orbitsr.kinematics import Kinematics
from orbitsr.library.base import Term

__all__ = ["fixed_frequency_term", "term"]


def term(kin: Kinematics, parts: Sequence[tuple[str, int]], component: str | None = None) -> Term:
    """A term whose angle is Σ k·θ_source, e.g. ``term(kin, [("mesh", 1), ("sun", -2)])``.

    Parameters
    ----------
    kin : Kinematics
        The run's kinematics (for the source ratios).
    parts : sequence of (source name, integer multiple)
    component : str, optional
        Label in results; default the readable angle.
    """
    if not parts:
        raise OrbitsrError("a term needs at least one (source, multiple) part")
    order = 0.0
    names = []
    for source, k in parts:
        src = kin.source(source)
        if int(k) != k or k == 0:
            raise OrbitsrError(
                f"term part ({source!r}, {k!r}): the multiple must be a non-zero integer"
            )
        order += k * abs(src.ratio)
        names.append(f"{int(k)}*{src.symbol}")
    if order <= 0:
        raise OrbitsrError(
            f"term {' + '.join(names)} turns backwards or not at all (order {order:g}); "
            "write it with the opposite signs: every term has both whirl directions"
        )
    name = " + ".join(names)
    return Term(name=name, component=component or name, parts=tuple(parts), order=order)


def fixed_frequency_term(frequency_hz: float, component: str = "unexplained") -> Term:
    """A term at a fixed frequency, not locked to any shaft."""
    if not frequency_hz > 0:
        raise OrbitsrError(f"a fixed-frequency term needs a frequency > 0 Hz, got {frequency_hz}")
    return Term(
        name=f"2*pi*{frequency_hz:.6g}*t",
        component=component,
        parts=(),
        order=float("nan"),
        fixed_hz=float(frequency_hz),
    )
