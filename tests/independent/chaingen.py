"""chaingen: an independent gap-benchmark campaign generator (kinematic chain + dynamic sun).

Purpose
-------
Judge a sim-to-real gap diagnosis on cases made by a model form it does not share.  Each
case is a test campaign of N operating points; at every point a MEASURED run (the rig: all
the physics below plus probe noise) and a SIMULATED run (the engineer's model: the same
stage with its own ordinary model-form errors and, per case kind, one deliberate change)
are written as run files (run-format v1), plus ``truth.json``.  Only numpy, scipy, h5py.

Physics: a geometric kinematic chain with a dynamic sun
-------------------------------------------------------
GRC planetary stage (sun 21 / planet 39 / ring 99, three planets at 0/120/240 deg,
alpha = 20 deg, planets on ~308 mm radius; grc-facts.md).  All motion is written as the
complex number w = y + i z in the carrier frame (the probes sit on the carrier).  A vector
fixed in the housing appears there as v * exp(-i theta_c).  The angles are integrals of the
rippled carrier speed from t = 0 (run-format.md); sun angle = 5.714 theta_c, planet spin
relative to the carrier = -(99/39) theta_c, mesh phase = 99 theta_c.

The chain housing -> main bearing / main shaft -> carrier -> planet pins -> planet gears ->
tooth contact gives, for every effect, a *kinematic demand* on the sun: where the three
meshes would put the sun if it had no inertia.  A scalar mesh-line error delta_i of planet i
(along its sun-planet line of action n_i = exp(i(phi_i + pi/2 - alpha))) moves a floating
sun by (2/3) sum_i n_i delta_i (three equispaced planets: sum n_i n_i^T = 1.5 I).

* carrier_runout: carrier axis eccentric to the ring by e (housing-fixed); demand
  e cos(alpha) exp(i(beta + alpha - theta_c)), mildly softened as carrier-bearing clearance
  closes with torque (x (1 - 0.12 (T/T_r)^0.5)).  Planet loads cycle at 1p.
* gravity: the sun's weight on the mesh-centring stiffness, which stiffens with torque
  (Hertzian, k ~ T^(1/3)): sag ~ T^(-1/3), plus a constant carrier/shaft sag; housing -z.
* main_shaft_bending: rotor moment M_r = M_w + 0.62 m x NTL tilts the main shaft in a
  main bearing with clearance: tilt ~ 0.6 tanh(M_r/M_cl) + 0.4 M_r/M_cl (saturating);
  housing-fixed (vertical plane, cross-compliance angle); also the rotating bending gauges.
* structural_flexibility: torque-arm (elastomer) deflection of the housing ~ T^0.7
  (housing-fixed) and the carrier's two-fold anisotropic compliance under the rotor moment,
  which maps the backward 1p into a FORWARD 1p component.
* gear_coupling_misalignment: crowned-tooth dyno gear coupling.  Misalignment vector
  gamma = gamma_0 exp(i chi_0) + i c_N NTL (rotates with non-torque load).  Residual
  moment of the tooth friction pattern, in the rotating shaft frame:
  A(T, |gamma|) [exp(2i(theta_c - chi)) + rho exp(-2i(theta_c - chi) + i kappa)], with
  A ~ T^0.6 (|gamma|/g_c + (|gamma|/g_c)^3 / 3) (cubic stiffening of the crowned joint) and a
  4p harmonic ~ (|gamma|/g_c)^2.  Its phase turns with 2 chi, i.e. with the non-torque load.
  Also enters the rotating bending gauges.
* sun_spline_coupling: spline reaction at 2 x sun angle, elliptical (forward + backward),
  amplitude saturating with torque (tanh(T / 0.35 T_r)), phase turning with the spline's
  misalignment direction (which moves with NTL); small 4 x sun harmonic.
* planet_runout: runout eps_i of each planet gear, rotating with the planet's spin, projected
  on its line of action; response softening with load (1.6 / (1 + 0.6 T/T_r)).
* mesh_variation: transmission-error differences between planets at 99 theta_c, amplitude
  (0.6 + 0.4 T/T_r) TE_i, modulated by planet spin and the 1p load cycle (sidebands).
  Equal in-phase TEs cancel at the sun (sum n_i = 0), so the TE_i are sized such that their
  planet-to-planet difference makes a 14-17 um RMS demand at rated torque.
* planet_position_error: tangential pinhole error e of one planet: a static sun offset
  (2/3) n_j e cos(alpha) in the carrier frame and a load excess dF = k_res e cos(alpha) on
  that planet (the residual stiffness the float leaves), so
  K_gamma - 1 falls as 1/T.
* row_load_asymmetry: upwind/downwind row split 0.5 +/- a(t), a = 0.065 (T/T_r)^0.2 +
  1p cycle out of phase between rows; the cycling pin tilt moves the upwind probe plane
  (~ T^0.5 M_r/(M_r + 100 kN m)).

The floating sun then responds to the summed demand through a 2-DOF mass-spring-damper in
the rotating carrier frame (anisotropic: f_y ~ 18 Hz, f_z ~ 21 Hz at rated torque, scaling
with T^(1/4) because the mesh centring stiffens, damping 5-7 %, cross stiffness, Coriolis and
centrifugal terms of the carrier's mean spin), integrated in time by an exact first-order-hold
modal recursion (scipy.signal.lfilter per mode).  The mode sits between 2p and the mesh:
the mesh lines (24-36 Hz) lie just above it, so their response is phase-inverted and its
gain changes with speed and torque (0.2-0.3 at 22.1 rpm, 0.5-0.8 at 14.7 rpm, seed 0);
the 4 x sun spline line below it is amplified x1.1-1.3 and the spall's second harmonic,
which crosses it, x2-7 with a 15-140 deg lag.

Measured side only: speed ripple 1-2.5 % (slow sum of sines; torque ripple follows), probe
noise = AR(2) coloured + approximately 1/f (three AR(1) stages) + white, ~0.4-0.6 um vector
RMS.  Units differ between sides on purpose (rig exporter: um, kN m, kN; model: SI).

Model form of the engineer's model (every case): each effect's size 2.5 % (sigma) off and
its phases 0.02 rad off, slightly different load laws (gravity exponent -0.29, runout
softening 0.5, spline saturation torque x 1.1, crowning angle x 1.02, coupling exponent
0.63, bearing clearance x 1.03, torque-arm exponent 0.75, TE law 0.62 + 0.38 T/T_r),
float-mode frequencies 1 % off (at most 2 %), damping x 1.2, no Coriolis term, noise-free
loads and orbit, driven by the rig's speed and torque.

Cases (``CASES``): one ``missing_<effect>`` per catalogue effect (the simulation lacks it),
``param_carrier_runout_x1.4`` and ``param_planet_runout_x0.5`` (parameter_error),
``offset_only`` (the simulation's carrier angle offset by 3-6 deg, all derived angles with
it), ``spurious_only`` (the simulation rings at 4p/6p/8p, an under-damped coupling
response the rig lacks), ``control``, and four ``ooc_*`` out-of-catalogue cases:
probe-target out-of-roundness on the sun shaft (4.714p and 3-lobe 14.14p, constant), mains
pickup aliased to a fixed 40 Hz (~ drive current ~ T), a housing structural mode at 19.3 Hz
rung up by broadband mesh roughness (narrow-band random, ~ T^1.2), and an inner-race spall
on one planet bearing (roller-pass order 26.09p and harmonics, ~ load^1.5, through the
float dynamics).

What is deliberately different from a linear phasor model
---------------------------------------------------------
* a resonance: every line passes a 2-DOF anisotropic, gyroscopically coupled float whose
  frequency moves with torque, so a line's gain and phase change from point to point in a
  way no fixed phasor (or phasor x load law) reproduces;
* nonlinear load laws: T^(-1/3) gravity sag, tanh main-bearing clearance, T^0.7 torque arms,
  T^0.6 x cubic crowning law of the coupling, tanh(T) spline saturation, 1/(1 + 0.6 T)
  runout softening, 1/T load-share excess, T^0.5 M_r/(M_r + M_0) pin tilt;
* the coupling's phase turns with 2 x the misalignment direction (set by the non-torque
  load); its lines and the spline's are elliptical (forward + backward components);
* one-line-per-effect fails: five effects share the backward 1p line and are told apart
  only by their operating-point scaling; the structural one also has a forward 1p part;
* the rig's speed ripples (1-2.5 %); every angle is the integral of that speed, so shaft-
  locked lines smear in a fixed-frequency analysis but not in the angle domain.

Output layout: ``OUT/<case>_s<seed>/{measured,simulated}/p<k>.h5`` and ``truth.json``
(``truth["case"]`` is the bare case name, ``truth["seed"]`` the seed).  Every draw comes
from ``np.random.default_rng(seed)`` (gearbox, model, case-level sizes) and
``np.random.default_rng([seed, point])`` (speed ripple, noise), so the measured side is the
same rig in every catalogue case of a seed.

RMS convention (truth.json): vector RMS sqrt(mean(y^2 + z^2)) in um over the record,
*including* the mean (a pin error is a static offset in the carrier frame); the mean-removed
values are given as ``*_ac_um``.  ``model_form_rms_um`` is rig minus model with nothing
withheld (noise-free); ``deliberate_gap_rms_um`` is the withheld effect's RMS (missing / out-
of-catalogue) or the RMS of the deliberate change (mis-sizing, offset, spurious lines), and
``gap_to_model_form_ratio`` their quotient per point.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

GENERATOR = "chaingen"
FS = 100.0
Z_RING, Z_PLANET, Z_SUN, N_PLANETS = 99, 39, 21, 3
ALPHA = np.deg2rad(20.0)
PHI = 2 * np.pi * np.arange(N_PLANETS) / N_PLANETS
R_PLANET = 0.308  # m, planet radius (grc-facts.md)
T_RATED = 360e3  # N m, 100 % torque in NREL's tables
SUN_RATIO = 1 + Z_RING / Z_SUN  # sun angle / carrier angle
SPIN_RATIO = -Z_RING / Z_PLANET  # planet spin relative to carrier / carrier angle
SPALL_ORDER = 9 * (1 + 32 / 225) * Z_RING / Z_PLANET  # NJ2232-like: 18 rollers, d/D = 32/225
N_LOA = np.exp(1j * (PHI + np.pi / 2 - ALPHA))
PRE_ROLL_S = 3.0  # integrate the float through a pre-roll so no start transient is written

EFFECTS = (
    "carrier_runout",
    "gravity",
    "structural_flexibility",
    "main_shaft_bending",
    "gear_coupling_misalignment",
    "sun_spline_coupling",
    "planet_runout",
    "mesh_variation",
    "planet_position_error",
    "row_load_asymmetry",
)
OOC = ("probe_target_runout", "mains_pickup_40hz", "housing_mode_19hz", "planet_bearing_spall")
PARAM_CASES = {
    "param_carrier_runout_x1.4": ("carrier_runout", 1.4),
    "param_planet_runout_x0.5": ("planet_runout", 0.5),
}
CASES: tuple[str, ...] = (
    *(f"missing_{e}" for e in EFFECTS),
    *PARAM_CASES,
    "offset_only",
    "spurious_only",
    "control",
    *(f"ooc_{o}" for o in OOC),
)


def case_kind(case: str) -> str:
    """Contract kind of a case name."""
    if case.startswith("missing_"):
        return "missing_effect"
    if case.startswith("param_"):
        return "parameter_error"
    if case.startswith("ooc_"):
        return "out_of_catalogue"
    return case


# ---------------------------------------------------------------- operating plan


def plan(points: int) -> list[dict]:
    """Torque x non-torque-load plan; speed rises with torque (14.7 to 22.1 rpm)."""
    if points < 2:
        raise ValueError(f"points: expected >= 2 (two torques and two loads), got {points}")
    n_t = max(2, int(np.ceil(points / 3)))
    fr = np.linspace(0.45, 1.0, n_t)
    ntl = (0.0, 200.0, -200.0)
    # diagonals of the torque x load grid first, so any two points differ in both
    combos = sorted(
        ((ti, li) for ti in range(n_t) for li in range(3)), key=lambda c: ((c[1] - c[0]) % 3, c[0])
    )
    out = []
    for k, (ti, li) in enumerate(combos[:points]):
        out.append(
            {
                "file": f"p{k}.h5",
                "torque_kNm": round(float(fr[ti] * T_RATED / 1e3), 3),
                "non_torque_load_kN": ntl[li],
                "carrier_rpm": round(float(14.7 + (22.1 - 14.7) * (fr[ti] - 0.45) / 0.55), 4),
            }
        )
    return out


# ---------------------------------------------------------------- parameters


def _rig_params(rng: np.random.Generator) -> dict:
    u, tau = rng.uniform, 2 * np.pi
    par = {
        "carrier_runout": {"e": u(11, 15), "beta": u(0, tau), "soft": 0.12},
        "gravity": {"g_sun": u(5, 7), "g_shaft": u(2, 3), "expo": -1 / 3, "ang": 0.0},
        "main_shaft_bending": {
            "u0": u(6.5, 8),
            "m_w": u(230e3, 270e3),
            "m_cl": 150e3,
            "psi": u(-0.4, 0.4),
        },
        "structural_flexibility": {
            "s_t": u(6, 8),
            "expo": 0.7,
            "psi_t": u(-0.3, 0.3),
            "s_m": u(3, 4.5),
            "psi_m": u(0, tau),
        },
        "gear_coupling_misalignment": {
            "a0": u(6, 7.5),
            "expo": 0.6,
            "g0": u(0.25, 0.35),
            "chi0": u(0.3, 0.8),
            "c_n": 0.5 / 200,
            "g_c": 0.45,
            "rho": u(0.3, 0.6),
            "kappa": u(0, tau),
            "h4": 0.12,
            "p4": u(0, tau),
        },
        "sun_spline_coupling": {
            "a0": u(5, 7),
            "t_s": 0.35,
            "rho": u(0.2, 0.5),
            "psi": u(0, tau),
            "psi_b": u(0, tau),
            "c_n": 0.25 / 200,
            "h4": 0.15,
            "p4": u(0, tau),
        },
        "planet_runout": {"eps": u(9, 14, 3), "beta": u(0, tau, 3), "soft": 0.6},
        "mesh_variation": {
            "te": u(15, 22, 3),
            "psi": u(0, tau, 3),
            "m_p": u(0.15, 0.3),
            "m_1": u(0.1, 0.2),
            "xi": u(0, tau),
            "law": (0.6, 0.4),
        },
        "planet_position_error": {
            "e": u(13, 18),
            "planet": int(rng.integers(3)),
            "k_res": u(1.9, 2.6),  # kN/um: mesh + bearing stiffness the float leaves
        },
        "row_load_asymmetry": {
            "r0": u(6.5, 8),
            "a0": 0.065,
            "a1": u(0.02, 0.035),
            "xi": u(0, tau),
        },
        "dyn": {
            "fy": 18.0 * u(0.97, 1.03),
            "fz": 21.0 * u(0.97, 1.03),
            "zy": u(0.05, 0.06),
            "zz": u(0.06, 0.07),
            "cross": 0.06,
            "coriolis": True,
        },
    }
    # Equal in-phase TEs cancel at the sun (sum n_i = 0): size the per-planet TEs so that
    # their *difference* (what moves the sun) has a drawn RMS demand, not a chance one.
    mv = par["mesh_variation"]
    a = mv["te"] * np.exp(1j * mv["psi"])
    net = np.sqrt(abs(np.sum(N_LOA * a)) ** 2 + abs(np.sum(N_LOA * a.conj())) ** 2) / 3
    mv["te"] = mv["te"] * u(14, 17) / net
    return par


_LAW_DIFF = {  # the engineer's slightly different load laws (model form, not causes)
    ("gravity", "expo"): -0.29,
    ("planet_runout", "soft"): 0.5,
    ("sun_spline_coupling", "t_s"): 0.35 * 1.1,
    ("gear_coupling_misalignment", "g_c"): 0.45 * 1.02,
    ("gear_coupling_misalignment", "expo"): 0.63,
    ("main_shaft_bending", "m_cl"): 150e3 * 1.03,
    ("structural_flexibility", "expo"): 0.75,
    ("mesh_variation", "law"): (0.62, 0.38),
}
_SIZE_KEYS = {
    "carrier_runout": ["e"],
    "gravity": ["g_sun", "g_shaft"],
    "main_shaft_bending": ["u0"],
    "structural_flexibility": ["s_t", "s_m"],
    "gear_coupling_misalignment": ["a0"],
    "sun_spline_coupling": ["a0"],
    "planet_runout": ["eps"],
    "mesh_variation": ["te"],
    "planet_position_error": ["e", "k_res"],
    "row_load_asymmetry": ["r0", "a1"],
}
_PHASE_KEYS = {
    "carrier_runout": ["beta"],
    "gravity": ["ang"],
    "main_shaft_bending": ["psi"],
    "structural_flexibility": ["psi_t", "psi_m"],
    "gear_coupling_misalignment": ["kappa", "chi0"],
    "sun_spline_coupling": ["psi", "psi_b"],
    "planet_runout": ["beta"],
    "mesh_variation": ["psi", "xi"],
    "planet_position_error": [],
    "row_load_asymmetry": ["xi"],
}


def _model_params(rig: dict, rng: np.random.Generator) -> dict:
    """The engineer's model: ordinary model-form errors on every effect and the float."""
    sim = {k: dict(v) for k, v in rig.items()}
    for eff in EFFECTS:
        for key in _SIZE_KEYS[eff]:
            v = np.asarray(sim[eff][key], float)
            sim[eff][key] = v * (1 + np.clip(rng.normal(0, 0.025, v.shape), -0.06, 0.06))
        for key in _PHASE_KEYS[eff]:
            v = np.asarray(sim[eff][key], float)
            sim[eff][key] = v + np.clip(rng.normal(0, 0.02, v.shape), -0.05, 0.05)
    for (eff, key), val in _LAW_DIFF.items():
        sim[eff][key] = val
    d = sim["dyn"]
    d["fy"] *= 1 + np.clip(rng.normal(0, 0.01), -0.02, 0.02)
    d["fz"] *= 1 + np.clip(rng.normal(0, 0.01), -0.02, 0.02)
    d["zy"] *= 1.2
    d["zz"] *= 1.2
    d["coriolis"] = False
    return sim


