"""Independent generator of multi-run test data for ``orbitsr laws`` (second generator).

Written from ``run-format.md`` (format version 1), ``grc-facts.md`` and the seed paper only.
It imports nothing from orbitsr and shares no code with the other generators, so a check of
``orbitsr laws`` on these files does not rest on orbitsr's own assumptions.

Each *case* is one known law: how the amplitude of one target sun-orbit component depends on
the operating point. ``make_runs`` writes one run file per operating point plus
``truth.json`` with the law, its parameters, each run's operating point and the exact true
phasors of every line in every run.

Conventions (this generator's own; every one is written into ``truth.json``)
---------------------------------------------------------------------------
Operating point
    ``F`` = root attribute ``non_torque_load_kN`` (kN, written exactly);
    ``T`` = main-shaft torque in kN·m, the mean of the written ``/loads/torque`` samples
    after unit conversion; ``n`` = carrier speed in rpm, the mean of the written
    ``/speed/main_shaft`` samples after unit conversion. The law is evaluated at these
    *written* means (not at the nominal set points), so the truth matches what a reader
    measures from the file.
Orbit
    ``w(t) = z(t) + i·y(t)`` in µm in the probe frame. The probes are on the carrier and the
    file says so explicitly (``/sun`` attribute ``frame = "carrier"``). ``/sun/z`` holds
    Re(w), ``/sun/y`` holds Im(w), converted to the run's displacement unit.
Lines
    A line of order ``q`` (with respect to the carrier angle) is
    ``Fq·exp(+i·q·θ_C) + Bq·exp(−i·q·θ_C)``: ``Fq`` is the forward-whirl phasor, ``Bq`` the
    backward one, both complex µm and referred to t = 0 (θ_C = 0). Five components, GRC
    tooth counts R = 99 (ring), P = 39 (planet), S = 21 (sun), 3 planets:
    ``carrier_1p`` q = 1; ``main_shaft_2p`` q = 2; ``planet_runout`` q = R/P;
    ``sun_2p`` q = 2·(1 + R/S); ``mesh`` q = R.
Carrier angle
    θ_C is the integral from t = 0, starting at 0, of the *written* carrier speed (converted
    to rad/s), by the trapezoidal rule on the written samples (run-format.md: "the
    kinematic angle of a shaft is the integral of its speed from t = 0, starting at 0").
    The speed carries a ripple of this generator's own form (below), so a reader that
    assumes constant speed will smear the high orders.
Target
    The target phasor of a run is ``expr(F, T, n)·exp(i·φ0)`` with one phase φ0 per case
    (drawn from the seed). Its amplitude is ``|expr|``. For every case but ``sign_change``
    ``expr`` is positive at every default point; in ``sign_change`` ``expr`` is a signed
    coefficient that passes through zero between runs, so the phasor flips by π (its
    amplitude is V-shaped in F, but with a phase jump, unlike ``abs_F``).
Non-targets
    All other nine lines (the other whirl of the target component included) are present
    with constant phasors over the runs of a case (sizes in ``BASELINE_UM``, phases from the
    seed), so the tool must tell the varying component from the constant ones. A constant
    static offset of the sun (``OFFSET_UM``) is added as well.
Noise
    Independent resonant AR(2) noise on each axis (complex poles r·exp(±iω0), r in
    [0.85, 0.95], resonance 1–8 Hz, per-run stationary standard deviation 0.3–0.8 µm, each
    drawn per run): x_k = a1·x_{k−1} + a2·x_{k−2} + e_k with a1 = 2r·cos ω0, a2 = −r².
    It is started in its stationary state (a burn-in is discarded). Its two-sided spectrum
    e_std²/|1 − a1·exp(−iω) − a2·exp(−2iω)|² per sample is what the tests' tolerances use.
Speed ripple
    n(t) = n0·(1 + 0.003·sin(3·ω_c·t + ψ1) + 0.004·sin(2π·t/47 s + ψ2)): a 3-per-revolution
    drive ripple plus a slow 47 s wander (0.7 % at most, under the 1 % the brief allows).
    The torque carries the same 3p ripple (0.4 %) plus 0.2 % white measurement noise.
Units and storage
    Varied over the runs as run-format.md allows: displacement m / um / mm, speed rpm /
    rad/s / Hz, torque N·m / kN·m, strings as variable-length UTF-8 or fixed-length bytes,
    ``/time`` and ``/speed/sun`` present in some runs, sample rate 100 Hz or (every fourth
    run) 200 Hz, ``/sun`` samples float64 or (every fifth run) float32. A default (SI or rpm)
    unit is written without a ``units`` attribute.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

RING, PLANET, SUN, N_PLANETS = 99, 39, 21, 3
PRESSURE_ANGLE_DEG = 20.0

ORDERS: dict[str, float] = {
    "carrier_1p": 1.0,
    "main_shaft_2p": 2.0,
    "planet_runout": RING / PLANET,
    "sun_2p": 2.0 * (1.0 + RING / SUN),
    "mesh": float(RING),
}

#: Sizes (µm) of the lines that do not follow the law: (forward, backward).
BASELINE_UM: dict[str, tuple[float, float]] = {
    "carrier_1p": (9.0, 2.5),
    "main_shaft_2p": (4.0, 1.5),
    "planet_runout": (2.0, 0.8),
    "sun_2p": (2.5, 1.0),
    "mesh": (0.9, 0.5),
}

#: Static offset of the sun in the probe frame, z + i·y (µm).
OFFSET_UM = complex(14.0, -6.0)

NOISE_STD_RANGE_UM = (0.3, 0.8)
NOISE_RADIUS_RANGE = (0.85, 0.95)
NOISE_RESONANCE_RANGE_HZ = (1.0, 8.0)
RIPPLE_3P = 0.003
RIPPLE_WANDER = 0.004
WANDER_PERIOD_S = 47.0
TORQUE_RIPPLE = 0.004
TORQUE_NOISE = 0.002

_DISP_UNITS = ("m", "um", "mm")  # m is the default: written without an attribute
_DISP_PER_UM = {"m": 1e-6, "um": 1.0, "mm": 1e-3}
_SPEED_UNITS = ("rpm", "rad/s", "Hz")  # rpm is the default
_SPEED_PER_RPM = {"rpm": 1.0, "rad/s": 2.0 * math.pi / 60.0, "Hz": 1.0 / 60.0}
_TORQUE_UNITS = ("N·m", "kN·m")  # N·m is the default
_TORQUE_PER_KNM = {"N·m": 1000.0, "kN·m": 1.0}
_DEFAULT_UNITS = {"m", "rpm", "N·m"}


@dataclass(frozen=True)
class Law:
    """A known law of one target component's amplitude against the operating point.

    Parameters
    ----------
    component : str
        orbitsr label of the target component (a key of ``ORDERS``).
    whirl : str
        ``"forward"`` or ``"backward"``: which phasor of the line follows the law.
    template : str
        The law with named parameters (Python/sympy syntax, ``Abs`` for |·|).
    params : dict of str to float
        True parameter values.
    variables : tuple of str
        Operating variables the law depends on (subset of ``F``, ``T``, ``n``).
    ranges : dict of str to tuple of float
        Ranges of the default operating points: ``F`` (kN), ``T`` (kN·m), ``n`` (rpm).
    signed : bool
        True when ``expr`` changes sign over the runs (the phasor flips by π).
    description : str
        One line for people.
    expr : str
        ``template`` with the parameter values substituted: a sympy-parsable string in
        ``F``, ``T`` and ``n`` giving the amplitude in µm (its absolute value if ``signed``).
    """

    component: str
    whirl: str
    template: str
    params: dict[str, float]
    variables: tuple[str, ...]
    ranges: dict[str, tuple[float, float]]
    signed: bool = False
    description: str = ""
    expr: str = field(init=False)

    def __post_init__(self) -> None:
        if self.component not in ORDERS:
            raise ValueError(f"component {self.component!r} is not one of {sorted(ORDERS)}")
        if self.whirl not in ("forward", "backward"):
            raise ValueError(f"whirl must be 'forward' or 'backward', got {self.whirl!r}")
        expr = self.template
        for name, value in self.params.items():
            text = f"({value!r})" if value < 0 else repr(value)
            expr = re.sub(rf"\b{name}\b", text, expr)
        object.__setattr__(self, "expr", expr)

    @property
    def order(self) -> float:
        """Order of the target line with respect to the carrier angle."""
        return ORDERS[self.component]

    def value(self, F: float, T: float, n: float) -> float:
        """Signed law value in µm at one operating point (kN, kN·m, rpm)."""
        # The templates are this module's own constants, never user input.
        scope = {"Abs": abs, "F": F, "T": T, "n": n, **self.params}
        return float(eval(self.template, {"__builtins__": {}}, scope))

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready description of the law."""
        return {
            "component": self.component,
            "whirl": self.whirl,
            "order": self.order,
            "expr": self.expr,
            "template": self.template,
            "params": dict(self.params),
            "variables": list(self.variables),
            "signed": self.signed,
            "description": self.description,
        }


