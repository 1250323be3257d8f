"""Independent generator of multi-run test data for ``orbitsr laws``.

Each case of :data:`LAWS` is a known law of how the sun-orbit components of the GRC
planetary stage depend on the operating point: the vertical non-torque load
``non_torque_load_kN`` (F, kN), the main-shaft torque ``torque_kNm`` (T, kN*m) and the
carrier speed ``speed_rpm`` (n, rpm). :func:`make_runs` writes one run file per operating
point, straight with h5py from the run-file contract (``shared/run-format.md``) and the
GRC facts (``shared/grc-facts.md``); it imports nothing from orbitsr, so a law found in
its files does not share orbitsr's simulator's assumptions.

Conventions
-----------
* The contract fixes the phase origin: "t = 0 at the first sample. Where the speed
  varies, the kinematic angle of a shaft is the integral of its speed from t = 0,
  starting at 0." Every run therefore starts at carrier angle 0; ``theta_C`` is the
  trapezoidal integral of the written ``/speed/main_shaft`` samples, and every phasor is
  referred to it, so phasors of different runs are directly comparable.
* The contract leaves the whirl convention to the reader; orbitsr's documentation
  (``docs/kinematics.md``, ``docs/discover.md``) and ``phasorgen.py`` use the complex
  orbit ``w = z + i*y`` in the carrier (probe) frame, angles from +Z towards +Y, and a
  line of order ``q`` as ``F*exp(+i*q*theta_C) + B*exp(-i*q*theta_C)``: ``F`` forward
  and ``B`` backward whirl (m), at t = 0. So ``z = Re w`` and ``y = Im w``. The probes
  are on the carrier (the contract's default ``/sun`` frame ``carrier``, written
  explicitly).
* Orders (relative to ``theta_C``): ``dc`` 0, ``carrier_1p`` 1, ``main_shaft_2p`` 2,
  ``planet_runout`` R/P (planet spin seen from the carrier), ``sun_2p`` 2*(1 + R/S)
  (twice the absolute sun speed, the contract's stage ratio, as orbitsr's library
  labels it). GRC: R = 99, P = 39, S = 21, 3 planets, 20 deg (``grc-facts.md``).
* Each law has one *target* component whose phasor follows the law in one whirl
  direction only (the other is 0), so its law is both that whirl's amplitude and the
  whirl magnitude ``sqrt(|F|**2 + |B|**2)``. The other components are constant.
* Noise: AR(1) per probe, independent, ``x[k] = rho*x[k-1] + sqrt(1 - rho**2)*sd*e[k]``
  with ``rho = 0.8`` and stationary ``sd = noise_um`` (coloured, not white).
* Speed: ``n*(1 + 0.0015*sin(2*pi*0.031*t + p1) + 0.0005*sin(2*pi*0.17*t + p2))``
  (within +-0.2 %) plus 0.01 % white reading noise, in rpm. Torque: the run's mean plus
  0.5 % white noise, in N*m (even runs) or kN*m (odd runs). Odd runs store the sun
  probes in ``um``, even runs in ``m``; the truth file says which.
"""

from __future__ import annotations

import argparse
import json
import math
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

RING, PLANET, SUN, N_PLANETS = 99, 39, 21, 3
PRESSURE_ANGLE_DEG = 20.0
RPM_RATED = 22.1  # grc-facts.md
T_RATED_KNM = 325.0  # 750 kW at 22.1 rpm (grc-facts.md)
UM = 1e-6
RHO = 0.8  # AR(1) coefficient of the probe noise
VARIABLES: tuple[str, ...] = ("non_torque_load_kN", "torque_kNm", "speed_rpm")
DEFAULT_OP: dict[str, float] = {
    "non_torque_load_kN": 0.0,
    "torque_kNm": T_RATED_KNM,
    "speed_rpm": RPM_RATED,
}
ORDERS: dict[str, float] = {
    "dc": 0.0,
    "carrier_1p": 1.0,
    "main_shaft_2p": 2.0,
    "planet_runout": RING / PLANET,
    "sun_2p": 2.0 * (1.0 + RING / SUN),
}

