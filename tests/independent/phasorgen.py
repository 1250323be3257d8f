"""Independent generator of measured/simulated run-file pairs for the sim-to-real benchmark.

Written from the physics of the GRC floating sun (Equations 1-5 and Table 2 of the seed
paper, ``grc-facts.md``) and the run-file contract alone; it does not import orbitsr, so a
benchmark built on it does not share orbitsr's simulator's assumptions.

Conventions
-----------
* The orbit is ``w = z + i*y`` in the carrier (probe) frame. A line of order ``q`` is
  ``F*exp(+i*q*theta_C) + B*exp(-i*q*theta_C)`` where ``theta_C`` is the trapezoidal
  integral of the written main-shaft speed from 0 at t = 0; ``F`` and ``B`` (m) are the
  phasors at t = 0. Order 0 (``dc``) carries the static offset in ``F``; its ``B`` is 0.
* Bending moments, rotating shaft frame: ``m = bending_z + i*bending_y`` (N*m). A moment
  about +Y tilts the shaft towards -Z and one about +Z towards +Y, so a moment line moves
  the sun by ``w = i * c * H(f) * m`` with ``H`` a single lightly damped mode
  (``H(f) = 1 / (1 - (f/fn)^2 + 2i*zeta*f/fn)``, ``H(0) = 1``); a backward line sees
  ``H(-f) = conj(H(f))``, as a real, isotropic structure must.
* Model phase errors multiply a forward phasor by ``exp(+i*phi)`` and a backward one by
  ``exp(-i*phi)``. The systematic lag of 0.05 rad is ``phi = -0.05`` on every line of
  order > 0: the simulated line reaches its peak 0.05 rad later in its own cycle, i.e. a
  delay of ``0.05 / (2*pi*f)`` s per line. A shaft angle running ``delta`` behind gives
  ``phi = -q*delta`` (forward ``exp(-i*q*delta)``, backward ``exp(+i*q*delta)``).
* ``truth["contributions"][side][effect][label] = (F, B)`` after that side's model errors;
  they sum to ``truth["components"]`` except ``structural_flexibility``, the path rather
  than a source, whose entry repeats the moment-driven lines of ``main_shaft_bending`` and
  ``gear_coupling_misalignment``. The simulated side's ``spurious`` entry holds the model's
  invented lines. The ideal correction of a withheld case is the measured contribution
  of the withheld effect.
"""

from __future__ import annotations

import zlib
from dataclasses import asdict, dataclass
from pathlib import Path

import h5py
import numpy as np
from scipy.signal import lfilter

EFFECTS: tuple[str, ...] = (
    "carrier_runout",
    "gravity",
    "main_shaft_bending",
    "structural_flexibility",
    "gear_coupling_misalignment",
    "sun_spline_coupling",
    "planet_runout",
    "mesh_variation",
    "planet_position_error",
    "row_load_asymmetry",
)
KINDS: tuple[str, ...] = ("withheld", "offset_only", "spurious_only")

RING, PLANET, SUN, N_PLANETS = 99, 39, 21, 3
ALPHA = np.deg2rad(20.0)
PSI = np.deg2rad([0.0, 120.0, 240.0])
FS = 100.0
RPM_REF, T_REF_KNM = 22.1, 325.0
R_CARRIER = 0.308  # m, planet-centre radius (grc-facts.md)
UM = 1e-6
SPEED_RIPPLE = 0.003  # +/-0.3 % slow speed fluctuation in some files

ORDERS: dict[str, float] = {
    "dc": 0.0,
    "carrier_1p": 1.0,
    "main_shaft_2p": 2.0,
    "main_shaft_4p": 4.0,
    "main_shaft_6p": 6.0,
    "main_shaft_8p": 8.0,
    "planet_runout": RING / PLANET,
    "sun_2p": 2.0 * (1.0 + RING / SUN),
    "mesh": float(RING),
    "mesh_sideband_minus": RING - 1.0,
    "mesh_sideband_plus": RING + 1.0,
}
# Non-overlapping sources of orbit lines; structural_flexibility is the path, not a source.
_SOURCES = (
    "carrier_runout",
    "gravity",
    "main_shaft_bending",
    "gear_coupling_misalignment",
    "sun_spline_coupling",
    "planet_runout",
    "mesh_variation",
    "planet_position_error",
)

