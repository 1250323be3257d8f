"""The dynamic model's truth: each line's contribution per mechanism, and the load share.

A nonlinear model has no closed-form line amplitudes, so the truth is
measured: a least-squares fit of forward and backward whirl phasors at every
kinematic frequency (``u ⊃ F e^{i2πft} + B e^{−i2πft}``) to the noise-free
probe signal, once with every mechanism on and once with each one off. The
difference is that mechanism's contribution (in a nonlinear model the
contributions need not add up to the total, which is reported too). To keep
``synth`` fast the switching is done on a stretch of ``[dynamic]
truth_revolutions`` whole carrier revolutions from t = 0.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from orbitsr.kinematics import Kinematics

if TYPE_CHECKING:
    from orbitsr.sim.dynamic.simulate import Response
    from orbitsr.sim.model import Case

__all__ = ["LINES", "fit_lines", "load_share", "truth_of"]

#: (kinematic source, harmonic, component label) of every line the truth reports
LINES: tuple[tuple[str, int, str], ...] = (
    ("carrier", 1, "carrier_1p"),
    ("carrier", 2, "main_shaft_2p"),
    ("carrier", 3, "main_shaft_3p"),
    ("carrier", 4, "main_shaft_4p"),
    ("carrier", 5, "main_shaft_5p"),
    ("carrier", 6, "main_shaft_6p"),
    ("planet_rel_carrier", 1, "planet_runout"),
    ("sun_rel_carrier", 1, "sun_runout"),
    ("sun_rel_carrier", 2, "sun_runout_2x"),
    ("sun", 2, "sun_2p"),
    ("mesh", 1, "mesh"),
)

MIN_LINE_M = 0.05e-6  # smallest contribution the truth lists

# mechanisms that move the sun (row_load_asymmetry only splits bearing rows)
_MOVING = (
    "carrier_runout",
    "planet_runout",
    "planet_position_error",
    "mesh_variation",
    "gear_coupling_misalignment",
    "sun_spline_coupling",
    "gravity",
    "main_shaft_bending",
)


def fit_lines(
    u: np.ndarray, t: np.ndarray, kin: Kinematics
) -> tuple[dict[str, tuple[complex, complex]], complex]:
    """Forward and backward phasors at every line of :data:`LINES`, and the mean.

    Returns
    -------
    lines : dict
        label -> (F, B), m, at t = 0.
    mean : complex
    """
    freqs = [kin.frequency_hz(src, h) for src, h, _ in LINES]
    cols = [np.ones(t.size, complex)]
    for f in freqs:
        cols.append(np.exp(2j * np.pi * abs(f) * t))
        cols.append(np.exp(-2j * np.pi * abs(f) * t))
    a = np.stack(cols, axis=1)
    coef = np.linalg.lstsq(a, u, rcond=None)[0]
    out = {}
    for k, (_src, _h, label) in enumerate(LINES):
        fwd, bwd = coef[1 + 2 * k], coef[2 + 2 * k]
        # a negative kinematic frequency swaps what "forward" means
        if freqs[k] < 0:
            fwd, bwd = bwd, fwd
        out[label] = (complex(fwd), complex(bwd))
    return out, complex(coef[0])


def _component(
    source: str, label: str, src: str, h: int, fb: tuple[complex, complex], kin: Kinematics
) -> dict[str, Any]:
    return {
        "source": source,
        "component": label,
        "kinematic_source": src,
        "harmonic": h,
        "frequency_hz": kin.frequency_hz(src, h),
        "forward_amplitude_m": abs(fb[0]),
        "forward_phase_rad": float(np.angle(fb[0])),
        "backward_amplitude_m": abs(fb[1]),
        "backward_phase_rad": float(np.angle(fb[1])),
    }


def load_share(resp: Response, rows: int = 2) -> dict[str, Any]:
    """Kγ per planet and per row (the paper's Eq. 6), means and 1p cycles.

    Row loads are the bearing load split by ``row_excess`` (upwind first).
    The 1p cycle is the least-squares cosine at the carrier frequency:
    ``Kγ ≈ mean + A cos(θ_C + φ)``.
    """
    bearing = resp.bearing
    lever = np.ones(1) if rows == 1 else 1.0 - 2.0 * np.arange(rows) / (rows - 1)
    per_row = bearing[:, :, None] * (1.0 + resp.row_excess[:, :, None] * lever) / rows
    mean_planet = bearing.mean(axis=1, keepdims=True)
    kg = bearing / mean_planet
    # Eq. 6 per row: a bearing's load over the mean planet's load in that row
    kg_row = per_row / per_row.mean(axis=1, keepdims=True)
    th = resp.theta

    def cycle(sig: np.ndarray) -> dict[str, float]:
        a = np.stack([np.ones_like(th), np.cos(th), -np.sin(th)], axis=1)
        c = np.linalg.lstsq(a, sig, rcond=None)[0]
        return {
            "mean": float(c[0]),
            "amplitude_1p": float(math.hypot(c[1], c[2])),
            "phase_1p_rad": float(math.atan2(c[2], c[1])),
        }

    npl = bearing.shape[1]
    return {
        "kgamma_planet": {str(i): cycle(kg[:, i]) for i in range(npl)},
        "kgamma_row": {
            f"{i}/{'upwind' if r == 0 else 'downwind' if r == rows - 1 else r}": cycle(
                kg_row[:, i, r]
            )
            for i in range(npl)
            for r in range(rows)
        },
        "upwind_over_downwind": float(per_row[:, :, 0].mean() / per_row[:, :, -1].mean())
        if rows > 1
        else 1.0,
    }


def truth_of(case: Case, resp: Response, kin: Kinematics, *, switch: bool) -> dict[str, Any]:
    """Truth of one dynamic run (see the module's docstring)."""
    from orbitsr.sim.dynamic.params import DynamicSpec
    from orbitsr.sim.dynamic.simulate import respond

    names = case.gearbox.gearbox().planet_names or ()
    share = load_share(resp, case.sensors.rows)
    for key in ("kgamma_planet",):
        share[key] = {names[int(k)] if names else k: v for k, v in share[key].items()}
    total, mean = fit_lines(resp.probe, resp.t, kin)
    out: dict[str, Any] = {
        "static_offset_m": {"z": mean.real, "y": mean.imag},
        "load_share": share,
        "kgamma_planet_mean": {k: v["mean"] for k, v in share["kgamma_planet"].items()},
        "total_lines": [
            _component("all", label, src, h, total[label], kin) for src, h, label in LINES
        ],
        "components": [],
    }
    if not switch:
        out["components_method"] = "not computed (truth=False)"
        return out
    spec = getattr(case, "dynamic", None) or DynamicSpec()
    seconds = spec.truth_revolutions / abs(kin.carrier_hz)
    seconds = min(seconds, resp.t[-1] + 1.0 / case.sensors.sample_rate_hz)
    short = respond(case, seconds)
    full, _ = fit_lines(short.probe, short.t, kin)
    enabled = [m for m in _MOVING if m in case.sources and case.sources[m].enabled]
    comps = []
    for mech in enabled:
        off = respond(case, seconds, off=(mech,))
        lines, _ = fit_lines(off.probe, off.t, kin)
        for src, h, label in LINES:
            fb = (full[label][0] - lines[label][0], full[label][1] - lines[label][1])
            # below 0.05 µm a difference of two runs is interaction and
            # round-off, not a line this mechanism makes
            if max(abs(fb[0]), abs(fb[1])) > MIN_LINE_M:
                comps.append(_component(mech, label, src, h, fb, kin))
    sr = case.sources.get("sun_runout")
    if sr is not None and sr.enabled:
        e = sr.eccentricity_um * 1e-6 * np.exp(1j * math.radians(sr.angle_deg))  # type: ignore[attr-defined]
        comps.append(_component("sun_runout", "sun_runout", "sun_rel_carrier", 1, (e, 0j), kin))
    out["components"] = comps
    out["components_method"] = (
        f"full minus switched-off, least-squares phasors on the first {seconds:.4g} s "
        f"({spec.truth_revolutions:g} carrier revolutions), noise-free"
    )
    return out
