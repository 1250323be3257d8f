"""The library of candidate unmodelled effects, each with its physical signature.

An effect is added to a simulation by correcting the simulated run's
components the way the effect would: a shaft-locked error adds a phasor fixed
to the shaft at its orders; structural flexibility adds sun motion in
proportion to the simulated main-shaft moments (a compliance); insufficient
damping means the model's even harmonics are too large; load-share effects
shift the planets' Kγ or the row split. Parameters are fitted on a training
pair and the same parameters are applied to a held-out pair.
"""

from __future__ import annotations

import abc
import math
from typing import Any

import numpy as np
from scipy import optimize

from orbitsr.diagnose.pair import Pair

__all__ = ["EFFECTS", "Effect", "base_label"]


def base_label(key: str) -> str:
    """``mesh_sideband (theta_mesh - theta_C)`` -> ``mesh_sideband``."""
    return key.split(" (")[0]


def _shaft_order(label: str) -> int | None:
    if label == "carrier_1p":
        return 1
    if label.startswith("main_shaft_") and label.endswith("p"):
        try:
            return int(label[len("main_shaft_") : -1])
        except ValueError:
            return None
    return None


class Effect(abc.ABC):
    """One candidate cause of the gap."""

    name: str = ""
    description: str = ""
    domain: str = "orbit"  # or "loadshare"

    @abc.abstractmethod
    def keys(self, pair: Pair) -> list[str]:
        """The components (or load-share keys) of ``pair`` this effect acts on."""

    @abc.abstractmethod
    def fit(self, pair: Pair) -> dict[str, Any]:
        """Parameters that close the training pair's gap as far as this effect can."""

    @abc.abstractmethod
    def apply(self, pair: Pair, params: dict[str, Any]) -> Pair:
        """``pair`` with its simulation corrected by the effect."""

    def describe(self, params: dict[str, Any]) -> dict[str, Any]:
        """The fitted parameters as plain numbers (for the JSON)."""
        return params