_F_WIDE = (-250.0, 250.0)
_T_WIDE = (60.0, 360.0)
_N_NARROW = (19.5, 22.1)

LAWS: dict[str, Law] = {
    "constant": Law(
        "carrier_1p",
        "forward",
        "a",
        {"a": 11.0},
        (),
        {"F": _F_WIDE, "T": _T_WIDE, "n": _N_NARROW},
        description="carrier runout, independent of the operating point (nothing varies)",
    ),
    "linear_F": Law(
        "main_shaft_2p",
        "forward",
        "a + b*F",
        {"a": 4.0, "b": 0.012},
        ("F",),
        {"F": _F_WIDE, "T": _T_WIDE, "n": _N_NARROW},
        description="2p main shaft grows linearly with non-torque load, with an intercept",
    ),
    "abs_F": Law(
        "main_shaft_2p",
        "backward",
        "a + b*Abs(F)",
        {"a": 1.2, "b": 0.016},
        ("F",),
        {"F": _F_WIDE, "T": _T_WIDE, "n": _N_NARROW},
        description="V-shaped in non-torque load (coupling misalignment either way)",
    ),
    "power_T": Law(
        "sun_2p",
        "forward",
        "a*T**p",
        {"a": 0.12, "p": 0.7},
        ("T",),
        {"F": _F_WIDE, "T": _T_WIDE, "n": _N_NARROW},
        description="sun 2p grows as torque to the power 0.7",
    ),
    "saturating_T": Law(
        "planet_runout",
        "forward",
        "a*T/(T + b)",
        {"a": 8.0, "b": 100.0},
        ("T",),
        {"F": _F_WIDE, "T": (30.0, 360.0), "n": _N_NARROW},
        description="planet runout response saturates with torque",
    ),
    "two_var": Law(
        "carrier_1p",
        "backward",
        "a + b*F + c*T",
        {"a": 3.0, "b": 0.008, "c": 0.015},
        ("F", "T"),
        {"F": _F_WIDE, "T": _T_WIDE, "n": _N_NARROW},
        description="backward 1p linear in both non-torque load and torque",
    ),
    "speed_sq": Law(
        "mesh",
        "forward",
        "a*n**2",
        {"a": 0.006},
        ("n",),
        {"F": _F_WIDE, "T": _T_WIDE, "n": (12.0, 24.0)},
        description="mesh-frequency response grows with the square of the speed",
    ),
    "sign_change": Law(
        "sun_2p",
        "backward",
        "a + b*F",
        {"a": -0.8, "b": 0.014},
        ("F",),
        {"F": _F_WIDE, "T": _T_WIDE, "n": _N_NARROW},
        signed=True,
        description="signed coefficient through zero at F = 57.1 kN: the phasor flips by π",
    ),
    "inverse_n": Law(
        "planet_runout",
        "backward",
        "a + b/n",
        {"a": 0.5, "b": 40.0},
        ("n",),
        {"F": _F_WIDE, "T": _T_WIDE, "n": (12.0, 24.0)},
        description="backward planet-runout line falls as 1/speed toward a floor",
    ),
}

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0  # 0.618...
_PLASTIC = 0.7548776662466927  # 1/ρ, ρ the plastic number: a second low-discrepancy step