Lines = dict[str, np.ndarray]  # label -> array([F, B]) complex


@dataclass
class OperatingPoint:
    """One steady operating point: carrier speed, vertical non-torque load, torque."""

    rpm: float
    non_torque_load_kN: float
    torque_kNm: float = 325.0


@dataclass
class Pair:
    """A measured and a simulated run file of one operating point, with their truth."""

    measured: Path
    simulated: Path
    op: OperatingPoint
    truth: dict


@dataclass
class Case:
    """Training and held-out pairs sharing one set of drawn parameters and model errors."""

    name: str
    kind: str
    withheld: str | None
    train: list[Pair]
    heldout: list[Pair]
    truth: dict


def _phase(rng: np.random.Generator, n: int | None = None) -> np.ndarray | float:
    return rng.uniform(-np.pi, np.pi, n)


def dynamic_factor(f_hz: float, mode_hz: float, damping_ratio: float) -> complex:
    """Return the structure's dynamic factor at signed line frequency ``f_hz`` (H(0) = 1)."""
    r = f_hz / mode_hz
    return complex(1.0 / (1.0 - r * r + 2j * damping_ratio * r))


def coupling_law(load_kN: float, b: float, c: float) -> float:
    """Coupling residual moment relative to 0 kN: ``1 + b*x + c*|x|**1.5``, ``x = F/200 kN``.

    The misalignment grows linearly with the load and the tooth-friction residual grows
    faster than linearly with it (contact patches move to the tooth ends), hence the 1.5
    power; ``b`` makes it asymmetric because the assembled weight already misaligns.
    """
    x = load_kN / 200.0
    return 1.0 + b * x + c * abs(x) ** 1.5


def _draw_params(rng: np.random.Generator) -> dict:
    """Draw every physical parameter of a case within the brief's ranges."""
    u = rng.uniform
    # one lightly damped shaft/carrier mode above 6p at 22.1 rpm (2.2 Hz): no resonance
    flex = {
        "c_m_per_kNm": u(0.08, 0.2) * UM,
        "mode_hz": u(3.0, 6.0),
        "damping_ratio": u(0.04, 0.1),
    }
    r_minus, r_plus = u(2.0, 3.0), u(4.0, 5.5)  # Table 2: +144 % and +386 %
    sun_2p = u(10.0, 25.0) * UM
    h2 = abs(dynamic_factor(2 * RPM_REF / 60, flex["mode_hz"], flex["damping_ratio"]))
    return {
        "carrier_runout": {
            "eps_C_m": u(40.0, 90.0) * UM,
            "phase_rad": _phase(rng),
            "forward_ratio": u(0.0, 0.08),
            "forward_phase_rad": _phase(rng),
        },
        "gravity": {"u_g_m": u(2.0, 6.0) * UM, "kgamma_1p": u(0.01, 0.03)},
        "main_shaft_bending": {"M0_kNm": u(40.0, 80.0), "L_m": u(0.4, 1.0)},
        "structural_flexibility": flex,
        "gear_coupling_misalignment": {
            "sun_2p_at_0kN_ref_m": sun_2p,
            "M2_at_0kN_ref_kNm": sun_2p / (flex["c_m_per_kNm"] * h2),
            "ratio_at_minus200kN": r_minus,
            "ratio_at_plus200kN": r_plus,
            "law_b": (r_plus - r_minus) / 2.0,
            "law_c": (r_plus + r_minus) / 2.0 - 1.0,
            "phase_2p_rad": _phase(rng),
            "ratio_4p": u(0.03, 0.12),
            "phase_4p_rad": _phase(rng),
            "ratio_6p": u(0.03, 0.12),
            "phase_6p_rad": _phase(rng),
        },
        "sun_spline_coupling": {"amp_at_ref_torque_m": u(3.0, 8.0) * UM, "phase_rad": _phase(rng)},
        "planet_runout": {"eps_m": u(2.0, 10.0, 3) * UM, "beta_rad": _phase(rng, 3)},
        "mesh_variation": {
            "amp_m": u(0.3, 1.5, 2) * UM,  # forward, backward at reference torque
            "phase_rad": _phase(rng, 2),
            "sideband_ratio": u(0.1, 0.3, (2, 2)),  # [minus, plus] x [F, B]
            "sideband_phase_rad": _phase(rng, (2, 2)),
        },
        "planet_position_error": {
            "planet": "C",
            "error_m": u(50.0, 120.0) * UM,
            "kgamma_C": u(1.05, 1.12),
        },
        "row_load_asymmetry": {"asymmetry": u(0.08, 0.15)},
        "noise": {
            "white_m": u(1.0, 3.0, 2) * UM,  # y, z
            "ar1_sd_m": u(1.0, 2.0, 2) * UM,
            "ar1_tau_s": u(0.2, 2.0),
            "gauge_sd_N": u(100.0, 300.0),
            "moment_sd_Nm": u(200.0, 600.0),
            "torque_sd_Nm": u(200.0, 600.0),
        },
    }