Phasor = Callable[[float, float, float], tuple[complex, complex]]


def _const(fwd: complex, bwd: complex) -> Phasor:
    def phasor(non_torque_load_kN: float, torque_kNm: float, speed_rpm: float):
        return complex(fwd), complex(bwd)

    return phasor


def _num(x: float) -> str:
    """A coefficient in a law string: 12 significant digits, sympy-parsable."""
    return f"{x:.12g}"


def _signed(x: float) -> str:
    """`` + x`` or `` - |x|`` for a coefficient inside a law string."""
    return f" + {_num(x)}" if x >= 0 else f" - {_num(-x)}"


def _cis(phase_rad: float) -> complex:
    return complex(np.exp(1j * phase_rad))


# Components present in every case unless the case's target replaces them (m).
BACKGROUND: dict[str, tuple[complex, complex]] = {
    "dc": ((6.0 - 4.0j) * UM, 0j),  # static probe offset; order 0 keeps it in F
    "carrier_1p": (0j, 40.0 * UM * _cis(0.9)),  # carrier runout, backward
    "sun_2p": (12.0 * UM * _cis(-1.2), 0j),
    "planet_runout": (3.0 * UM * _cis(2.1), 2.0 * UM * _cis(-0.4)),
}


@dataclass(frozen=True)
class Law:
    """One known law: the phasors of every component as functions of the operating point.

    Attributes
    ----------
    name : str
        Key in :data:`LAWS`.
    description : str
        What the law stands for physically.
    target : str
        The component whose amplitude follows the law (a key of :data:`ORDERS`).
    whirl : {"forward", "backward"}
        The target's only non-zero whirl direction.
    amplitude : str
        True amplitude of the target (m), sympy-parsable, in the names of
        :data:`VARIABLES`.
    amplitude_fn : callable
        ``amplitude_fn(non_torque_load_kN, torque_kNm, speed_rpm) -> float`` (m).
    varies : dict
        Each varied operating variable and its fitted range ``(low, high)``.
    heldout : dict
        Default held-out operating point, outside the fitted range.
    phasors : dict
        Component label -> ``f(non_torque_load_kN, torque_kNm, speed_rpm) -> (F, B)``
        complex phasors (m) at t = 0.
    laws : dict
        Component label -> ``{"forward": str, "backward": str}`` true amplitude laws (m)
        of each whirl direction.
    """

    name: str
    description: str
    target: str
    whirl: str
    amplitude: str
    amplitude_fn: Callable[[float, float, float], float]
    varies: dict[str, tuple[float, float]]
    heldout: dict[str, float]
    phasors: dict[str, Phasor] = field(default_factory=dict)
    laws: dict[str, dict[str, str]] = field(default_factory=dict)

    def evaluate(self, op: dict[str, float]) -> dict[str, tuple[complex, complex]]:
        """Return every component's ``(F, B)`` phasor (m) at operating point ``op``."""
        args = _op(op)
        return {k: f(*(args[v] for v in VARIABLES)) for k, f in self.phasors.items()}


def _law(
    name: str,
    description: str,
    target: str,
    whirl: str,
    amplitude: str,
    phasor_of: Callable[[float, float, float], complex],
    varies: dict[str, tuple[float, float]],
    heldout: dict[str, float],
) -> Law:
    """Assemble a :class:`Law`: the background plus the target's whirl ``phasor_of``."""

    def target_phasor(non_torque_load_kN: float, torque_kNm: float, speed_rpm: float):
        p = complex(phasor_of(non_torque_load_kN, torque_kNm, speed_rpm))
        return (p, 0j) if whirl == "forward" else (0j, p)

    phasors = {k: _const(*v) for k, v in BACKGROUND.items() if k != target}
    phasors[target] = target_phasor
    laws = {
        k: {"forward": _num(abs(v[0])), "backward": _num(abs(v[1]))} for k, v in BACKGROUND.items()
    }
    laws[target] = {"forward": "0", "backward": "0"} | {whirl: amplitude}

    def amplitude_fn(non_torque_load_kN: float, torque_kNm: float, speed_rpm: float) -> float:
        return abs(phasor_of(non_torque_load_kN, torque_kNm, speed_rpm))

    return Law(
        name, description, target, whirl, amplitude, amplitude_fn, varies, heldout, phasors, laws
    )