# ---------------------------------------------------------------- kinematics


def _speed(rng: np.random.Generator, rpm0: float, n: int, n_pre: int) -> tuple:
    """Rippled carrier speed (rpm), time (s, 0 at first written sample) and carrier angle."""
    t = (np.arange(n + n_pre) - n_pre) / FS
    ripple = np.zeros_like(t)
    for _ in range(3):
        ripple += rng.uniform(0.3, 1.0) * np.sin(
            2 * np.pi * rng.uniform(0.02, 0.15) * t + rng.uniform(0, 2 * np.pi)
        )
    ripple *= rng.uniform(0.01, 0.025) / np.max(np.abs(ripple))
    rpm = rpm0 * (1 + ripple)
    omega = rpm * 2 * np.pi / 60
    theta = np.concatenate(([0.0], np.cumsum(0.5 * (omega[1:] + omega[:-1]) / FS)))
    return t, rpm, theta - theta[n_pre], ripple


def _angles(theta_c: np.ndarray, offset: float) -> dict:
    """Angles and their unit phasors (one complex exponential per shaft, powers reused)."""
    th = theta_c + offset
    ec = np.exp(1j * th)
    return {
        "c": th,
        "ec": ec,
        "hz": ec.conj(),  # hz: housing-fixed vector -> carrier frame
        "es2": np.exp(2j * SUN_RATIO * th),
        "ep": np.exp(1j * SPIN_RATIO * th),
        "em": np.exp(1j * Z_RING * th),
    }