def _moments(p: dict, op: OperatingPoint, present: set[str]) -> Lines:
    """Main-shaft moment lines (N*m, rotating frame) of the present moment sources."""
    out: Lines = {}
    if "main_shaft_bending" in present:
        mb = p["main_shaft_bending"]
        m = (mb["M0_kNm"] - op.non_torque_load_kN * mb["L_m"]) * 1e3
        # fixed moment about +Y, seen backward at 1p by gauges turning with the shaft
        out["carrier_1p"] = np.array([0.0, 1j * m])
    if "gear_coupling_misalignment" in present:
        gc = p["gear_coupling_misalignment"]
        law = coupling_law(op.non_torque_load_kN, gc["law_b"], gc["law_c"])
        m2 = gc["M2_at_0kN_ref_kNm"] * 1e3 * law * op.torque_kNm / T_REF_KNM
        for q, ratio, ph in (
            (2, 1.0, "phase_2p_rad"),
            (4, gc["ratio_4p"], "phase_4p_rad"),
            (6, gc["ratio_6p"], "phase_6p_rad"),
        ):
            out[f"main_shaft_{q}p"] = np.array([m2 * ratio * np.exp(1j * gc[ph]), 0.0])
    return out


def _sun_from_moments(p: dict, op: OperatingPoint, moments: Lines) -> Lines:
    """Sun lines driven by moment lines through compliance c and the dynamic factor."""
    fl = p["structural_flexibility"]
    c = fl["c_m_per_kNm"] / 1e3
    f_c = op.rpm / 60.0
    out: Lines = {}
    for label, (mf, mb) in moments.items():
        f = ORDERS[label] * f_c
        hf = dynamic_factor(f, fl["mode_hz"], fl["damping_ratio"])
        hb = dynamic_factor(-f, fl["mode_hz"], fl["damping_ratio"])
        out[label] = np.array([1j * c * hf * mf, 1j * c * hb * mb])
    return out