def _build_laws() -> dict[str, Law]:
    f_range, t_range, n_range = (-200.0, 200.0), (100.0, 400.0), (14.7, 25.0)
    out: list[Law] = []

    a = 45.0 * UM
    out.append(
        _law(
            "constant",
            "carrier runout: a backward 1p circle fixed in the carrier, whatever the load",
            "carrier_1p",
            "backward",
            _num(a),
            lambda F, T, n: a * _cis(0.7),
            {"non_torque_load_kN": f_range},
            {"non_torque_load_kN": 300.0},
        )
    )

    a0, a1 = 20.0 * UM, 0.05 * UM  # m, m/kN: 10..30 um over +-200 kN
    out.append(
        _law(
            "linear",
            "a backward 2p whose amplitude grows linearly with the non-torque load",
            "main_shaft_2p",
            "backward",
            f"{_num(a0)} + {_num(a1)}*non_torque_load_kN",
            lambda F, T, n: (a0 + a1 * F) * _cis(-0.5),
            {"non_torque_load_kN": f_range},
            {"non_torque_load_kN": 300.0},
        )
    )

    pa = 40.0 * UM * _cis(0.6)  # fixed runout
    pb = 0.12 * UM * _cis(0.6 + 2.0)  # bending per kN, 2 rad away: not collinear
    c0, c1, c2 = abs(pa) ** 2, 2.0 * (pa * pb.conjugate()).real, abs(pb) ** 2
    out.append(
        _law(
            "phasor_sum",
            "fixed carrier runout plus load-proportional bending at another phase, backward 1p",
            "carrier_1p",
            "backward",
            f"sqrt({_num(c0)}{_signed(c1)}*non_torque_load_kN{_signed(c2)}*non_torque_load_kN**2)",
            lambda F, T, n: pa + pb * F,
            {"non_torque_load_kN": f_range},
            {"non_torque_load_kN": 300.0},
        )
    )

    qa, qb = 8.0 * UM, 5.0e-4 * UM  # m, m/kN^2: 8..28 um
    out.append(
        _law(
            "quadratic",
            "a forward 2p growing with the square of the load (either sign), phase fixed",
            "main_shaft_2p",
            "forward",
            f"{_num(qa)} + {_num(qb)}*non_torque_load_kN**2",
            lambda F, T, n: (qa + qb * F * F) * _cis(1.3),
            {"non_torque_load_kN": f_range},
            {"non_torque_load_kN": 300.0},
        )
    )

    sa, sb = 30.0 * UM, 150.0  # m, kN*m: 12..22 um over 100..400 kN*m
    out.append(
        _law(
            "saturating",
            "sun 2p from the spline coupling, saturating in torque: a*T/(T + b)",
            "sun_2p",
            "forward",
            f"{_num(sa)}*torque_kNm/(torque_kNm + {_num(sb)})",
            lambda F, T, n: sa * T / (T + sb) * _cis(-1.2),
            {"torque_kNm": t_range},
            {"torque_kNm": 550.0},
        )
    )

    tc, td = 0.08 * UM, 0.03 * UM  # m/(kN*m), m/kN: 2..38 um
    out.append(
        _law(
            "two_variables",
            "a forward 2p linear in torque and in the non-torque load: c*T + d*F",
            "main_shaft_2p",
            "forward",
            f"{_num(tc)}*torque_kNm + {_num(td)}*non_torque_load_kN",
            lambda F, T, n: (tc * T + td * F) * _cis(2.4),
            {"non_torque_load_kN": f_range, "torque_kNm": t_range},
            {"non_torque_load_kN": 300.0, "torque_kNm": 400.0},
        )
    )

    va, vb = 5.0 * UM, 1.5e-8  # m, m/rpm^2: 8.2..14.4 um over 14.7..25 rpm
    out.append(
        _law(
            "speed_squared",
            "a backward 2p with a centrifugal part growing with the square of the speed",
            "main_shaft_2p",
            "backward",
            f"{_num(va)} + {_num(vb)}*speed_rpm**2",
            lambda F, T, n: (va + vb * n * n) * _cis(-2.0),
            {"speed_rpm": n_range},
            {"speed_rpm": 29.0},
        )
    )
    return {law.name: law for law in out}