def _op_scalars(op: dict, par: dict) -> dict:
    tr = op["torque_kNm"] * 1e3 / T_RATED
    ntl = op["non_torque_load_kN"]
    m_r = par["main_shaft_bending"]["m_w"] + 0.62 * ntl * 1e3
    gc = par["gear_coupling_misalignment"]
    gam = gc["g0"] * np.exp(1j * gc["chi0"]) + 1j * gc["c_n"] * ntl
    return {"tr": tr, "ntl": ntl, "m_r": m_r, "gam": gam}


# ---------------------------------------------------------------- the chain: demands


def _cos(ph: np.ndarray, shift) -> np.ndarray:
    """cos(angle + shift) from the angle's unit phasor."""
    return (ph * np.exp(1j * shift)).real


def _demands(par: dict, ang: dict, op: dict, effects) -> dict:
    """Kinematic demand on the sun (complex um, carrier frame) of each requested effect."""
    s = _op_scalars(op, par)
    tr, m_r, hz, ec = s["tr"], s["m_r"], ang["hz"], ang["ec"]
    out: dict[str, np.ndarray] = {}
    for eff in effects:
        p = par[eff]
        if eff == "carrier_runout":
            a = p["e"] * np.cos(ALPHA) * (1 - p["soft"] * tr**0.5)
            w = a * np.exp(1j * (p["beta"] + ALPHA)) * hz
        elif eff == "gravity":
            w = -1j * np.exp(1j * p["ang"]) * (p["g_sun"] * tr ** p["expo"] + p["g_shaft"]) * hz
        elif eff == "main_shaft_bending":
            x = m_r / p["m_cl"]
            u = p["u0"] * (0.6 * np.tanh(x) + 0.4 * x)
            w = 1j * np.exp(1j * p["psi"]) * u * hz
        elif eff == "structural_flexibility":
            w = p["s_t"] * tr ** p["expo"] * np.exp(1j * p["psi_t"]) * hz
            w = w + p["s_m"] * (m_r / 250e3) * np.exp(1j * p["psi_m"]) * ec
        elif eff == "gear_coupling_misalignment":
            g = abs(s["gam"]) / p["g_c"]
            chi = np.angle(s["gam"])
            a = p["a0"] * tr ** p["expo"] * (g + g**3 / 3)
            e2 = ec * ec * np.exp(-2j * chi)  # exp(2i(theta_c - chi)): turns with the NTL
            w = a * (e2 + p["rho"] * np.exp(1j * p["kappa"]) * e2.conj())
            w = w + a * p["h4"] * g**2 * np.exp(1j * p["p4"]) * e2 * e2
        elif eff == "sun_spline_coupling":
            a = p["a0"] * np.tanh(tr / p["t_s"]) / np.tanh(1 / p["t_s"])
            sh = p["psi"] + 2 * np.arctan(p["c_n"] * s["ntl"] / 0.3)
            e = ang["es2"] * np.exp(1j * sh)
            w = a * (e + p["rho"] * np.exp(-1j * p["psi_b"]) * e.conj())
            w = w + a * p["h4"] * np.exp(1j * p["p4"]) * e * e
        elif eff == "planet_runout":
            k = (1 + p["soft"]) / (1 + p["soft"] * tr)
            w = sum(
                N_LOA[i]
                * (2 / 3)
                * k
                * p["eps"][i]
                * _cos(ang["ep"], p["beta"][i] - np.angle(N_LOA[i]))
                for i in range(3)
            )
        elif eff == "mesh_variation":
            law = p["law"][0] + p["law"][1] * tr
            w = sum(
                N_LOA[i]
                * (2 / 3)
                * law
                * p["te"][i]
                * (1 + p["m_p"] * _cos(ang["ep"], i) + p["m_1"] * _cos(ec, PHI[i] + p["xi"]))
                * _cos(ang["em"], p["psi"][i])
                for i in range(3)
            )
        elif eff == "planet_position_error":
            j = p["planet"]
            w = np.full(hz.shape, N_LOA[j] * (2 / 3) * p["e"] * np.cos(ALPHA))
        elif eff == "row_load_asymmetry":
            amp = p["r0"] * tr**0.5 * (m_r / (m_r + 100e3)) / (250 / 350)
            w = sum(N_LOA[i] * (2 / 3) * amp * _cos(ec, PHI[i] + p["xi"]) for i in range(3))
        else:
            raise KeyError(eff)
        out[eff] = np.asarray(w, complex)
    return out