def _sources(p: dict, op: OperatingPoint, present: set[str], eps_gain: float) -> dict[str, Lines]:
    """Orbit lines of each present source (m), before any model error."""
    tr = op.torque_kNm / T_REF_KNM
    ca = np.cos(ALPHA)
    src: dict[str, Lines] = {}
    if "carrier_runout" in present:
        cr = p["carrier_runout"]
        r = cr["eps_C_m"] * ca * eps_gain
        fwd = cr["forward_ratio"] * r * np.exp(1j * cr["forward_phase_rad"])
        src["carrier_runout"] = {"carrier_1p": np.array([fwd, r * np.exp(1j * cr["phase_rad"])])}
    if "gravity" in present:
        # -Z in the housing at theta_C = 0, turning backward in the carrier frame
        src["gravity"] = {"carrier_1p": np.array([0.0, -p["gravity"]["u_g_m"]])}
    if "structural_flexibility" in present:
        mom = _moments(p, op, present)
        for effect, labels in (
            ("main_shaft_bending", ("carrier_1p",)),
            ("gear_coupling_misalignment", ("main_shaft_2p", "main_shaft_4p", "main_shaft_6p")),
        ):
            part = {k: v for k, v in mom.items() if k in labels}
            if part:
                src[effect] = _sun_from_moments(p, op, part)
    if "sun_spline_coupling" in present:
        ss = p["sun_spline_coupling"]
        a = ss["amp_at_ref_torque_m"] * tr * np.exp(1j * ss["phase_rad"])
        src["sun_spline_coupling"] = {"sun_2p": np.array([a, 0.0])}
    if "planet_runout" in present:
        pr = p["planet_runout"]
        # planet i pushes the sun along its line of action by k*eps_i*cos(spin + beta_i)
        d = 1j * np.exp(1j * (PSI + ALPHA)) * (2.0 / 3.0) * 2.0 * ca * pr["eps_m"] / 2.0
        fb = [np.sum(d * np.exp(1j * pr["beta_rad"])), np.sum(d * np.exp(-1j * pr["beta_rad"]))]
        src["planet_runout"] = {"planet_runout": np.array(fb)}
    if "mesh_variation" in present:
        mv = p["mesh_variation"]
        mesh = mv["amp_m"] * tr * np.exp(1j * mv["phase_rad"])
        sb = mv["sideband_ratio"] * np.abs(mesh)[None, :] * np.exp(1j * mv["sideband_phase_rad"])
        src["mesh_variation"] = {
            "mesh": mesh,
            "mesh_sideband_minus": sb[0],
            "mesh_sideband_plus": sb[1],
        }
    if "planet_position_error" in present:
        pe = p["planet_position_error"]
        # the floating sun takes up the pinhole error of planet C along its line of action
        dc = (2.0 / 3.0) * ca * pe["error_m"] * 1j * np.exp(1j * (PSI[2] + ALPHA))
        src["planet_position_error"] = {"dc": np.array([dc, 0.0])}
    return src


def _rotate(lines: dict[str, Lines], phi_of_label) -> None:
    """Apply a phase ``phi(label)`` in place: forward * e^{+i phi}, backward * e^{-i phi}."""
    for labels in lines.values():
        for label, fb in labels.items():
            phi = phi_of_label(label)
            labels[label] = fb * np.array([np.exp(1j * phi), np.exp(-1j * phi)])


def _totals(contrib: dict[str, Lines]) -> Lines:
    tot: Lines = {}
    for effect, labels in contrib.items():
        if effect == "structural_flexibility":  # overlaps its moment sources
            continue
        for label, fb in labels.items():
            tot[label] = tot.get(label, np.zeros(2, complex)) + fb
    return tot


def _with_flex_entry(contrib: dict[str, Lines]) -> dict[str, Lines]:
    """Add structural_flexibility's (overlapping) contribution: all moment-driven lines."""
    flex: Lines = {}
    for eff in ("main_shaft_bending", "gear_coupling_misalignment"):
        for label, fb in contrib.get(eff, {}).items():
            flex[label] = flex.get(label, np.zeros(2, complex)) + fb
    if flex:
        contrib["structural_flexibility"] = flex
    return contrib


def _series(lines: Lines, theta: np.ndarray) -> np.ndarray:
    w = np.zeros(theta.shape, complex)
    for label, (f, b) in lines.items():
        q = ORDERS[label]
        if q == 0:
            w += f + b
        else:
            e = np.exp(1j * q * theta)
            w += f * e + b * np.conj(e)
    return w


