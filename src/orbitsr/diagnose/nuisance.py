"""Nuisance causes of a sim-to-real gap: what is not a missing effect.

- ``angle_offset``: the model's shaft angle, start time or probe angle is
  offset (each line turned by order × Δθ, or by 2πfΔt), its signals delayed by
  a common phase, with a common gain; nonlinear in the offset, so the search
  fits it (:mod:`orbitsr.diagnose.search`) before the linear causes;
- ``parameter_error``: an effect the simulation has is mis-sized, its lines
  scaled by a gain (optionally a complex one, size and angle);
- ``spurious_in_simulation``: lines the model has and the measurement lacks
  (an under-damped model's shaft harmonics: ``insufficient_damping``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from orbitsr.diagnose.cause import Cause, Column, Context, complex_columns, mask
from orbitsr.diagnose.decompose import Pair

__all__ = ["angle_offset", "gain_cause", "spurious"]


def gain_cause(
    effect: str, pick: Callable[[tuple], bool], complex_gain: bool
) -> Callable[[list[Pair], Context], Cause | None]:
    """``parameter_error``: the model's own lines of an effect scaled (by 1 + ε)."""

    def make(pairs: list[Pair], ctx: Context) -> Cause | None:
        lines = mask(pairs[0], pick)[:, None] & ctx.simulated_present & ~ctx.excess
        if not lines.any():
            return None

        def build(pair: Pair, u: np.ndarray, c: Context) -> list[Column]:
            base = np.where(lines, u, 0.0)
            return complex_columns(base) if complex_gain else [Column(base)]

        comps = sorted({pairs[0].keys[k] for k in np.flatnonzero(lines.any(axis=1))})
        return Cause(
            effect,
            "parameter_error",
            "size and angle" if complex_gain else "size",
            f"{effect} is in the model but mis-sized"
            + (" and turned" if complex_gain else "")
            + ": its lines scaled",
            2 if complex_gain else 1,
            ["gain_minus_1_re", "gain_minus_1_im"] if complex_gain else ["gain_minus_1"],
            comps,
            "simulation",
            build,
            uses_simulation=True,
        )

    return make


def spurious(pairs: list[Pair], ctx: Context) -> Cause | None:
    """Lines the model has and the measurement lacks: attenuated."""
    cells = ctx.spurious
    if not cells.any():
        return None
    orders = [pairs[0].terms[k].order for k in np.flatnonzero(cells.any(axis=1))]
    shaft = all(abs(q - round(q)) < 1e-9 and round(q) >= 3 for q in orders)
    effect = "insufficient_damping" if shaft else "spurious_lines"

    def build(pair: Pair, u: np.ndarray, c: Context) -> list[Column]:
        return [Column(-np.where(cells, u, 0.0))]

    comps = sorted({pairs[0].keys[k] for k in np.flatnonzero(cells.any(axis=1))})
    return Cause(
        effect,
        "spurious_in_simulation",
        "attenuate",
        "the model shows lines the measurement lacks"
        + (": its shaft harmonics are under-damped" if shaft else ""),
        1,
        ["attenuation"],
        comps,
        "simulation",
        build,
        uses_simulation=True,
    )


def angle_offset(variant: str) -> Callable[[list[Pair], Context], Cause | None]:
    """The model's shaft angle (or start time) offset, a common signal phase, a common gain."""
    spec = {
        "shaft angle": (["shaft_angle_rad"], False),
        "shaft angle and gain": (["shaft_angle_rad"], True),
        "signal phase and gain": (["signal_phase_rad"], True),
        "shaft angle, signal phase and gain": (["shaft_angle_rad", "signal_phase_rad"], True),
        "start time": (["start_time_s"], False),
        "probe angle and gain": (["probe_angle_rad"], True),
    }[variant]
    names, gain = spec

    def transform(pair: Pair, x: np.ndarray) -> np.ndarray:
        d = np.array([1.0, -1.0])[None, :]
        phase = np.zeros((len(pair.terms), 1))
        turn = 0.0  # a probe pair mounted at another angle turns the whole orbit
        for name, v in zip(names, x, strict=True):
            if name == "shaft_angle_rad":
                phase = phase + pair.orders[:, None] * v
            elif name == "signal_phase_rad":
                phase = phase + v
            elif name == "probe_angle_rad":
                turn = v
            else:
                phase = phase + 2 * math.pi * pair.frequency_hz[:, None] * v
        return pair.simulated.phasor * np.exp(1j * d * phase) * np.exp(1j * turn)

    def make(pairs: list[Pair], ctx: Context) -> Cause | None:
        def build(pair: Pair, u: np.ndarray, c: Context) -> list[Column]:
            return []

        return Cause(
            "angle_offset",
            "angle_offset",
            variant,
            "the model's shaft angle or start time is offset"
            + (", with a common gain" if gain else ""),
            len(names) + int(gain),
            [*names, *(["gain"] if gain else [])],
            ["all"],
            "simulation",
            build,
            nonlinear=list(names),
            transform=transform,
            gain_column=gain,
        )

    return make
