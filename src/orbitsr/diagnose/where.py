"""Where a simulation departs: every line, whirl and channel, with a status.

For each line of a pair the measured and the simulated phasor are compared
per whirl direction (the complex orbit z + i y: forward e^{+iφ}, backward
e^{−iφ}) and per probe channel (z = Re[(F + B̄) e^{iφ}], y = Im[(F − B̄) e^{iφ}]).
A phasor is *present* when it stands ``PRESENCE_Z`` standard errors of the
difference (one detection limit for both runs) and ``MIN_AMPLITUDE_M`` above
zero; the difference's standard error combines both runs' HAC errors, its
z-score is |Δ|/SE (under agreement z² is χ² with two degrees of freedom, so
p = exp(−z²/2)). A phase error is only defined where the line is present in
both runs.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from orbitsr.diagnose.decompose import Pair

__all__ = ["MIN_AMPLITUDE_M", "PRESENCE_Z", "STATUSES", "present", "where_rows"]

PRESENCE_Z = 5.0
AGREE_Z = 5.0
MIN_AMPLITUDE_M = 5e-8
STATUSES = ("missing_in_simulation", "spurious_in_simulation", "mismatched", "agrees")


def present(x: np.ndarray, var: np.ndarray) -> np.ndarray:
    """Whether each phasor stands clear of zero (PRESENCE_Z SE and MIN_AMPLITUDE_M)."""
    se = np.sqrt(np.maximum(var, 0.0))
    return (np.abs(x) > PRESENCE_Z * se) & (np.abs(x) > MIN_AMPLITUDE_M)


def status(m: complex, vm: float, s: complex, vs: float) -> tuple[str, float, float]:
    """(status, z, SE) of one compared phasor."""
    se = math.sqrt(max(vm + vs, 1e-30))
    z = abs(m - s) / se
    # one detection limit for both runs (the difference's): a noise-free model's line
    # the measurement could not resolve is not called spurious
    pm = bool(present(np.array([m]), np.array([vm + vs]))[0])
    ps = bool(present(np.array([s]), np.array([vm + vs]))[0])
    if pm and not ps:
        return "missing_in_simulation", z, se
    if ps and not pm:
        return "spurious_in_simulation", z, se
    if pm and ps and z > AGREE_Z:
        return "mismatched", z, se
    return "agrees", z, se


def _row(
    pair: Pair, k: int, whirl: str, channel: str, m: complex, vm: float, s: complex, vs: float
) -> dict[str, Any]:
    st, z, se = status(m, vm, s, vs)
    both = st in ("mismatched",) or (
        st == "agrees" and bool(present(np.array([m, s]), np.full(2, vm + vs)).all())
    )
    term = pair.terms[k]
    return {
        "pair": pair.label,
        "component": pair.keys[k],
        "frequency_hz": float(pair.frequency_hz[k]),
        "order": float(term.order),
        "whirl": whirl,
        "channel": channel,
        "measured_m": abs(m),
        "simulated_m": abs(s),
        "measured_phase_rad": float(np.angle(m)),
        "simulated_phase_rad": float(np.angle(s)),
        "difference_m": abs(m - s),
        "difference_se_m": se,
        "gain": abs(s) / abs(m) if both else None,
        "phase_error_rad": float(np.angle(s / m)) if both else None,
        "z": z,
        "p_value": math.exp(-min(z * z / 2, 700.0)),
        "status": st,
    }


def where_rows(pair: Pair) -> list[dict[str, Any]]:
    """Every line of ``pair`` per whirl (channel ``orbit``) and per channel (whirl ``both``)."""
    rows = []
    m, s = pair.measured, pair.simulated
    for k in range(len(pair.terms)):
        for d, whirl in enumerate(("forward", "backward")):
            rows.append(
                _row(
                    pair,
                    k,
                    whirl,
                    "orbit",
                    m.phasor[k, d],
                    m.var[k, d],
                    s.phasor[k, d],
                    s.var[k, d],
                )
            )
        (fm, bm), (fs, bs) = m.phasor[k], s.phasor[k]
        vm, vs = float(m.var[k].sum()), float(s.var[k].sum())
        rows.append(_row(pair, k, "both", "z", fm + np.conj(bm), vm, fs + np.conj(bs), vs))
        rows.append(_row(pair, k, "both", "y", fm - np.conj(bm), vm, fs - np.conj(bs), vs))
    return rows


def load_rows(pair: Pair) -> list[dict[str, Any]]:
    """Load-share quantities (per planet, per bearing row, 1p cycles, row ratio) compared."""
    rows = []
    lm, ls = pair.measured.load, pair.simulated.load
    for key, (m, vm) in lm.items():
        if key not in ls:
            continue
        s, vs = ls[key]
        se = math.sqrt(max(vm + vs, 1e-30))
        z = abs(m - s) / se if math.isfinite(se) else 0.0
        cyclic = key.startswith("cycle:")
        rows.append(
            {
                "pair": pair.label,
                "quantity": key,
                "measured": abs(m) if cyclic else m.real,
                "simulated": abs(s) if cyclic else s.real,
                "difference": abs(m - s) if cyclic else (m - s).real,
                "difference_se": se,
                "z": z,
                "status": "agrees" if z <= AGREE_Z else "mismatched",
            }
        )
    return sorted(rows, key=lambda r: -r["z"])