def _pin_excess_n(p: dict) -> float:
    """Load excess (N) of the pin-error planet: the part of its mesh-line error e cos(alpha)
    that the float cannot take up, times the residual stiffness; torque-independent, so
    K_gamma - 1 falls as 1/T."""
    return float(p["k_res"] * 1e3 * p["e"] * np.cos(ALPHA))


def _load_terms(par: dict, ang: dict, op: dict, effects) -> tuple:
    """Relative planet-load variation (3, n), pin excess (3,) in N, row split a (3, n)."""
    s = _op_scalars(op, par)
    tr, m_r, ec = s["tr"], s["m_r"], ang["ec"]
    n = ec.size
    # complex 1p load-cycle coefficient common to all planets (planet i adds PHI[i])
    z1 = 0j
    if "carrier_runout" in effects:
        z1 += 0.03 * (par["carrier_runout"]["e"] / 13) * np.exp(1j * par["carrier_runout"]["beta"])
    if "gravity" in effects:
        z1 += 0.006 / max(tr, 0.2) * 1j
    if "main_shaft_bending" in effects:
        z1 += 0.03 * (m_r / 250e3) * np.exp(1j * par["main_shaft_bending"]["psi"])
    if "structural_flexibility" in effects:
        z1 += 0.01 * tr * np.exp(1j * par["structural_flexibility"]["psi_t"])
    rel = np.empty((3, n))
    row = np.full((3, n), 0.01)  # the model's own slight upwind bias (paper, Fig. 12)
    excess = np.zeros(3)
    for i in range(3):
        ci = ec * np.exp(1j * PHI[i])
        rel[i] = (ci * z1).real
        if "planet_runout" in effects:
            rel[i] += 0.01 * _cos(ang["ep"], par["planet_runout"]["beta"][i])
        if "row_load_asymmetry" in effects:
            p = par["row_load_asymmetry"]
            row[i] = p["a0"] * tr**0.2 + p["a1"] * (m_r / 250e3) * _cos(ci, p["xi"])
    if "planet_position_error" in effects:
        p = par["planet_position_error"]
        df = _pin_excess_n(p)
        excess[:] = -df / 2
        excess[p["planet"]] = df
    return rel, excess, row