def default_points(case: str, n_runs: int) -> list[dict[str, float]]:
    """Nominal operating points of a case: a low-discrepancy design over its ranges.

    ``F`` steps evenly over its range; ``T`` and ``n`` follow golden-ratio and plastic-number
    sequences, so the three are far from collinear for any run count (the design a
    two-variable law needs) and ``F`` has runs on both sides of zero.

    Parameters
    ----------
    case : str
        A key of ``LAWS``.
    n_runs : int
        Number of operating points, at least 2.

    Returns
    -------
    list of dict
        ``{"F": kN, "T": kN·m, "n": rpm}`` per run (nominal set points).
    """
    law = _law(case)
    if n_runs < 2:
        raise ValueError(f"n_runs must be at least 2, got {n_runs}")
    f0, f1 = law.ranges["F"]
    t0, t1 = law.ranges["T"]
    n0, n1 = law.ranges["n"]
    points = []
    for i in range(n_runs):
        u = i / (n_runs - 1)
        v = (0.5 + i * _GOLDEN) % 1.0
        s = (0.2 + i * _PLASTIC) % 1.0
        points.append({"F": f0 + u * (f1 - f0), "T": t0 + v * (t1 - t0), "n": n0 + s * (n1 - n0)})
    return points


def _law(case: str) -> Law:
    if case not in LAWS:
        raise KeyError(f"unknown case {case!r}; cases are {', '.join(LAWS)}")
    return LAWS[case]