LAWS: dict[str, Law] = _build_laws()


def _op(op: dict[str, float]) -> dict[str, float]:
    unknown = set(op) - set(VARIABLES)
    if unknown:
        raise ValueError(f"unknown operating variables {sorted(unknown)}; use {VARIABLES}")
    return DEFAULT_OP | {k: float(v) for k, v in op.items()}


def _coprime_step(n: int) -> int:
    s = max(1, round(0.618 * n))
    while math.gcd(s, n) != 1:
        s += 1
    return s


def default_loads(case: str, n_runs: int = 8) -> list[dict[str, float]]:
    """Return ``n_runs`` operating points spread over the case's fitted range.

    One varied variable: evenly spaced. Two: both evenly spaced, the second visited in
    a co-prime stride so the points fill the rectangle (corners included) rather than
    a line.

    Parameters
    ----------
    case : str
        Key of :data:`LAWS`.
    n_runs : int
        Number of operating points (at least 2).

    Returns
    -------
    list of dict
        Operating points, each with all of :data:`VARIABLES`.
    """
    if n_runs < 2:
        raise ValueError("n_runs must be at least 2")
    law = LAWS[case]
    names = list(law.varies)
    grids = [np.linspace(*law.varies[v], n_runs) for v in names]
    idx = [np.arange(n_runs)]
    if len(names) == 2:
        idx.append((np.arange(n_runs) * _coprime_step(n_runs)) % n_runs)
    return [
        _op({v: float(g[i[k]]) for v, g, i in zip(names, grids, idx, strict=True)})
        for k in range(n_runs)
    ]


def _ar1(rng: np.random.Generator, n: int, sd: float, rho: float = RHO) -> np.ndarray:
    """Stationary AR(1) noise (exact to rho**400 by a truncated impulse response)."""
    m = 400
    h = np.sqrt(1.0 - rho * rho) * sd * rho ** np.arange(m)
    e = rng.standard_normal(n + m)
    return np.convolve(e, h)[m : m + n]


def _speed_rpm(rng: np.random.Generator, rpm: float, n: int, fs: float) -> np.ndarray:
    t = np.arange(n) / fs
    p1, p2 = rng.uniform(-np.pi, np.pi, 2)
    ripple = 0.0015 * np.sin(2 * np.pi * 0.031 * t + p1) + 0.0005 * np.sin(
        2 * np.pi * 0.17 * t + p2
    )
    return rpm * (1.0 + ripple + 1e-4 * rng.standard_normal(n))


def carrier_angle(speed_rpm: np.ndarray, fs: float) -> np.ndarray:
    """Trapezoidal integral of the carrier speed (rpm samples) from 0 at t = 0 (rad)."""
    omega = np.asarray(speed_rpm, float) * (2 * np.pi / 60.0)
    theta = np.zeros(omega.shape)
    np.cumsum(0.5 * (omega[1:] + omega[:-1]) / fs, out=theta[1:])
    return theta


def orbit(phasors: dict[str, tuple[complex, complex]], theta: np.ndarray) -> np.ndarray:
    """Complex orbit ``z + i*y`` (m) of the phasors at carrier angles ``theta``."""
    w = np.zeros(theta.shape, complex)
    for label, (f, b) in phasors.items():
        q = ORDERS[label]
        if q == 0:
            w += f + b
        else:
            e = np.exp(1j * q * theta)
            w += f * e + b * np.conj(e)
    return w