# ---------------------------------------------------------------- float dynamics


def float_response(u: np.ndarray, dyn: dict, tr: float, rpm: float) -> np.ndarray:
    """2-DOF floating-sun response (complex um) to the kinematic demand u (complex um).

    m x'' + (C + G) x' + (K - m W^2) x = K u in the rotating carrier frame, K anisotropic
    with a cross term, G the Coriolis term of the carrier's mean spin W.  Exact
    first-order-hold recursion on the diagonalised state space, one lfilter per mode.
    """
    from scipy.signal import lfilter

    sc = max(tr, 0.2) ** 0.25
    wy, wz = 2 * np.pi * dyn["fy"] * sc, 2 * np.pi * dyn["fz"] * sc
    k = np.array([[wy**2, dyn["cross"] * wy * wz], [dyn["cross"] * wy * wz, wz**2]])
    c = np.diag([2 * dyn["zy"] * wy, 2 * dyn["zz"] * wz])
    keff = k.copy()
    if dyn["coriolis"]:
        om = rpm * 2 * np.pi / 60
        c = c + 2 * om * np.array([[0.0, -1.0], [1.0, 0.0]])
        keff = keff - om**2 * np.eye(2)
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-keff, -c]])
    b = np.vstack([np.zeros((2, 2)), k])
    lam, v = np.linalg.eig(a)
    bm = np.linalg.solve(v, b)  # modal input matrix (4, 2)
    h = 1 / FS
    # real input (u_y, u_z) -> modal force = bm[m, 0] u_y + bm[m, 1] u_z, from complex u:
    x = np.zeros(u.size, complex)
    for m in np.argsort(-lam.imag)[:2]:  # one of each conjugate pair, doubled below
        lm = lam[m]
        e = np.exp(lm * h)
        p1 = (e - 1) / lm
        p2 = (e - 1 - lm * h) / (lm**2 * h)
        cp, cm = 0.5 * (bm[m, 0] - 1j * bm[m, 1]), 0.5 * (bm[m, 0] + 1j * bm[m, 1])
        q = lfilter([p2, p1 - p2], [1.0, -e], cp * u + cm * u.conj())
        y = 2 * (v[0, m] * q).real
        z = 2 * (v[1, m] * q).real
        x += y + 1j * z
    return x


# ---------------------------------------------------------------- out-of-catalogue effects


def _ooc(name: str, par: dict, ang: dict, op: dict, t: np.ndarray, rng) -> tuple:
    """(demand through the float, direct probe reading) of an out-of-catalogue effect."""
    tr = op["torque_kNm"] * 1e3 / T_RATED
    zero = np.zeros(t.size, complex)
    if name == "probe_target_runout":  # target band on the sun shaft, read by fixed probes
        rel = (SUN_RATIO - 1) * ang["c"]
        e1, l3, a1, a3 = par["ooc"]["target"]
        y = e1 * np.cos(-rel - a1) + l3 * np.cos(3 * (-rel) - a3)
        z = e1 * np.cos(np.pi / 2 - rel - a1) + l3 * np.cos(3 * (np.pi / 2 - rel) - a3)
        return zero, y + 1j * z
    if name == "mains_pickup_40hz":  # 60 Hz sampled at 100 Hz, drive current ~ torque
        amp, ph = par["ooc"]["mains"]
        drift = np.cumsum(rng.normal(0, 2e-3, t.size))
        a = amp * (0.3 + 0.7 * tr)
        return zero, a * np.cos(2 * np.pi * 40.0 * t + ph + drift) * (1 + 0.6j)
    if name == "housing_mode_19hz":  # narrow-band random ringing of a housing mode
        from scipy.signal import lfilter

        f0, zeta = 19.3, 0.02
        r = np.exp(-zeta * 2 * np.pi * f0 / FS)
        den = [1, -2 * r * np.cos(2 * np.pi * f0 * np.sqrt(1 - zeta**2) / FS), r * r]
        nb = lfilter([1.0], den, rng.normal(size=(2, t.size)), axis=1)
        nb /= np.sqrt(np.mean(nb**2, axis=1, keepdims=True))
        a = par["ooc"]["housing"] * tr**1.2
        return zero, a * (nb[0] * 0.8 + 1j * (0.6 * nb[0] + 0.8 * nb[1]))
    if name == "planet_bearing_spall":  # inner-race spall, impacts at the roller-pass order
        j, amp, phs = par["ooc"]["spall"]
        th = SPALL_ORDER * ang["c"]
        pulse = sum(np.exp(-0.3 * (h - 1)) * np.cos(h * th + phs[h - 1]) for h in range(1, 5))
        return N_LOA[j] * amp * tr**1.5 * pulse, zero
    raise KeyError(name)