def _speed(rng: np.random.Generator, rpm: float, n: int, fluctuate: bool):
    """Written speed (scalar or array, rpm), its description, and theta_C (trapezoid)."""
    t = np.arange(n) / FS
    if not fluctuate:
        return np.float64(rpm), {"speed": "constant"}, 2 * np.pi * rpm / 60.0 * t
    f_fl, ph = rng.uniform(0.01, 0.05), _phase(rng)
    rpm_t = rpm * (1.0 + SPEED_RIPPLE * np.sin(2 * np.pi * f_fl * t + ph))
    omega = rpm_t * (2 * np.pi / 60.0)
    theta = np.zeros(n)
    np.cumsum(0.5 * (omega[1:] + omega[:-1]) / FS, out=theta[1:])
    return (
        rpm_t,
        {
            "speed": "fluctuating",
            "ripple": SPEED_RIPPLE,
            "ripple_hz": f_fl,
            "ripple_phase_rad": ph,
        },
        theta,
    )


def _ar1(rng: np.random.Generator, n: int, sd: float, tau: float) -> np.ndarray:
    rho = np.exp(-1.0 / (FS * tau))
    e = rng.standard_normal(n)
    zi = [rho * sd * rng.standard_normal()]  # start stationary
    return lfilter([sd * np.sqrt(1 - rho**2)], [1.0, -rho], e, zi=zi)[0]


_GEARBOX_ATTRS = {
    "ring_teeth": RING,
    "planet_teeth": PLANET,
    "sun_teeth": SUN,
    "n_planets": N_PLANETS,
    "pressure_angle_deg": 20.0,
    "planet_angles_deg": np.rad2deg(PSI),
}


def _write(path: Path, root: dict, sun: np.ndarray, sun_um: bool, speed, moment, torque, tang):
    """Write one run file by the contract; sun in um when ``sun_um`` (readers must convert)."""
    unit, scale = ("um", 1 / UM) if sun_um else ("m", 1.0)
    with h5py.File(path, "w") as f:
        f.attrs.update({"format": "orbitsr-run", "format_version": 1, "sample_rate_hz": FS})
        f.attrs.update(root | {"description": "tests/independent/phasorgen.py"})
        f.create_group("gearbox").attrs.update(_GEARBOX_ATTRS)
        f["gearbox"].attrs["planet_names"] = np.array(list("ABC"), dtype=h5py.string_dtype())
        f.create_group("sun").attrs["frame"] = "carrier"
        f.create_group("loads").attrs["bending_frame"] = "rotating"
        for name, x, u in (
            ("sun/y", sun.imag * scale, unit),
            ("sun/z", sun.real * scale, unit),
            ("speed/main_shaft", speed, "rpm"),
            ("loads/torque", torque, "N·m"),
            ("loads/bending_y", moment.imag, "N·m"),
            ("loads/bending_z", moment.real, "N·m"),
            ("planet_bearing/tangential", tang.astype(np.float32), "N"),  # halves the file
        ):
            f.create_dataset(name, data=x).attrs["units"] = u


def _as_tuples(lines: Lines) -> dict[str, tuple[complex, complex]]:
    return {k: (complex(v[0]), complex(v[1])) for k, v in lines.items()}