class ShaftLockedError(Effect):
    """A manufacturing or alignment error whose motion is fixed to a shaft.

    It adds, at each of its components, a forward and a backward phasor fixed
    to the shaft (re-referenced to each run's starting angle).
    """

    def __init__(
        self, name: str, description: str, labels: tuple[str, ...], cycles: bool = False
    ) -> None:
        self.name, self.description, self.labels = name, description, labels
        # a 1p error also makes the planets' load share cycle once per revolution
        self.cycles = cycles

    def keys(self, pair: Pair) -> list[str]:
        orbit = [k for k in pair.measured if base_label(k) in self.labels]
        load = [
            k for k in pair.load_m if self.cycles and k.startswith("cycle:") and k in pair.load_s
        ]
        return orbit + load

    def fit(self, pair: Pair) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k in self.keys(pair):
            if k.startswith("cycle:"):
                out[k] = (pair.load_m[k] - pair.load_s[k]) * np.exp(-1j * pair.origin)
                continue
            q = pair.orders[k]
            (fm, bm), (fs, bs) = pair.measured[k], pair.simulated[k]
            out[k] = (
                (fm - fs) * np.exp(-1j * q * pair.origin),
                (bm - bs) * np.exp(1j * q * pair.origin),
            )
        return out

    def apply(self, pair: Pair, params: dict[str, Any]) -> Pair:
        sim, load = dict(pair.simulated), dict(pair.load_s)
        for k, value in params.items():
            if k.startswith("cycle:"):
                if k in load:
                    load[k] = load[k] + value * np.exp(1j * pair.origin)
            elif k in sim:
                af, ab = value
                q = pair.orders[k]
                f, b = sim[k]
                sim[k] = (
                    f + af * np.exp(1j * q * pair.origin),
                    b + ab * np.exp(-1j * q * pair.origin),
                )
        return pair.with_simulated(sim, load)

    def describe(self, params: dict[str, Any]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, value in params.items():
            if k.startswith("cycle:"):
                out[k] = {"kgamma_1p": abs(value), "phase_rad": float(np.angle(value))}
            else:
                af, ab = value
                out[k] = {
                    "forward_m": abs(af),
                    "forward_phase_rad": float(np.angle(af)),
                    "backward_m": abs(ab),
                    "backward_phase_rad": float(np.angle(ab)),
                }
        return out


def _mode(f: np.ndarray, fn: float, zeta: float) -> np.ndarray:
    """One structural mode's response at signed frequencies f (1 at 0 Hz)."""
    r = f / fn
    return 1.0 / (1.0 - r * r + 2j * zeta * r)


def _shaft_arrays(pair: Pair, keys: list[str], with_moments: bool) -> tuple[np.ndarray, ...]:
    """Measured, simulated, moments and signed frequencies of the keys' F and B parts."""
    m, s, mo, f, w = [], [], [], [], []
    for k in keys:
        size = max(
            abs(pair.measured[k][0]) ** 2 + abs(pair.measured[k][1]) ** 2,
            abs(pair.simulated[k][0]) ** 2 + abs(pair.simulated[k][1]) ** 2,
            1e-30,
        )
        for part, sign in ((0, 1.0), (1, -1.0)):
            m.append(pair.measured[k][part])
            s.append(pair.simulated[k][part])
            mo.append(pair.moments[k][part] if with_moments else 0j)
            f.append(sign * pair.frequencies[k])
            w.append(1.0 / math.sqrt(size))  # relative weighting, as the gap is scored
    return tuple(np.asarray(v) for v in (m, s, mo, f, w))


class StructuralFlexibility(Effect):
    """Shaft and carrier compliance: sun motion c·H(f)·M from the simulated moments.

    One compliance c (complex, m per N·m) through one structural mode
    H(f) = 1 / (1 − (f/f_n)² + 2iζ f/f_n), for every shaft harmonic of the
    simulated main-shaft moment M. A model that under-predicts existing
    components gets a gain; a rigid model gets all the moment-driven motion.
    """

    name = "structural_flexibility"
    description = "main-shaft and carrier compliance turning bending moments into sun motion"

    def keys(self, pair: Pair) -> list[str]:
        return [k for k in pair.measured if _shaft_order(k) is not None and k in pair.moments]

    def _c(
        self,
        m: np.ndarray,
        s: np.ndarray,
        mo: np.ndarray,
        f: np.ndarray,
        w: np.ndarray,
        fn: float,
        zeta: float,
    ) -> complex:
        basis = mo * _mode(f, fn, zeta) * w
        den = float(np.sum(np.abs(basis) ** 2))
        return complex(np.sum(np.conj(basis) * (m - s) * w) / den) if den > 0 else 0j

    def fit(self, pair: Pair) -> dict[str, Any]:
        keys = self.keys(pair)
        if not keys:
            return {"c": 0j, "fn": 1.0, "zeta": 1.0}
        m, s, mo, f, w = _shaft_arrays(pair, keys, True)

        def resid(x: np.ndarray) -> np.ndarray:
            fn, zeta = math.exp(x[0]), x[1]
            c = self._c(m, s, mo, f, w, fn, zeta)
            r = (m - s - c * mo * _mode(f, fn, zeta)) * w
            return np.concatenate([r.real, r.imag])

        fmax = float(np.max(np.abs(f)))
        best: Any = None
        for fn0 in (0.5 * fmax, fmax, 2 * fmax, 10 * fmax):
            for z0 in (0.1, 0.5):
                out = optimize.least_squares(
                    resid, [math.log(fn0), z0], bounds=([-10, 0.01], [10, 2.0])
                )
                if best is None or out.cost < best.cost:
                    best = out
        fn, zeta = math.exp(best.x[0]), float(best.x[1])
        return {"c": self._c(m, s, mo, f, w, fn, zeta), "fn": fn, "zeta": zeta}

    def apply(self, pair: Pair, params: dict[str, Any]) -> Pair:
        sim = dict(pair.simulated)
        for k in self.keys(pair):
            f, b = sim[k]
            mf, mb = pair.moments[k]
            hz = pair.frequencies[k]
            hf = _mode(np.array([hz, -hz]), params["fn"], params["zeta"])
            sim[k] = (f + params["c"] * hf[0] * mf, b + params["c"] * hf[1] * mb)
        return pair.with_simulated(sim, pair.load_s)

    def describe(self, params: dict[str, Any]) -> dict[str, Any]:
        c = params["c"]
        return {
            "compliance_m_per_Nm": abs(c),
            "phase_rad": float(np.angle(c)),
            "mode_hz": params["fn"],
            "damping_ratio": params["zeta"],
        }


class InsufficientDamping(Effect):
    """The model's structural mode is under-damped.

    Its shaft harmonics from 2p up (moment-driven, the even ones of shaft
    misalignment among them) are off by the ratio of two responses of one
    mode, H(f; f_n, ζ_true) / H(f; f_n, ζ_model): the model's 4p and 6p
    stand out, and 2p is slightly over-predicted.
    """

    name = "insufficient_damping"
    description = "model shows even harmonics (4p, 6p) the measurement lacks: too little damping"

    def keys(self, pair: Pair) -> list[str]:
        return [k for k in pair.measured if (_shaft_order(k) or 0) >= 2]

    def fit(self, pair: Pair) -> dict[str, Any]:
        keys = self.keys(pair)
        if not keys:
            return {"fn": 1.0, "zeta_model": 1.0, "zeta_true": 1.0}
        m, s, _, f, w = _shaft_arrays(pair, keys, False)

        def resid(x: np.ndarray) -> np.ndarray:
            fn = math.exp(x[0])
            ratio = _mode(f, fn, x[2]) / _mode(f, fn, x[1])
            r = (m - s * ratio) * w
            return np.concatenate([r.real, r.imag])

        fmax = float(np.max(np.abs(f)))
        best: Any = None
        for fn0 in (0.7 * fmax, 1.2 * fmax, 3 * fmax):
            out = optimize.least_squares(
                resid, [math.log(fn0), 0.1, 0.5], bounds=([-10, 0.005, 0.005], [10, 2.0, 2.0])
            )
            if best is None or out.cost < best.cost:
                best = out
        return {
            "fn": math.exp(best.x[0]),
            "zeta_model": float(best.x[1]),
            "zeta_true": float(best.x[2]),
        }

    def apply(self, pair: Pair, params: dict[str, Any]) -> Pair:
        sim = dict(pair.simulated)
        for k in self.keys(pair):
            hz = pair.frequencies[k]
            fs = np.array([hz, -hz])
            ratio = _mode(fs, params["fn"], params["zeta_true"]) / _mode(
                fs, params["fn"], params["zeta_model"]
            )
            f, b = sim[k]
            sim[k] = (f * ratio[0], b * ratio[1])
        return pair.with_simulated(sim, pair.load_s)


class LoadShareOffset(Effect):
    """A load-share effect: constant shifts of some load-share quantities."""

    domain = "loadshare"

    def __init__(self, name: str, description: str, prefix: str) -> None:
        self.name, self.description, self.prefix = name, description, prefix

    def keys(self, pair: Pair) -> list[str]:
        return [k for k in pair.load_m if k.startswith(self.prefix) and k in pair.load_s]

    def fit(self, pair: Pair) -> dict[str, Any]:
        return {k: pair.load_m[k] - pair.load_s[k] for k in self.keys(pair)}

    def apply(self, pair: Pair, params: dict[str, Any]) -> Pair:
        load = dict(pair.load_s)
        for k, d in params.items():
            if k in load:
                load[k] = load[k] + d
        return pair.with_simulated(pair.simulated, load)

    def describe(self, params: dict[str, Any]) -> dict[str, Any]:
        return {k: float(np.real(v)) for k, v in params.items()}


EFFECTS: list[Effect] = [
    ShaftLockedError(
        "carrier_runout",
        "carrier axis eccentric to the ring (1p, its mesh sidebands and 1p load-share cycle)",
        ("carrier_1p", "mesh_sideband"),
        cycles=True,
    ),
    ShaftLockedError(
        "gear_coupling_misalignment",
        "gear coupling's residual moment (2p and even harmonics)",
        ("main_shaft_2p", "main_shaft_4p", "main_shaft_6p"),
    ),
    ShaftLockedError("planet_runout", "planet gear runout (planet spin)", ("planet_runout",)),
    ShaftLockedError("sun_spline_coupling", "sun spline coupling reaction (2x sun)", ("sun_2p",)),
    ShaftLockedError(
        "mesh_variation", "tooth-mesh variation and sidebands", ("mesh", "mesh_sideband")
    ),
    StructuralFlexibility(),
    InsufficientDamping(),
    LoadShareOffset(
        "planet_position_error", "planet pinhole position error (Kγ offsets)", "kgamma:"
    ),
    LoadShareOffset("row_load_asymmetry", "upwind/downwind row load split", "row_ratio"),
]


def relative_gap(pair: Pair) -> dict[str, float]:
    """Each component's squared gap relative to its own size (1 = a wholly missing line).

    Orbit: (|ΔF|² + |ΔB|² − 4·SE²) / max(|m|², |s|²), the noise's expected
    share taken off; components within 5 SE of zero in both runs are noise and
    left out. Load share: the difference over the larger departure from equal
    sharing (Kγ, row ratio: from 1; a 1p cycle: from 0), floored at 0.01
    (0.005 for cycles).
    """
    out: dict[str, float] = {}
    se2 = pair.se**2
    for k in pair.measured:
        (fm, bm), (fs, bs) = pair.measured[k], pair.simulated[k]
        size = max(abs(fm) ** 2 + abs(bm) ** 2, abs(fs) ** 2 + abs(bs) ** 2)
        if size < 50.0 * se2:  # |amplitude| < 5 SE in both whirls together
            continue
        num = abs(fm - fs) ** 2 + abs(bm - bs) ** 2
        out[k] = max(num - 4.0 * se2, 0.0) / size
    for k, m in pair.load_m.items():
        if k not in pair.load_s:
            continue
        s = pair.load_s[k]
        if k.startswith("cycle:"):
            den = max(abs(m), abs(s), 0.005)
        else:
            den = max(abs(m - 1.0), abs(s - 1.0), 0.01)
        out[k] = abs(m - s) ** 2 / den**2
    return out


def orbit_gap(pair: Pair) -> float:
    """RMS orbit difference of the deterministic components, m."""
    return math.sqrt(
        sum(
            abs(pair.measured[k][0] - pair.simulated[k][0]) ** 2
            + abs(pair.measured[k][1] - pair.simulated[k][1]) ** 2
            for k in pair.measured
        )
    )