def _test_case(op: dict[str, float]) -> str:
    return f"{op['speed_rpm']:g} rpm, {op['torque_kNm']:g} kN·m, {op['non_torque_load_kN']:+g} kN"


def _write_run(
    path: Path,
    case: str,
    op: dict[str, float],
    phasors: dict[str, tuple[complex, complex]],
    *,
    k: int,
    seconds: float,
    fs: float,
    noise_um: float,
    rng: np.random.Generator,
) -> dict:
    """Write one run file and return its truth record."""
    n = round(seconds * fs)
    if n < 2:
        raise ValueError("a run needs at least 2 samples")
    q_max = max(ORDERS[lab] for lab in phasors) * op["speed_rpm"] / 60.0 * 1.003
    if q_max >= fs / 2:
        raise ValueError(f"{op['speed_rpm']} rpm puts a line at {q_max:.2f} Hz above Nyquist")
    speed = _speed_rpm(rng, op["speed_rpm"], n, fs)
    theta = carrier_angle(speed, fs)
    w = orbit(phasors, theta)
    sd = noise_um * UM
    y = w.imag + _ar1(rng, n, sd)
    z = w.real + _ar1(rng, n, sd)
    torque_nm = op["torque_kNm"] * 1e3 * (1.0 + 0.005 * rng.standard_normal(n))
    sun_um, torque_knm = bool(k % 2), bool(k % 2)
    sun_unit, sun_scale = ("um", 1.0 / UM) if sun_um else ("m", 1.0)
    tq_unit, tq_scale = ("kN·m", 1e-3) if torque_knm else ("N·m", 1.0)
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "orbitsr-run"
        f.attrs["format_version"] = np.int64(1)
        f.attrs["sample_rate_hz"] = float(fs)
        f.attrs["source"] = "synthetic"
        f.attrs["test_case"] = f"lawgen {case}: {_test_case(op)}"
        f.attrs["non_torque_load_kN"] = float(op["non_torque_load_kN"])
        f.attrs["description"] = "tests/independent/lawgen.py (independent of orbitsr)"
        g = f.create_group("gearbox")
        g.attrs["ring_teeth"] = np.int64(RING)
        g.attrs["planet_teeth"] = np.int64(PLANET)
        g.attrs["sun_teeth"] = np.int64(SUN)
        g.attrs["n_planets"] = np.int64(N_PLANETS)
        g.attrs["pressure_angle_deg"] = PRESSURE_ANGLE_DEG
        g.attrs["planet_angles_deg"] = np.array([0.0, 120.0, 240.0])
        g.attrs["planet_names"] = np.array(list("ABC"), dtype=h5py.string_dtype())
        f.create_group("sun").attrs["frame"] = "carrier"
        f.create_group("loads")
        for name, data, unit in (
            ("sun/y", y * sun_scale, sun_unit),
            ("sun/z", z * sun_scale, sun_unit),
            ("speed/main_shaft", speed, "rpm"),
            ("loads/torque", torque_nm * tq_scale, tq_unit),
            ("time", np.arange(n) / fs, "s"),
        ):
            f.create_dataset(name, data=data).attrs["units"] = unit
    law = LAWS[case]
    components = {}
    for label in sorted(phasors, key=ORDERS.get):
        fw, bw = phasors[label]
        components[label] = {
            "order": ORDERS[label],
            "frequency_hz": ORDERS[label] * op["speed_rpm"] / 60.0,
            "forward": {"re": fw.real, "im": fw.imag},
            "backward": {"re": bw.real, "im": bw.imag},
            "forward_amplitude_m": abs(fw),
            "backward_amplitude_m": abs(bw),
            "amplitude_m": math.hypot(abs(fw), abs(bw)),
            "laws": law.laws[label],
        }
    return {
        "generator": "tests/independent/lawgen.py",
        "case": case,
        "file": path.name,
        "operating_point": op,
        "law": {
            "component": law.target,
            "whirl": law.whirl,
            "amplitude": law.amplitude,
            "amplitude_m": law.amplitude_fn(*(op[v] for v in VARIABLES)),
            "varies": {v: list(r) for v, r in law.varies.items()},
        },
        "components": components,
        "n_samples": n,
        "sample_rate_hz": fs,
        "carrier_hz_mean": float(theta[-1] / (2 * np.pi * (n - 1) / fs)),
        "units": {"sun": sun_unit, "torque": tq_unit, "speed": "rpm"},
        "noise": {
            "kind": "AR(1) per probe, independent",
            "rho": RHO,
            "sd_m": sd,
        },
        "conventions": "w = z + i*y, carrier frame; line = F exp(+i q theta_C) + "
        "B exp(-i q theta_C); theta_C = trapezoidal integral of /speed/main_shaft from 0",
    }