def _side(p: dict, op: OperatingPoint, present: set[str], model: dict | None, rng):
    """Orbit contributions, moment lines, line errors and spurious lines of one side."""
    m = model or {"eps_gain": 1.0, "lag_rad": 0.0, "delta_rad": 0.0}
    contrib = _sources(p, op, present, m["eps_gain"])
    moments = _moments(p, op, present)
    _rotate(
        contrib, lambda lab: -(m["lag_rad"] + ORDERS[lab] * m["delta_rad"]) * (ORDERS[lab] > 0)
    )
    _rotate({"m": moments}, lambda lab: -ORDERS[lab] * m["delta_rad"])
    errors: Lines = {}
    spurious: Lines = {}
    if model is not None:
        for lab in sorted({lab for c in contrib.values() for lab in c}, key=ORDERS.get):
            gain = rng.uniform(*m["gain_range"], 2) * rng.choice([-1.0, 1.0], 2)
            phi = rng.uniform(-1, 1, 2) * m["phase_max_rad"] * (ORDERS[lab] > 0)
            errors[lab] = (1 + gain) * np.exp(1j * phi * np.array([1.0, -1.0]))
        for c in contrib.values():
            for lab in c:
                c[lab] = c[lab] * errors[lab]
        for q in m["spurious_orders"]:
            a = rng.uniform(*m["spurious_range_m"]) * np.exp(1j * _phase(rng))
            spurious[f"main_shaft_{q}p"] = np.array([a, 0.0])
        if spurious:
            contrib["spurious"] = spurious
    return _with_flex_entry(contrib), moments, errors, spurious


def _load_share(p: dict, present: set[str], theta: np.ndarray, shift: float, op, truth: dict):
    """Planet-bearing gauge loads (N, 3, 2, 6): Kγ of each planet, rows, 6 gauges."""
    kc = p["planet_position_error"]["kgamma_C"] if "planet_position_error" in present else 1.0
    kmean = np.array([(3 - kc) / 2, (3 - kc) / 2, kc])
    a_g = p["gravity"]["kgamma_1p"] if "gravity" in present else 0.0
    kg = kmean + a_g * np.cos(theta[:, None] - shift + PSI)
    asym = p["row_load_asymmetry"]["asymmetry"] if "row_load_asymmetry" in present else 0.0
    rows = np.array([1 + asym, 1 - asym]) / 2
    truth.update(
        {
            "mean": tuple(kmean),
            "amp_1p": a_g,
            "row_asymmetry": asym,
            "shift_rad": shift,
            "rule": "Kγ_i = mean_i + amp_1p*cos(θ_C - shift + ψ_i)",
        }
    )
    fb = op.torque_kNm * 1e3 / (N_PLANETS * R_CARRIER)  # = 2 * T_sun / (3 * r_sun)
    return (fb * kg)[:, :, None, None] * rows[:, None] / 6 * np.ones(6)