def _ar2_coefficients(radius: float, resonance_hz: float, fs: float) -> tuple[float, float]:
    w0 = 2.0 * math.pi * resonance_hz / fs
    return 2.0 * radius * math.cos(w0), -radius * radius


def ar2_variance_ratio(a1: float, a2: float) -> float:
    """Stationary variance of an AR(2) process per unit innovation variance."""
    return (1.0 - a2) / ((1.0 + a2) * ((1.0 - a2) ** 2 - a1 * a1))


def _ar2_complex(n: int, a1: float, a2: float, e_std: float, rng: np.random.Generator):
    """Two independent real AR(2) series packed as one complex series (z + i·y)."""
    burn = 600
    e = rng.normal(0.0, e_std, size=(n + burn, 2))
    ec = (e[:, 0] + 1j * e[:, 1]).tolist()
    out = [0j] * (n + burn)
    x1 = x2 = 0j
    for k, ek in enumerate(ec):
        x = a1 * x1 + a2 * x2 + ek
        out[k] = x
        x2, x1 = x1, x
    return np.asarray(out[burn:], dtype=complex)


def _case_rng(case: str, seed: int) -> np.random.SeedSequence:
    return np.random.SeedSequence([int(seed), zlib.crc32(case.encode())])


def _phase(rng: np.random.Generator) -> complex:
    return complex(np.exp(1j * rng.uniform(-math.pi, math.pi)))


def _string_attr(attrs: Any, name: str, value: str, fixed: bool) -> None:
    import h5py

    if fixed and value.isascii():
        attrs[name] = np.bytes_(value)
    else:
        attrs.create(name, value, dtype=h5py.string_dtype("utf-8"))


def _write_series(group: Any, name: str, data: np.ndarray, unit: str, fixed: bool) -> None:
    ds = group.create_dataset(name, data=data)
    if unit not in _DEFAULT_UNITS:
        _string_attr(ds.attrs, "units", unit, fixed)


def _cumtrapz(y: np.ndarray, dt: float) -> np.ndarray:
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * dt)
    return out