def _noise(rng, n: int) -> np.ndarray:
    """Probe noise (complex um): AR(2) coloured + ~1/f (three AR(1)) + white."""
    from scipy.signal import lfilter

    out = []
    for _ in range(2):
        r, f0 = rng.uniform(0.97, 0.99), rng.uniform(0.5, 2.0)
        ar2 = lfilter([1.0], [1, -2 * r * np.cos(2 * np.pi * f0 / FS), r * r], rng.normal(size=n))
        ar2 *= rng.uniform(0.15, 0.25) / np.std(ar2)
        pink = sum(
            lfilter([1.0], [1, -pole], rng.normal(size=n)) * np.sqrt(1 - pole**2)
            for pole in (0.9, 0.99, 0.999)
        )
        pink *= rng.uniform(0.1, 0.2) / np.std(pink)
        out.append(ar2 + pink + rng.normal(0, rng.uniform(0.15, 0.3), n))
    return out[0] + 1j * out[1]


def _rms(w: np.ndarray, ac: bool = False) -> float:
    if ac:
        w = w - w.mean()
    return float(np.sqrt(np.mean(np.abs(w) ** 2)))


# ---------------------------------------------------------------- writing


def _write_run(
    path: Path, source: str, op: dict, t, y_um, z_um, rpm, torque, bend, f_n, case, desc
) -> None:
    import h5py

    si = source == "simulated"  # the model exports SI, the rig's exporter um / kN m / kN
    s_len, s_unit = (1e-6, "m") if si else (1.0, "um")
    m_fac, m_unit = (1.0, "N·m") if si else (1e-3, "kN·m")
    f_fac, f_unit = (1.0, "N") if si else (1e-3, "kN")
    with h5py.File(path, "w") as h:
        h.attrs.update(
            {
                "format": "orbitsr-run",
                "format_version": 1,
                "sample_rate_hz": FS,
                "source": source,
                "non_torque_load_kN": float(op["non_torque_load_kN"]),
                "test_case": f"{op['torque_kNm']:.0f} kN·m, "
                f"{op['non_torque_load_kN']:+.0f} kN, {case}",
                "description": desc,
            }
        )
        g = h.create_group("gearbox")
        g.attrs.update(
            {
                "ring_teeth": Z_RING,
                "planet_teeth": Z_PLANET,
                "sun_teeth": Z_SUN,
                "n_planets": N_PLANETS,
                "pressure_angle_deg": 20.0,
                "planet_angles_deg": [0.0, 120.0, 240.0],
                "planet_names": ["A", "B", "C"],
            }
        )
        sun = h.create_group("sun")
        sun.attrs["frame"] = "carrier"
        for name, arr in (("y", y_um), ("z", z_um)):
            sun.create_dataset(name, data=np.asarray(arr * s_len, np.float64)).attrs["units"] = (
                s_unit
            )
        h.create_dataset("speed/main_shaft", data=rpm.astype(np.float32)).attrs["units"] = "rpm"
        h.create_dataset("time", data=t).attrs["units"] = "s"
        ld = h.create_group("loads")
        ld.attrs["bending_frame"] = "rotating"
        for name, arr in (("torque", torque), ("bending_y", bend.real), ("bending_z", bend.imag)):
            ld.create_dataset(name, data=(arr * m_fac).astype(np.float32)).attrs["units"] = m_unit
        h.create_dataset("planet_bearing/tangential", data=(f_n * f_fac).astype(np.float32)).attrs[
            "units"
        ] = f_unit


# ---------------------------------------------------------------- line bookkeeping


def catalogued_orders() -> np.ndarray:
    """Carrier-frame orders (x carrier speed) where catalogued effects put lines."""
    spin, sun2 = abs(SPIN_RATIO), 2 * SUN_RATIO
    base = [0, 1, 2, 4, 6, 8, spin, 2 * spin, sun2, 2 * sun2]
    mesh = [Z_RING + s for s in (0, -1, 1, -spin, spin, -2 * spin, 2 * spin)]
    return np.array(sorted(base + mesh))


def ooc_lines(name: str, rpm: float) -> tuple:
    """(orders, fixed frequencies in Hz) of an out-of-catalogue effect's lines."""
    if name == "probe_target_runout":
        return np.array([SUN_RATIO - 1, 3 * (SUN_RATIO - 1)]), np.array([])
    if name == "mains_pickup_40hz":
        return np.array([]), np.array([40.0])
    if name == "housing_mode_19hz":
        return np.array([]), np.array([19.3])
    if name == "planet_bearing_spall":
        return SPALL_ORDER * np.arange(1, 5), np.array([])
    raise KeyError(name)


# ---------------------------------------------------------------- one case


def _case_params(seed: int) -> tuple:
    """Rig, model and case-level draws of one seed (the same gearbox for every case)."""
    rng = np.random.default_rng(seed)
    rig = _rig_params(rng)
    u, tau = rng.uniform, 2 * np.pi
    rig["ooc"] = {
        "target": (u(4, 6), u(1.5, 2.5), u(0, tau), u(0, tau)),
        "mains": (u(6, 8), u(0, tau)),
        "housing": u(8, 10),
        "spall": (int(rng.integers(3)), u(4, 6), u(0, tau, 4)),
    }
    sim = _model_params(rig, rng)
    extra = {
        "offset_rad": float(np.deg2rad(u(3, 6)) * rng.choice([-1, 1])),
        "spurious": (u(3, 4.5), u(1.5, 2.5), u(0.8, 1.2), u(0, tau, 3)),
        "gauge_cal": 1 + rng.normal(0, 0.02, (3, 2, 2)),
    }
    return rig, sim, extra