def _make_pair(p, case_truth, op, rng, out: Path, tag: str, noise: bool, seconds: float) -> Pair:
    if ORDERS["mesh_sideband_plus"] * op.rpm / 60.0 * (1 + SPEED_RIPPLE) >= FS / 2:
        raise ValueError(f"{op.rpm} rpm puts the mesh sideband above Nyquist")
    n = round(seconds * max(1.0, RPM_REF / op.rpm) * FS)  # as many revs as at 22.1 rpm
    pair_rng = np.random.default_rng(rng.integers(2**63))
    present = {"measured": set(EFFECTS), "simulated": set(EFFECTS) - {case_truth["withheld"]}}
    contrib, moments = {}, {}
    contrib["measured"], moments["measured"], _, _ = _side(p, op, present["measured"], None, None)
    contrib["simulated"], moments["simulated"], err, spur = _side(
        p, op, present["simulated"], case_truth["model"], pair_rng
    )
    totals = {side: _totals(c) for side, c in contrib.items()}
    labels = sorted(set(totals["measured"]) | set(totals["simulated"]), key=ORDERS.get)
    f_c, zero, nz = op.rpm / 60.0, np.zeros(2, complex), p["noise"]
    truth: dict = {
        "op": asdict(op),
        "seconds": n / FS,
        "n_samples": n,
        "sample_rate_hz": FS,
        "carrier_hz": f_c,
        "components": {
            lab: {"order": ORDERS[lab], "frequency_hz": ORDERS[lab] * f_c}
            | {side: tuple(complex(x) for x in totals[side].get(lab, zero)) for side in totals}
            for lab in labels
        },
        "contributions": {s: {e: _as_tuples(v) for e, v in c.items()} for s, c in contrib.items()},
        "moments_Nm": {s: _as_tuples(m) for s, m in moments.items()},
        "model_errors": {"line_factor": _as_tuples(err), "spurious": _as_tuples(spur)},
        "noise": {
            "measured": {
                k: nz[k] if noise else 0.0 * np.asarray(nz[k])
                for k in ("white_m", "ar1_sd_m", "gauge_sd_N")
            }
            | {
                "ar1_tau_s": nz["ar1_tau_s"],
                "channels": ("y", "z"),
                "rule": "white + AR(1) with rho = exp(-1/(fs*tau)), per probe, independent",
            },
            "simulated": {"white_m": (0.0, 0.0), "ar1_sd_m": (0.0, 0.0), "gauge_sd_N": 0.0},
        },
        "kgamma": {"measured": {}, "simulated": {}},
        "files": {},
    }
    paths = {}
    for side in ("measured", "simulated"):
        frng = np.random.default_rng(pair_rng.integers(2**63))
        sun_um, fluct = bool(frng.random() < 1 / 3), bool(frng.random() < 1 / 3)
        speed, info, theta = _speed(frng, op.rpm, n, fluct)
        w = _series(totals[side], theta)
        moment = _series(moments[side], theta)
        torque = np.full(n, op.torque_kNm * 1e3)
        shift = case_truth["delta_rad"] if side == "simulated" else 0.0
        tang = _load_share(p, present[side], theta, shift, op, truth["kgamma"][side])
        if side == "measured" and noise:
            y, z = (
                frng.normal(0.0, nz["white_m"][k], n)
                + _ar1(frng, n, nz["ar1_sd_m"][k], nz["ar1_tau_s"])
                for k in (0, 1)
            )
            w = w + z + 1j * y
            if frng.random() < 0.5:  # a few short dropouts on both probes
                for _ in range(int(frng.integers(1, 5))):
                    i0, ln = int(frng.integers(0, n - 20)), int(frng.integers(1, 20))
                    w[i0 : i0 + ln] = complex(np.nan, np.nan)
            moment = moment + frng.normal(0, nz["moment_sd_Nm"], (n, 2)) @ np.array([1, 1j])
            torque = torque + frng.normal(0, nz["torque_sd_Nm"], n)
            tang = tang + frng.normal(0, nz["gauge_sd_N"], tang.shape)
        truth["files"][side] = info | {
            "sun_units": "um" if sun_um else "m",
            "dropout_samples": int(np.isnan(w.real).sum()),
        }
        paths[side] = out / f"{tag}_{side}.h5"
        root = {
            "source": side,
            "non_torque_load_kN": float(op.non_torque_load_kN),
            "test_case": f"{op.rpm} rpm, {op.non_torque_load_kN:+.0f} kN, {op.torque_kNm} kN·m",
        }
        _write(paths[side], root, w, sun_um, speed, moment, torque, tang)
    return Pair(paths["measured"], paths["simulated"], op, truth)


_WITHHELD_MODEL = {
    "eps_gain": 1.12,
    "lag_rad": 0.05,
    "delta_rad": 0.0,
    "gain_range": (0.0, 0.03),
    "phase_max_rad": 0.03,
    "spurious_orders": (4, 6),
    "spurious_range_m": (0.3e-6, 1e-6),
    "rule": "carrier_runout lines * eps_gain; every line of order q > 0: forward * "
    "exp(-i(lag + q delta)), backward * exp(+i(lag + q delta)); then per (line, whirl) "
    "factor (1 + g) exp(+-i phi) (line_factor in the pair truth); then forward spurious",
}