def make_runs(
    case: str,
    folder: str | Path,
    n_runs: int = 8,
    seconds: float = 120,
    fs: float = 100,
    noise_um: float = 2.0,
    seed: int = 0,
    loads: list[dict[str, float]] | None = None,
    heldout: dict[str, float] | bool | None = None,
) -> list[Path]:
    """Write one run file (and its ``.truth.json``) per operating point of a known law.

    Parameters
    ----------
    case : str
        Key of :data:`LAWS`.
    folder : str or Path
        Output folder (created if missing). Files are ``{case}_{k:02d}.h5`` and
        ``{case}_heldout.h5``, each with ``<stem>.truth.json`` beside it.
    n_runs : int
        Number of fitted operating points when ``loads`` is None.
    seconds : float
        Length of each run.
    fs : float
        Sample rate (Hz).
    noise_um : float
        Stationary standard deviation of the AR(1) noise of each probe (um).
    seed : int
        Seed; the same arguments always give the same files.
    loads : list of dict, optional
        Operating points (keys from :data:`VARIABLES`; missing ones take
        :data:`DEFAULT_OP`). Default: :func:`default_loads` with ``n_runs`` points.
    heldout : dict or bool, optional
        Extra operating point written as ``{case}_heldout.h5``. None (default) or True
        uses the case's own held-out point (outside the fitted range); False writes none.

    Returns
    -------
    list of Path
        The run files, in operating-point order, the held-out file last.
    """
    if case not in LAWS:
        raise ValueError(f"unknown case {case!r}; known: {sorted(LAWS)}")
    law = LAWS[case]
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    ops = [_op(o) for o in loads] if loads is not None else default_loads(case, n_runs)
    plan: list[tuple[str, dict[str, float]]] = [(f"{case}_{k:02d}", o) for k, o in enumerate(ops)]
    if heldout is None or heldout is True:
        plan.append((f"{case}_heldout", _op(law.heldout)))
    elif heldout is not False:
        plan.append((f"{case}_heldout", _op(heldout)))
    paths = []
    for k, (stem, op) in enumerate(plan):
        rng = np.random.default_rng([seed, zlib.crc32(case.encode()), k])
        path = folder / f"{stem}.h5"
        truth = _write_run(
            path,
            case,
            op,
            law.evaluate(op),
            k=k,
            seconds=seconds,
            fs=fs,
            noise_um=noise_um,
            rng=rng,
        )
        truth["heldout"] = stem.endswith("_heldout")
        truth["seed"] = seed
        (folder / f"{stem}.truth.json").write_text(json.dumps(truth, indent=2) + "\n")
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python tests/independent/lawgen.py CASE FOLDER [options]``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", choices=sorted(LAWS))
    ap.add_argument("folder", type=Path)
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--noise-um", type=float, default=2.0)
    ap.add_argument("--no-heldout", action="store_true")
    a = ap.parse_args(argv)
    paths = make_runs(
        a.case,
        a.folder,
        n_runs=a.runs,
        seconds=a.seconds,
        noise_um=a.noise_um,
        seed=a.seed,
        heldout=False if a.no_heldout else None,
    )
    law = LAWS[a.case]
    print(f"{a.case}: {law.target} {law.whirl} amplitude (m) = {law.amplitude}")
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