def _spurious(extra: dict, sim: dict, ang: dict, op: dict) -> np.ndarray:
    a4, a6, a8, ph = extra["spurious"]
    g = abs(_op_scalars(op, sim)["gam"]) / sim["gear_coupling_misalignment"]["g0"]
    c = ang["c"]
    return g * (
        a4 * np.exp(1j * (4 * c + ph[0]))
        + a6 * np.exp(-1j * (6 * c + ph[1]))
        + a8 * np.exp(1j * (8 * c + ph[2]))
    )


def _loads(par, ang, op, effects, torque, w_gc, cal, rng) -> tuple:
    rel, excess, row = _load_terms(par, ang, op, effects)
    f_mean = torque / (3 * R_PLANET)
    f_pl = f_mean[None, :] * (1 + rel) + excess[:, None]  # (3, n)
    rows = np.stack([f_pl * (0.5 + row), f_pl * (0.5 - row)], axis=1)  # (3, 2, n)
    gauges = 0.5 * rows[:, :, None, :] * cal[:, :, :, None]  # (3, 2, 2, n)
    f_n = np.moveaxis(gauges, -1, 0)
    m_r = _op_scalars(op, par)["m_r"]
    bend = m_r * ang["hz"] + 1.5e3 * w_gc
    if rng is not None:
        f_n = f_n + rng.normal(0, 400.0, f_n.shape)
        bend = bend + rng.normal(0, 1.5e3, bend.size) + 1j * rng.normal(0, 1.5e3, bend.size)
    return f_n, bend


def _describe(case: str, extra: dict) -> tuple:
    kind = case_kind(case)
    if kind == "missing_effect":
        e = case[len("missing_") :]
        return e, True, None, f"The model lacks {e} entirely; the rig has it."
    if kind == "parameter_error":
        e, f = PARAM_CASES[case]
        return None, True, {"effect": e, "factor": f}, f"The model has {e} sized x{f}."
    if kind == "offset_only":
        return (
            None,
            True,
            None,
            (
                f"The model's carrier angle (and every angle derived from it) "
                f"is offset by {np.rad2deg(extra['offset_rad']):+.2f} deg."
            ),
        )
    if kind == "spurious_only":
        return (
            None,
            True,
            None,
            (
                "The model rings at 4p/6p/8p (an under-damped coupling "
                "response, amplitude ~ misalignment) that the rig damps."
            ),
        )
    if kind == "control":
        return None, True, None, "Only the ordinary model-form errors."
    o = case[len("ooc_") :]
    return o, False, None, OOC_DOC[o]


OOC_DOC = {
    "probe_target_runout": "Probe target band on the sun shaft out of round (eccentricity 4-6 "
    "um + 3-lobe 1.5-2.5 um): the probes read 4.714p and 14.14p (sun relative to carrier), "
    "constant with load, not a sun motion.",
    "mains_pickup_40hz": "Electrical pickup of 60 Hz mains aliased to a fixed 40.0 Hz (100 Hz "
    "sampling), amplitude ~ drive current (0.3 + 0.7 T/T_r), slowly wandering phase; not "
    "shaft-locked.",
    "housing_mode_19hz": "A housing structural mode at 19.3 Hz (2 % damping) rung up by "
    "broadband mesh roughness: narrow-band random motion, RMS ~ (T/T_r)^1.2; not shaft-locked.",
    "planet_bearing_spall": "Inner-race (pin) spall on one planet bearing: impacts at the "
    f"roller-pass order {SPALL_ORDER:.3f}p and 3 harmonics along that planet's line of "
    "action, ~ (T/T_r)^1.5, through the float dynamics (2nd harmonic near the float mode).",
}