def make_case(
    kind: str,
    withheld: str | None,
    seed: int,
    out_dir: Path,
    *,
    train: list[OperatingPoint],
    heldout: list[OperatingPoint],
    seconds: float = 300.0,
    noise: bool = True,
) -> Case:
    """Draw one case's parameters and write its training and held-out pairs.

    Parameters
    ----------
    kind : {"withheld", "offset_only", "spurious_only"}
        What separates the simulation from the measurement.
    withheld : str or None
        For ``kind="withheld"`` the effect (one of :data:`EFFECTS`) the simulation lacks;
        None otherwise.
    seed : int
        Seed; the same (kind, withheld, seed) always gives the same case.
    out_dir : Path
        Files go to ``out_dir / name``.
    train, heldout : list of OperatingPoint
        Operating points of the training and the held-out pairs.
    seconds : float
        Duration at 22.1 rpm; slower points get proportionally longer runs.
    noise : bool
        False writes noise-free measured files (for exact checks).

    Returns
    -------
    Case
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, not {kind!r}")
    if (kind == "withheld") != (withheld is not None) or (withheld and withheld not in EFFECTS):
        raise ValueError(f"withheld={withheld!r} does not fit kind={kind!r}")
    name = f"{kind}-{withheld or 'none'}-s{seed}"
    rng = np.random.default_rng([seed, zlib.crc32(name.encode())])
    p = _draw_params(rng)
    model = dict(_WITHHELD_MODEL)
    if kind != "withheld":  # the simulation is right but for small line errors ...
        model |= {
            "eps_gain": 1.0,
            "lag_rad": 0.0,
            "gain_range": (0.01, 0.02),
            "phase_max_rad": 0.01,
            "spurious_orders": (),
        }
    if kind == "offset_only":  # ... and a shaft angle running delta behind
        model["delta_rad"] = float(np.deg2rad(rng.uniform(10, 25)) * rng.choice([-1, 1]))
    if kind == "spurious_only":  # ... or under-damped even harmonics
        model |= {"spurious_orders": (4, 6, 8), "spurious_range_m": (0.5e-6, 2e-6)}
    truth = {
        "name": name,
        "kind": kind,
        "withheld": withheld,
        "seed": seed,
        "params": p,
        "model": model,
        "delta_rad": model["delta_rad"],
    }
    out = Path(out_dir) / name
    out.mkdir(parents=True, exist_ok=True)
    pairs = {
        role: [
            _make_pair(p, truth, op, rng, out, f"{role}{k}", noise, seconds)
            for k, op in enumerate(ops)
        ]
        for role, ops in (("train", train), ("heldout", heldout))
    }
    return Case(name, kind, withheld, pairs["train"], pairs["heldout"], truth)


_LOAD_PLANS = (
    (0.0, 200.0),
    (200.0, -200.0),
    (-200.0, 0.0),
    (0.0, -200.0),
    (200.0, 0.0),
    (-200.0, 200.0),
)
# load laws to learn: train at -200 (and 0) kN, hold out +200 kN
_LOAD_LAW_TRAIN = {
    "main_shaft_bending": (-200.0, 0.0),
    "gear_coupling_misalignment": (-200.0, 0.0),
    "structural_flexibility": (-200.0,),
}


def standard_suite(out_dir: Path, seeds: int = 2, seconds: float = 300.0) -> list[Case]:
    """Write every withheld effect, offset_only and spurious_only case, ``seeds`` of each.

    Training at 22.1 rpm, held-out at 14.7 rpm, loads from -200/0/+200 kN, varied by case.
    main_shaft_bending and gear_coupling_misalignment train at -200 and 0 kN,
    structural_flexibility at -200 kN; all three hold out +200 kN.
    """
    cases = []
    plans = [("withheld", e) for e in EFFECTS] + [("offset_only", None), ("spurious_only", None)]
    for s in range(seeds):
        for k, (kind, eff) in enumerate(plans):
            tr, ho = _LOAD_PLANS[(k + s) % len(_LOAD_PLANS)]
            train_loads = _LOAD_LAW_TRAIN.get(eff, (tr,))
            ho = 200.0 if eff in _LOAD_LAW_TRAIN else ho
            cases.append(
                make_case(
                    kind,
                    eff,
                    s,
                    out_dir,
                    seconds=seconds,
                    train=[OperatingPoint(RPM_REF, ld) for ld in train_loads],
                    heldout=[OperatingPoint(14.7, ho)],
                )
            )
    return cases