def make_runs(
    case: str, folder: str | Path, n_runs: int = 8, seconds: float = 120.0, seed: int = 0
) -> list[Path]:
    """Write one run file per operating point of ``case`` and ``folder/truth.json``.

    Parameters
    ----------
    case : str
        A key of ``LAWS``.
    folder : str or Path
        Output folder (created). Files are ``run_00.h5``, ``run_01.h5``, … and
        ``truth.json``.
    n_runs : int
        Number of runs (operating points), at least 2.
    seconds : float
        Length of each run.
    seed : int
        Seeds every random draw; equal seeds give equal files.

    Returns
    -------
    list of Path
        The run files, in operating-point order.
    """
    import h5py

    law = _law(case)
    if seconds <= 0:
        raise ValueError(f"seconds must be positive, got {seconds}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    points = default_points(case, n_runs)
    children = _case_rng(case, seed).spawn(n_runs + 1)
    case_rng = np.random.default_rng(children[0])

    # Constant phasors of the case (µm); the target's entry is replaced per run.
    baseline: dict[str, dict[str, complex]] = {}
    for comp, (fwd, bwd) in BASELINE_UM.items():
        baseline[comp] = {"forward": fwd * _phase(case_rng), "backward": bwd * _phase(case_rng)}
    target_dir = _phase(case_rng)

    paths: list[Path] = []
    runs_truth: list[dict[str, Any]] = []
    for i, point in enumerate(points):
        rng = np.random.default_rng(children[i + 1])
        fs = 200.0 if i % 4 == 3 else 100.0
        n = round(seconds * fs)
        if n < 2:
            raise ValueError(f"{seconds} s at {fs} Hz gives fewer than 2 samples")
        t = np.arange(n) / fs
        dt = 1.0 / fs
        disp_unit = _DISP_UNITS[i % 3]
        speed_unit = _SPEED_UNITS[(i + i // 3 + 1) % 3]  # not locked to disp_unit
        torque_unit = _TORQUE_UNITS[i % 2]
        fixed = i % 2 == 1

        # Speed: nominal set point with a 3p ripple and a slow wander, in the run's unit.
        wc = point["n"] * 2.0 * math.pi / 60.0
        psi1, psi2, psi3 = rng.uniform(0.0, 2.0 * math.pi, size=3)
        ripple3 = np.sin(3.0 * wc * t + psi1)
        rpm = point["n"] * (
            1.0
            + RIPPLE_3P * ripple3
            + RIPPLE_WANDER * np.sin(2 * math.pi * t / WANDER_PERIOD_S + psi2)
        )
        speed_written = rpm * _SPEED_PER_RPM[speed_unit]
        rpm_read = speed_written / _SPEED_PER_RPM[speed_unit]
        theta = _cumtrapz(rpm_read * (2.0 * math.pi / 60.0), dt)
        n_mean = float(np.mean(rpm_read))

        torque_knm = point["T"] * (
            1.0 + TORQUE_RIPPLE * np.sin(3.0 * wc * t + psi3) + TORQUE_NOISE * rng.normal(size=n)
        )
        torque_written = torque_knm * _TORQUE_PER_KNM[torque_unit]
        t_mean = float(np.mean(torque_written / _TORQUE_PER_KNM[torque_unit]))
        f_load = float(point["F"])

        signed = law.value(f_load, t_mean, n_mean)
        phasors = {c: dict(v) for c, v in baseline.items()}
        phasors[law.component][law.whirl] = signed * target_dir

        w = np.full(n, OFFSET_UM, dtype=complex)
        for comp, pair in phasors.items():
            q = ORDERS[comp]
            w += pair["forward"] * np.exp(1j * q * theta) + pair["backward"] * np.exp(
                -1j * q * theta
            )

        radius = rng.uniform(*NOISE_RADIUS_RANGE)
        f_res = rng.uniform(*NOISE_RESONANCE_RANGE_HZ)
        std = rng.uniform(*NOISE_STD_RANGE_UM)
        a1, a2 = _ar2_coefficients(radius, f_res, fs)
        e_std = std / math.sqrt(ar2_variance_ratio(a1, a2))
        w += _ar2_complex(n, a1, a2, e_std, rng)

        sun_dtype = np.float32 if i % 5 == 4 else np.float64
        scale = _DISP_PER_UM[disp_unit]
        path = folder / f"run_{i:02d}.h5"
        with h5py.File(path, "w") as h:
            _string_attr(h.attrs, "format", "orbitsr-run", fixed)
            h.attrs["format_version"] = np.int64(1)
            h.attrs["sample_rate_hz"] = float(fs)
            _string_attr(h.attrs, "source", "synthetic", fixed)
            label = f"lawgen2 {case}: F {f_load:+.1f} kN, T {point['T']:.1f} kN·m"
            _string_attr(h.attrs, "test_case", label, fixed)
            h.attrs["non_torque_load_kN"] = f_load
            _string_attr(h.attrs, "description", f"lawgen2 case {case}, run {i}", fixed)
            gb = h.create_group("gearbox")
            gb.attrs["ring_teeth"] = np.int64(RING)
            gb.attrs["planet_teeth"] = np.int64(PLANET)
            gb.attrs["sun_teeth"] = np.int64(SUN)
            gb.attrs["n_planets"] = np.int64(N_PLANETS)
            gb.attrs["pressure_angle_deg"] = PRESSURE_ANGLE_DEG
            if i % 4 == 0:
                gb.attrs["planet_angles_deg"] = np.array([0.0, 120.0, 240.0])
                gb.attrs["planet_names"] = np.array([b"A", b"B", b"C"])
            sun = h.create_group("sun")
            _string_attr(sun.attrs, "frame", "carrier", fixed)
            _write_series(sun, "y", (w.imag * scale).astype(sun_dtype), disp_unit, fixed)
            _write_series(sun, "z", (w.real * scale).astype(sun_dtype), disp_unit, fixed)
            sp = h.create_group("speed")
            _write_series(sp, "main_shaft", speed_written, speed_unit, fixed)
            if i % 3 == 1:
                _write_series(sp, "sun", speed_written * (1.0 + RING / SUN), speed_unit, fixed)
            if i % 2 == 0:
                h.create_dataset("time", data=t)
            loads = h.create_group("loads")
            _write_series(loads, "torque", torque_written, torque_unit, fixed)
        paths.append(path)
        runs_truth.append(
            {
                "file": path.name,
                "nominal": dict(point),
                "operating_point": {"F": f_load, "T": t_mean, "n": n_mean},
                "target_signed_um": signed,
                "target_amplitude_um": abs(signed),
                "phasors_um": {
                    c: {
                        "order": ORDERS[c],
                        "forward": [pair["forward"].real, pair["forward"].imag],
                        "backward": [pair["backward"].real, pair["backward"].imag],
                    }
                    for c, pair in phasors.items()
                },
                "offset_um": [OFFSET_UM.real, OFFSET_UM.imag],
                "noise": {
                    "model": "AR(2) per axis, independent",
                    "a1": a1,
                    "a2": a2,
                    "innovation_std_um": e_std,
                    "std_um": std,
                    "radius": radius,
                    "resonance_hz": f_res,
                },
                "sample_rate_hz": fs,
                "n_samples": n,
                "units": {"sun": disp_unit, "speed": speed_unit, "torque": torque_unit},
                "sun_dtype": np.dtype(sun_dtype).name,
            }
        )

    truth = {
        "generator": "tests/independent/lawgen2.py",
        "case": case,
        "seed": seed,
        "seconds": seconds,
        "law": law.as_dict(),
        "target_direction": [target_dir.real, target_dir.imag],
        "conventions": {
            "orbit": "w = z + i*y in um, probe frame, probes on the carrier (/sun frame=carrier)",
            "line": "F*exp(+i*q*theta_C) + B*exp(-i*q*theta_C); forward F, backward B, at t=0",
            "theta_C": "trapezoidal integral of the written carrier speed (rad/s), 0 at t=0",
            "target": "phasor = expr(F,T,n) * target_direction; amplitude = |expr|",
            "operating_point": "F root attr (kN); T mean torque (kN*m); n mean speed (rpm)",
        },
        "runs": runs_truth,
    }
    (folder / "truth.json").write_text(json.dumps(truth, indent=1, ensure_ascii=False) + "\n")
    return paths


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python tests/independent/lawgen2.py CASE --out DIR``."""
    parser = argparse.ArgumentParser(
        description="Write multi-run files of a known amplitude law for `orbitsr laws`."
    )
    parser.add_argument("case", help=f"one of: {', '.join(LAWS)}, or 'all' (one folder each)")
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    parser.add_argument("--runs", type=int, default=8, help="number of runs (default 8)")
    parser.add_argument("--seconds", type=float, default=120.0, help="seconds per run")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    args = parser.parse_args(argv)
    cases = list(LAWS) if args.case == "all" else [args.case]
    for case in cases:
        if case not in LAWS:
            print(f"Error: unknown case {case!r}; cases are {', '.join(LAWS)}", file=sys.stderr)
            return 2
    try:
        for case in cases:
            out = args.out / case if args.case == "all" else args.out
            start = time.perf_counter()
            paths = make_runs(case, out, args.runs, args.seconds, args.seed)
            took = time.perf_counter() - start
            law = LAWS[case]
            print(
                f"{case}: {law.component} {law.whirl} = {law.expr} µm; "
                f"{len(paths)} runs in {out} ({took:.2f} s)"
            )
    except ValueError as exc:
        print(f"Error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