def make_case(
    out_dir: Path, case: str, seed: int, seconds: float = 300.0, points: int = 9
) -> Path:
    """Write one case (measured + simulated runs for every point, truth.json); return its dir."""
    if case not in CASES:
        raise ValueError(f"case: expected one of {CASES}, got {case!r}")
    rig, sim, extra = _case_params(seed)
    kind = case_kind(case)
    withheld, catalogued, mis_sized, desc = _describe(case, extra)
    sim_case = {k: dict(v) if isinstance(v, dict) else v for k, v in sim.items()}
    if mis_sized:
        e = mis_sized["effect"]
        for key in _SIZE_KEYS[e]:
            sim_case[e][key] = np.asarray(sim[e][key]) * mis_sized["factor"]
    case_effects = [e for e in EFFECTS if not (kind == "missing_effect" and e == withheld)]
    offset = extra["offset_rad"] if kind == "offset_only" else 0.0
    case_dir = Path(out_dir) / f"{case}_s{seed}"
    for side in ("measured", "simulated"):
        (case_dir / side).mkdir(parents=True, exist_ok=True)
    n, n_pre = round(seconds * FS), int(PRE_ROLL_S * FS)
    ops = plan(points)
    acc: dict[str, list] = {k: [] for k in ("w", "w_ac", "mf", "mf_ac", "gap", "noise", "fmode")}
    for k, op in enumerate(ops):
        rng_pt = np.random.default_rng([seed, k])
        t, rpm, theta, ripple = _speed(rng_pt, op["carrier_rpm"], n, n_pre)
        tr = op["torque_kNm"] * 1e3 / T_RATED
        rpm0 = op["carrier_rpm"]
        ang = _angles(theta, 0.0)
        dem = _demands(rig, ang, op, EFFECTS)
        x_rig = float_response(sum(dem.values()), rig["dyn"], tr, rpm0)
        dem_ref = _demands(sim, ang, op, EFFECTS)
        x_ref = float_response(sum(dem_ref.values()), sim["dyn"], tr, rpm0)
        ang_case = _angles(theta, offset) if offset else ang
        if kind in ("missing_effect", "parameter_error", "offset_only"):
            if kind == "offset_only":
                dem_case = _demands(sim_case, ang_case, op, case_effects)
            else:  # every size key enters its demand linearly: no need to recompute
                dem_case = {e: dem_ref[e] for e in case_effects}
                if mis_sized:
                    dem_case[mis_sized["effect"]] = (
                        dem_case[mis_sized["effect"]] * mis_sized["factor"]
                    )
            x_sim = float_response(sum(dem_case.values()), sim["dyn"], tr, rpm0)
        else:
            dem_case, x_sim = dem_ref, x_ref
        if kind == "spurious_only":
            x_sim = x_sim + _spurious(extra, sim, ang, op)
        x_ooc = np.zeros_like(x_rig)
        if kind == "out_of_catalogue":
            rng_o = np.random.default_rng([seed, k, 1000 + OOC.index(withheld)])
            via, direct = _ooc(withheld, rig, ang, op, t, rng_o)
            x_ooc = direct + (float_response(via, rig["dyn"], tr, rpm0) if np.any(via) else 0)
        noise = _noise(rng_pt, n)
        win = slice(n_pre, None)
        if kind == "missing_effect":
            x_w = float_response(dem[withheld], rig["dyn"], tr, rpm0)[win]
        elif kind == "out_of_catalogue":
            x_w = x_ooc[win]
        else:
            x_w = np.zeros(n, complex)
        meas = x_rig[win] + x_ooc[win] + noise
        acc["w"].append(_rms(x_w))
        acc["w_ac"].append(_rms(x_w, ac=True))
        acc["mf"].append(_rms(x_rig[win] - x_ref[win]))
        acc["mf_ac"].append(_rms(x_rig[win] - x_ref[win], ac=True))
        acc["gap"].append(
            _rms(x_w)
            if kind in ("missing_effect", "out_of_catalogue")
            else _rms(x_sim[win] - x_ref[win])
        )
        acc["noise"].append(_rms(noise))
        acc["fmode"].append(
            [
                round(rig["dyn"]["fy"] * max(tr, 0.2) ** 0.25, 3),
                round(rig["dyn"]["fz"] * max(tr, 0.2) ** 0.25, 3),
            ]
        )
        torque = op["torque_kNm"] * 1e3 * (1 + 0.8 * np.roll(ripple, 20))
        cal = extra["gauge_cal"]
        gc = "gear_coupling_misalignment"
        f_m, b_m = _loads(rig, ang, op, EFFECTS, torque, dem[gc], cal, rng_pt)
        f_s, b_s = _loads(
            sim_case,
            ang_case,
            op,
            case_effects,
            torque,
            dem_case.get(gc, np.zeros(n + n_pre)),
            np.ones((3, 2, 2)),
            None,
        )
        rpm_meas = rpm + rng_pt.normal(0, 0.005, rpm.size)
        tq_meas = torque + rng_pt.normal(0, 300.0, torque.size)
        label = f"chaingen {case} seed {seed}"
        _write_run(
            case_dir / "measured" / op["file"],
            "measured",
            op,
            t[win],
            meas.real,
            meas.imag,
            rpm_meas[win],
            tq_meas[win],
            b_m[win],
            f_m[win],
            case,
            f"{label}: rig (all physics, probe noise)",
        )
        _write_run(
            case_dir / "simulated" / op["file"],
            "simulated",
            op,
            t[win],
            x_sim[win].real,
            x_sim[win].imag,
            rpm[win],
            torque[win],
            b_s[win],
            f_s[win],
            case,
            f"{label}: engineer's model",
        )
    w, mf = np.array(acc["w"]), np.array(acc["mf"])
    truth = {
        "generator": GENERATOR,
        "case": case,
        "kind": kind,
        "withheld": withheld,
        "catalogued": catalogued,
        "mis_sized": mis_sized,
        "offset_rad": offset,
        "points": ops,
        "withheld_rms_um": [round(x, 4) for x in w],
        "model_form_rms_um": [round(x, 4) for x in mf],
        "noise_rms_um": round(float(np.mean(acc["noise"])), 4),
        "description": desc,
        "seed": seed,
        "seconds": seconds,
        "rms_definition": "vector RMS sqrt(mean(y^2+z^2)) in um over the written record, "
        "mean included; *_ac_um: mean removed",
        "withheld_ac_rms_um": [round(x, 4) for x in acc["w_ac"]],
        "model_form_ac_rms_um": [round(x, 4) for x in acc["mf_ac"]],
        "deliberate_gap_rms_um": [round(x, 4) for x in acc["gap"]],
        "gap_to_model_form_ratio": [round(g / m, 3) for g, m in zip(acc["gap"], mf, strict=True)],
        "gap_to_model_form_ratio_min": round(float(np.min(np.array(acc["gap"]) / mf)), 3),
        "noise_rms_per_point_um": [round(x, 4) for x in acc["noise"]],
        "float_mode_hz_rig": acc["fmode"],
        "pin_error_planet": "ABC"[rig["planet_position_error"]["planet"]],
        "pin_error_kgamma_minus_1_at_rated": round(
            _pin_excess_n(rig["planet_position_error"]) * 3 * R_PLANET / T_RATED, 5
        ),
        "sides": {
            "measured": "um, rpm, kN·m, kN; probe noise; speed ripple",
            "simulated": "m, rpm, N·m, N; noise-free; same speed/torque input",
        },
    }
    (case_dir / "truth.json").write_text(json.dumps(truth, indent=1))
    return case_dir


def make_suite(
    out_dir: Path, seeds: int = 1, seconds: float = 300.0, points: int = 9
) -> list[Path]:
    """Write every case for seeds 0..seeds-1; return the case directories."""
    return [make_case(Path(out_dir), c, s, seconds, points) for s in range(seeds) for c in CASES]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description="chaingen: kinematic-chain + dynamic-sun "
        "gap-benchmark campaigns (run-format v1)"
    )
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--seconds", type=float, default=300.0)
    ap.add_argument("--points", type=int, default=9)
    a = ap.parse_args(argv)
    for d in make_suite(a.out, a.seeds, a.seconds, a.points):
        print(d)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
