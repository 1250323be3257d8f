"""forcegen: an independent gap-benchmark campaign generator (time-domain force balance).

Purpose
-------
Judge orbitsr's sim-to-real gap diagnosis on campaigns made by a model form orbitsr does
not share.  Nothing here is a sum of fixed-amplitude phasors: at every sample the floating
sun's quasi-static equilibrium is solved, and every line in the orbit is whatever that
solution makes of the geometric errors and forces fed into it.

Run ``python tests/independent/forcegen.py --out DIR`` (all cases, seed 0, 9 points, 300 s
at 100 Hz; 1.1 GB, about a minute) or call :func:`make_suite` / :func:`make_case`.

Physics (GRC 750 kW planetary stage: sun 21 / planet 39 / ring 99, 3 planets at 0/120/240°
measured from the +Y probe axis towards +Z, α = 20°, module 10 mm, helix 7.5°)
----------------------------------------------------------------------------------------
Frames: Y horizontal, Z vertical up; the carrier turns from +Y towards +Z; the probes are on
the carrier (``/sun`` attribute ``frame = "carrier"``), so u = (y, z) is the sun centre
relative to the carrier, in carrier axes.  A housing-fixed vector v appears in carrier axes
as R(-θc)·v.  Sun angle θs = (1 + 99/21)·θc (absolute), planet spin relative to the
carrier θp = -(99/39)·θc, tooth-mesh phase 99·θc.  θc is the trapezoidal integral of the
written ``/speed/main_shaft`` from t = 0 (run-format.md), so it carries the speed ripple.

Unknowns per sample: u (2) and the sun's tangential wind-up q (1).  Mesh i (effective
series sun-mesh + planet-bearing + ring-mesh stiffness k_i) has compression
δ_i = n_i·u + q + e_i, force F_i = k_i·δ_i, with n_i the sun-planet line of action.
Equilibrium:  Σ F_i n_i + k_s (u + d) = f   and   Σ F_i = W = T / (5.714 · r_b),
a 3×3 linear system per sample (solved in closed form, vectorised).  k_s (4.5e8 N/m, against
k ≈ 1.2e9 N/m per mesh at rated torque) is the sun spline's
radial stiffness pulling the sun towards the housing-fixed intermediate-shaft axis, which
is why the float is imperfect and a pinhole error changes the load share.
The mesh stiffness stiffens with load, k ∝ (T/T_rated)^0.25.

Catalogued effects (the names orbitsr uses) and how each enters:
  carrier_runout          ring centre offset from the carrier axis (housing-fixed, 18–28 µm),
                          softening with torque 1/(1 + 0.25·T/T_r); enters the ring meshes
                          e_i += m_i·d and the spline spring.
  gravity                 sun+shaft weight (180 kg) as a force on the sun, carrier sag on its
                          bearings (6–9 µm, housing-fixed, down) into the ring meshes, and
                          each planet's weight in its bearing's tangential load (1p cycling).
  main_shaft_bending      vertical rotor force (non-torque load − assembled weight) × arm
                          bends the main shaft: carrier offset d = 8 µm·tanh(|M|/120 kN·m)
                          + 4e-11·|M| (clearance then elastic), ~vertical, sign of M.
  structural_flexibility  carrier rim ovalisation under the rotor moment and torque (2-lobe,
                          housing-fixed, ∝ ((|M| + 60 kN·m)/M_ref)^0.6 (0.4 + 0.6 T/T_r)^0.5)
                          displacing the pins along their lines of action: a 2p line whose
                          phase does NOT turn with the load.
  gear_coupling_misalignment  the dyno gear coupling's residual friction moment
                          M_c ∝ T·(|γ|/γ_ref)^0.9 at 2·θc − 2·ψ_γ in the shaft frame, where
                          the misalignment γ = γ0 + g·L turns with the non-torque load L: the
                          phase of the 2p line turns with L.  Also in the bending gauges.
  sun_spline_coupling     spline friction force on the sun ∝ (T/T_r)^0.7 (elliptical, at
                          2·θs − 2·ψ_s: twice the ABSOLUTE sun angle, in carrier axes), whose
                          misalignment direction ψ_s turns with L.
  planet_runout           each planet's eccentricity (11–17 µm) along its line of action
                          at θp.
  mesh_variation          per-planet transmission error at 99·θc and per-planet mesh-stiffness
                          ripple (4–14 %) multiplying the whole mesh deflection: this makes
                          the mesh line and its sidebands with every other error.
  planet_position_error   planet C's pin 30–45 µm tangentially out of place: the sun's offset
                          (DC in carrier axes) and, because the spline restrains the float,
                          a constant excess force on C, i.e. a load share excess ∝ ~1/T
                          (Kγ_C 1.03–1.08).  Its orbit signature is that static offset
                          (~12 µm); what moves (≈0.2 µm, via the mesh-stiffness ripple) is
                          below the model-form level, so the bearing gauges carry it.
  row_load_asymmetry      upwind share 0.5 + a_i, a_i = 0.065·(T_r/T)^0.3 + 0.05·
                          ((|M| + 100 kN·m test-equipment moment)/M_ref)^0.5
                          ·cos(θc + φ_i − ψ_M): upwind rows carry ~30 % more at rated
                          torque (GRC); the axial shift of each mesh load tilts the sun,
                          which the probes (upwind of the mesh) see as motion.

Out-of-catalogue effects (measured side only, never on a catalogued line with a catalogued
scaling): carrier_bearing_outer_race_defect (BPFO 17.86 orders, 3 harmonics, ∝ bearing
load^1.1), drive_pickup_40hz (fixed 40 Hz in both probes, ∝ 0.3 + 0.7·T/T_r, not an orbit),
housing_mode_27hz (narrow-band random response of a 27.3 Hz, ζ = 1.5 % housing mode, ∝
(T/T_r)^1.5), probe_target_three_lobe (3-lobe target fixed to the sun: 3 × the sun's speed
relative to the carrier, 14.14 orders, load independent, Z lags Y by 3·90°),
planet_cage_eccentricity (roller-set eccentricity at the cage speed, 0.56 × planet spin,
∝ planet load^0.5).

The engineer's model (simulated side) is the same stage solved the same way, with ordinary
model-form errors: every effect's size × (1 ± ≤6 %, σ 3 %), its phase ± ≤0.05 rad
(σ 0.025), mesh stiffness ± 4 %, spline stiffness ± 8 %, spline exponent 0.75 instead of 0.7,
coupling exponent 0.95 instead of 0.9, an algebraic clearance law x/√(1+x²) for the main
shaft instead of tanh x, row exponent 0.25 instead of 0.3.  Together these make 0.7–1.9 µm
RMS of measured − simulated, against 3–20 µm for a withheld catalogued effect.  It is
driven by the measured speed and torque (as GRC models are), writes no probe noise but
0.02 µm solver jitter, and its gauges are ideal.

Measured side: AR(1) probe noise (ρ = 0.995, 0.5 µm) plus 0.3 µm white, 1–3 % slow speed
ripple (three sines, 0.01–0.12 Hz), torque ripple, gauge gains and noise.

Cases: missing_<effect> for the ten catalogued effects, param_carrier_runout_x1p4,
param_planet_runout_x0p5, offset_angle_5deg, spurious_even_harmonics (model rings at 4p and
6p), control, and ooc_<name> for the five out-of-catalogue effects.

Every draw comes from ``np.random.default_rng([seed, crc32(case)])``: deterministic, and a
case keeps its draws when cases are added.

RMS figures in truth.json are over both axes, sqrt(mean(dy² + dz²)/2), noise-free, mean
included (the probes are zeroed at assembly, so the sun's static offset is measured); the
``*_ac_um`` companions remove each axis's mean.

What is deliberately different from a linear phasor model: amplitudes come out of a
solved force balance with time-varying stiffness (products make sidebands), several load
laws are nonlinear (T^0.7, T^0.25 stiffness, tanh clearance, |γ|^0.9, 1/T load share),
the coupling phase turns with load, the spline line is tied to the absolute sun angle,
the speed ripples, and the noise is coloured.
"""

from __future__ import annotations

import argparse
import json
import math
import time
import zlib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

NAME = "forcegen"
FS = 100.0
RING, PLANET, SUN, NPL = 99, 39, 21, 3
ALPHA = math.radians(20.0)
PHI = np.radians([0.0, 120.0, 240.0])
RATIO = 1.0 + RING / SUN  # carrier → sun speed
T_RATED = 325e3  # N·m, 750 kW at 22.1 rpm (grc-facts.md)
R_BASE = SUN * 0.010 / math.cos(math.radians(7.5)) / 2.0 * math.cos(ALPHA)  # sun base radius
G = 9.81
M_REF = 165e3  # N·m, rotor moment at zero non-torque load
ROTOR_WEIGHT_N = 150e3  # assembled weight, as a vertical force at the non-torque-load point
ARM_M = 1.1
TORQUES_KNM = (120.0, 220.0, 325.0)
RPMS = (14.7, 18.4, 22.1)
LOADS_KN = (-200.0, 0.0, 200.0)
GRID_ORDER = ((0, 0), (2, 2), (1, 1), (0, 2), (2, 0), (0, 1), (1, 0), (1, 2), (2, 1))

CATALOGUE = (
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
OUT_OF_CATALOGUE = (
    "carrier_bearing_outer_race_defect",
    "drive_pickup_40hz",
    "housing_mode_27hz",
    "probe_target_three_lobe",
    "planet_cage_eccentricity",
)
CASES: tuple[str, ...] = (
    *(f"missing_{e}" for e in CATALOGUE),
    "param_carrier_runout_x1p4",
    "param_planet_runout_x0p5",
    "offset_angle_5deg",
    "spurious_even_harmonics",
    "control",
    *(f"ooc_{e}" for e in OUT_OF_CATALOGUE),
)
PARAM_CASES = {
    "param_carrier_runout_x1p4": ("carrier_runout", 1.4),
    "param_planet_runout_x0p5": ("planet_runout", 0.5),
}
OFFSET_RAD = math.radians(5.0)

_T = np.stack([-np.sin(PHI), np.cos(PHI)], axis=1)  # tangential unit vectors
_R = np.stack([np.cos(PHI), np.sin(PHI)], axis=1)  # radial unit vectors
N_LOA = math.sin(ALPHA) * _R + math.cos(ALPHA) * _T  # sun–planet lines of action
M_LOA = -math.sin(ALPHA) * _R + math.cos(ALPHA) * _T  # planet–ring lines of action


@dataclass(frozen=True)
class Stage:
    """Every size, phase and law of one stage (the rig's truth or the engineer's model)."""

    k0: float
    k_s: float
    cr_amp: float
    cr_phase: float
    g_sag: float
    m_sun: float
    m_planet: float
    msb_gap: float
    msb_m0: float
    msb_lin: float
    msb_angle: float
    msb_algebraic_law: bool
    sf_amp: float
    sf_phase: float
    gc_g0y: float
    gc_g0z: float
    gc_gl: float
    gc_k: float
    gc_exp: float
    gc_compl: float
    gc_chi: float
    sp_f0: float
    sp_exp: float
    sp_ellip: float
    sp_psi0: float
    sp_psil: float
    pr_amp: tuple[float, float, float]
    pr_phase: tuple[float, float, float]
    te_amp: tuple[float, float, float]
    te_phase: tuple[float, float, float]
    kappa: tuple[float, float, float]
    k_phase: float
    pin_err: float
    row_a0: float
    row_a0_exp: float
    row_a1: float
    row_phase: float
    tilt_c: float
    ooc: dict[str, Any]


@dataclass(frozen=True)
class Point:
    file: str
    torque_knm: float
    load_kn: float
    rpm: float


@dataclass
class Kin:
    t: np.ndarray
    theta: np.ndarray
    rpm: np.ndarray
    torque: np.ndarray  # clean N·m, what the physics sees
    torque_written: np.ndarray
    cache: dict[tuple[float, float], tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)


def plan(points: int) -> list[Point]:
    """Operating points: torque × non-torque load, speed rising with torque."""
    if points < 2:
        raise ValueError(f"points: expected >= 2 (two torques, loads, speeds), got {points}")
    if points <= 9:
        idx = GRID_ORDER[:points]
        return [
            Point(f"p{j}.h5", TORQUES_KNM[a], LOADS_KN[b], RPMS[a]) for j, (a, b) in enumerate(idx)
        ]
    n = math.ceil(math.sqrt(points))
    tq = np.linspace(TORQUES_KNM[0], TORQUES_KNM[-1], n)
    rp = np.linspace(RPMS[0], RPMS[-1], n)
    ld = np.linspace(LOADS_KN[0], LOADS_KN[-1], n)
    cells = [(a, b) for a in range(n) for b in range(n)][:points]
    return [
        Point(f"p{j}.h5", float(tq[a]), float(ld[b]), float(rp[a]))
        for j, (a, b) in enumerate(cells)
    ]


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def draw_rig(rng: np.random.Generator) -> Stage:
    """The rig's true stage: sizes and phases drawn around GRC-like values."""
    tau = 2.0 * math.pi
    tri = lambda lo, hi: tuple(float(x) for x in rng.uniform(lo, hi, 3))  # noqa: E731
    te_ph0 = _u(rng, 0, tau)
    return Stage(
        k0=1.2e9 * _u(rng, 0.9, 1.1),
        k_s=4.5e8 * _u(rng, 0.9, 1.1),
        cr_amp=_u(rng, 18e-6, 28e-6),
        cr_phase=_u(rng, 0, tau),
        g_sag=_u(rng, 6e-6, 9e-6),
        m_sun=180.0,
        m_planet=420.0,
        msb_gap=8e-6,
        msb_m0=120e3,
        msb_lin=4e-11,
        msb_angle=_u(rng, -0.3, 0.3),
        msb_algebraic_law=False,
        sf_amp=_u(rng, 7e-6, 10e-6),
        sf_phase=_u(rng, 0, tau),
        gc_g0y=_u(rng, -0.2, 0.2),
        gc_g0z=_u(rng, 0.1, 0.3),
        gc_gl=0.004,
        gc_k=0.02,
        gc_exp=0.9,
        gc_compl=1.6e-9,
        gc_chi=_u(rng, 0, tau),
        sp_f0=_u(rng, 18e3, 24e3),
        sp_exp=0.7,
        sp_ellip=_u(rng, 0.4, 0.8),
        sp_psi0=_u(rng, 0, tau),
        sp_psil=0.25,
        pr_amp=tri(11e-6, 17e-6),
        pr_phase=tri(0, tau),
        te_amp=tri(6e-6, 10e-6),
        te_phase=(te_ph0, te_ph0 + _u(rng, 1.0, 1.6), te_ph0 - _u(rng, 1.0, 1.6)),
        kappa=tuple(
            float(0.09 + x) for x in rng.permutation([-1.0, 0.0, 1.0]) * _u(rng, 0.035, 0.05)
        ),
        k_phase=te_ph0 + math.pi + _u(rng, -0.3, 0.3),  # stiffest where the TE is least
        pin_err=_u(rng, 30e-6, 45e-6),
        row_a0=0.065,
        row_a0_exp=0.3,
        row_a1=0.05,
        row_phase=_u(rng, -0.4, 0.4),
        tilt_c=6.0e-9 * _u(rng, 0.9, 1.1),
        ooc={
            "bpfo_amp": _u(rng, 4e-6, 6e-6),
            "bpfo_phase": tuple(float(x) for x in rng.uniform(0, tau, 3)),
            "pickup_amp": _u(rng, 4e-6, 5.5e-6),
            "pickup_phase": (_u(rng, 0, tau), _u(rng, 0, tau)),
            "mode_rms": _u(rng, 4.5e-6, 6e-6),
            "lobe_amp": _u(rng, 4e-6, 5e-6),
            "lobe_phase": _u(rng, 0, tau),
            "cage_amp": tri(7e-6, 10e-6),
            "cage_phase": tri(0, tau),
        },
    )


def model_form(rig: Stage, rng: np.random.Generator) -> Stage:
    """The engineer's model of the same stage: ordinary model-form errors only."""

    def amp() -> float:
        return float(np.clip(rng.normal(1.0, 0.03), 0.94, 1.06))

    def ph() -> float:
        return float(np.clip(rng.normal(0.0, 0.025), -0.05, 0.05))

    def amp3(v: tuple[float, ...]) -> tuple[float, float, float]:
        a, b, c = (x * amp() for x in v)
        return (a, b, c)

    def ph3(v: tuple[float, ...]) -> tuple[float, float, float]:
        a, b, c = (x + ph() for x in v)
        return (a, b, c)

    return replace(
        rig,
        k0=rig.k0 * _u(rng, 0.96, 1.04),
        k_s=rig.k_s * _u(rng, 0.92, 1.08),
        cr_amp=rig.cr_amp * amp(),
        cr_phase=rig.cr_phase + ph(),
        g_sag=rig.g_sag * amp(),
        m_sun=rig.m_sun * amp(),
        msb_lin=rig.msb_lin * amp(),
        msb_gap=rig.msb_gap * amp(),
        msb_angle=rig.msb_angle + ph(),
        msb_algebraic_law=True,
        sf_amp=rig.sf_amp * amp(),
        sf_phase=rig.sf_phase + ph(),
        gc_k=rig.gc_k * amp(),
        gc_exp=0.95,
        gc_chi=rig.gc_chi + ph(),
        sp_f0=rig.sp_f0 * amp(),
        sp_exp=0.75,
        sp_psi0=rig.sp_psi0 + ph(),
        pr_amp=amp3(rig.pr_amp),
        pr_phase=ph3(rig.pr_phase),
        te_amp=amp3(rig.te_amp),
        te_phase=ph3(rig.te_phase),
        kappa=amp3(rig.kappa),
        k_phase=rig.k_phase + ph(),
        pin_err=rig.pin_err * amp(),
        row_a0=rig.row_a0 * amp(),
        row_a0_exp=0.25,
        row_a1=rig.row_a1 * amp(),
        row_phase=rig.row_phase + ph(),
        tilt_c=rig.tilt_c * amp(),
    )


def kinematics(pt: Point, seconds: float, rng: np.random.Generator) -> Kin:
    """Speed with 1–3 % slow ripple (written, then integrated), torque with ripple."""
    n = max(2, round(seconds * FS))
    t = np.arange(n) / FS
    total = _u(rng, 0.01, 0.03)
    w = rng.uniform(0.3, 1.0, 3)
    w *= total / w.sum()
    f = rng.uniform(0.01, 0.12, 3)
    ph = rng.uniform(0, 2 * math.pi, 3)
    rip = (w[:, None] * np.sin(2 * math.pi * f[:, None] * t + ph[:, None])).sum(axis=0)
    rpm = pt.rpm * (1.0 + rip) + rng.normal(0.0, 0.005, n)
    omega = rpm * (2.0 * math.pi / 60.0)
    theta = np.concatenate(([0.0], np.cumsum(0.5 * (omega[1:] + omega[:-1]) / FS)))
    torque = pt.torque_knm * 1e3 * (1.0 - 0.6 * rip)  # the rotor drive sags as speed rises
    written = torque + rng.normal(0.0, 0.003 * T_RATED, n)
    return Kin(t, theta, rpm, torque, written)


def _rot(c: np.ndarray, s: np.ndarray, vy: Any, vz: Any) -> tuple[np.ndarray, np.ndarray]:
    """Housing-fixed vector → carrier axes, R(-θ)·v."""
    return c * vy + s * vz, -s * vy + c * vz


def _resonator(n: int, rng: np.random.Generator, f0: float, zeta: float) -> np.ndarray:
    """Unit-RMS response of a lightly damped mode to white forcing (discrete 2-pole)."""
    from scipy.signal import lfilter

    r = math.exp(-zeta * 2 * math.pi * f0 / FS)
    a = [1.0, -2 * r * math.cos(2 * math.pi * f0 * math.sqrt(1 - zeta**2) / FS), r * r]
    x = lfilter([1.0], a, rng.normal(0.0, 1.0, n + 2000))[2000:]
    return x / x.std()


@dataclass
class Response:
    y: np.ndarray
    z: np.ndarray
    force: np.ndarray  # (3, N) mesh force along the line of action
    share_up: np.ndarray  # (3, N) upwind row share
    bearing: np.ndarray  # (3, N) planet-bearing tangential load, both rows
    bend_y: np.ndarray
    bend_z: np.ndarray


def _trig(kin: Kin, mult: float, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of mult·(θc + offset), cached on the kinematics (rig and model share it)."""
    key = (mult, offset)
    if key not in kin.cache:
        arg = mult * (kin.theta + offset)
        kin.cache[key] = (np.cos(arg), np.sin(arg))
    return kin.cache[key]


def _cos(cs: tuple[np.ndarray, np.ndarray], phase: Any) -> np.ndarray:
    """cos(x + phase) from cached cos x, sin x; a phase per planet gives a (3, N) array."""
    p = np.asarray(phase, dtype=float)
    if p.ndim:
        return cs[0][None, :] * np.cos(p)[:, None] - cs[1][None, :] * np.sin(p)[:, None]
    return cs[0] * math.cos(p) - cs[1] * math.sin(p)


def respond(
    st: Stage,
    pt: Point,
    kin: Kin,
    on: frozenset[str],
    *,
    offset: float = 0.0,
    factors: dict[str, float] | None = None,
    spurious: bool = False,
    mode: np.ndarray | None = None,
) -> Response:
    """Solve the sun's quasi-static equilibrium at every sample with the effects in ``on``."""
    fac = {e: 1.0 for e in CATALOGUE} | (factors or {})
    n = kin.theta.size
    c, s = _trig(kin, 1.0, offset)
    ts = kin.torque / T_RATED
    fv = pt.load_kn * 1e3 - ROTOR_WEIGHT_N  # vertical rotor force, + up
    mom = fv * ARM_M
    mabs = abs(mom)
    d_y = np.zeros(n)
    d_z = np.zeros(n)  # carrier displacement relative to ring/housing, carrier axes
    f_y = np.zeros(n)
    f_z = np.zeros(n)  # external force on the sun, carrier axes
    e = np.zeros((NPL, n))  # mesh-deflection errors along the sun lines of action
    kmod = np.ones((NPL, n))
    ax = np.zeros(n)
    az = np.zeros(n)  # additive probe readings (not sun motion)
    if "carrier_runout" in on:
        ecc = fac["carrier_runout"] * st.cr_amp / (1.0 + 0.25 * ts)
        dy, dz = _rot(c, s, ecc * math.cos(st.cr_phase), ecc * math.sin(st.cr_phase))
        d_y += dy
        d_z += dz
    gy, gz = _rot(c, s, 0.0, -1.0)  # unit gravity in carrier axes
    if "gravity" in on:
        d_y += fac["gravity"] * st.g_sag * gy
        d_z += fac["gravity"] * st.g_sag * gz
        f_y += fac["gravity"] * st.m_sun * G * gy
        f_z += fac["gravity"] * st.m_sun * G * gz
    if "main_shaft_bending" in on:
        x = mabs / st.msb_m0
        if st.msb_algebraic_law:  # the model's clearance law: algebraic, not tanh
            mag = st.msb_gap * x / math.sqrt(1.0 + x * x) + st.msb_lin * mabs
        else:  # clearance closing, then elastic
            mag = st.msb_gap * math.tanh(x) + st.msb_lin * mabs
        mag *= fac["main_shaft_bending"] * math.copysign(1.0, mom)
        dy, dz = _rot(c, s, mag * math.sin(st.msb_angle), mag * math.cos(st.msb_angle))
        d_y += dy
        d_z += dz
    if "structural_flexibility" in on:
        amp = st.sf_amp * ((mabs + 60e3) / M_REF) ** 0.6 * np.sqrt(0.4 + 0.6 * ts)
        e += (
            fac["structural_flexibility"]
            * amp
            * _cos(_trig(kin, 2.0, offset), 2.0 * PHI - math.pi + st.sf_phase)
        )
    bc_y = np.zeros(n)
    bc_z = np.zeros(n)
    if "gear_coupling_misalignment" in on:
        gam_y, gam_z = st.gc_g0y, st.gc_g0z + st.gc_gl * pt.load_kn  # mrad
        mc = (
            fac["gear_coupling_misalignment"]
            * st.gc_k
            * kin.torque
            * (math.hypot(gam_y, gam_z) / 0.5) ** st.gc_exp
        )
        ph = -2.0 * math.atan2(gam_z, gam_y) + st.gc_chi
        c2 = _trig(kin, 2.0, offset)
        bc_y, bc_z = mc * _cos(c2, ph), mc * _cos(c2, ph - 0.5 * math.pi)
        d_y += st.gc_compl * bc_y
        d_z += st.gc_compl * bc_z
    if "sun_spline_coupling" in on:
        fs = fac["sun_spline_coupling"] * st.sp_f0 * ts**st.sp_exp
        ph = -2.0 * (st.sp_psi0 + st.sp_psil * pt.load_kn / 200.0)
        cs = _trig(kin, 2.0 * RATIO, offset)
        f_y += fs * _cos(cs, ph)
        f_z += fs * st.sp_ellip * _cos(cs, ph - 0.5 * math.pi)
    if "planet_runout" in on:
        amp = fac["planet_runout"] * np.asarray(st.pr_amp) * math.cos(ALPHA)
        e += amp[:, None] * _cos(_trig(kin, -RING / PLANET, offset), st.pr_phase)
    if "mesh_variation" in on:
        fm = fac["mesh_variation"]
        cm = _trig(kin, float(RING), offset)
        e += fm * np.asarray(st.te_amp)[:, None] * _cos(cm, st.te_phase)
        kmod += fm * np.asarray(st.kappa)[:, None] * _cos(cm, st.k_phase)[None, :]
    if "planet_position_error" in on:
        e[2] += fac["planet_position_error"] * st.pin_err * math.cos(ALPHA)
    oc = st.ooc
    if "carrier_bearing_outer_race_defect" in on:
        load = ((abs(fv) + 25e3) / (ROTOR_WEIGHT_N + 25e3)) ** 1.1
        pulse = sum(
            0.5**h * _cos(_trig(kin, (h + 1) * 19.0 * (1.0 - 0.06), offset), oc["bpfo_phase"][h])
            for h in range(3)
        )
        dy, dz = _rot(c, s, 0.0, oc["bpfo_amp"] * load * pulse)
        d_y += dy
        d_z += dz
    if "housing_mode_27hz" in on:
        if mode is None:
            raise ValueError("housing_mode_27hz: expected the mode's realisation, got None")
        dy, dz = _rot(c, s, 0.35 * mode, mode)
        amp = oc["mode_rms"] * ((0.2 + ts) / 1.2) ** 1.5
        d_y += amp * dy
        d_z += amp * dz
    if "drive_pickup_40hz" in on:
        amp = oc["pickup_amp"] * (0.3 + 0.7 * ts)
        ax += amp * np.cos(2 * math.pi * 40.0 * kin.t + oc["pickup_phase"][0])
        az += amp * np.cos(2 * math.pi * 40.0 * kin.t + oc["pickup_phase"][1])
    if "probe_target_three_lobe" in on:
        cs = _trig(kin, -3.0 * RING / SUN, offset)
        ax += oc["lobe_amp"] * _cos(cs, oc["lobe_phase"])
        az += oc["lobe_amp"] * _cos(cs, 1.5 * math.pi + oc["lobe_phase"])
    if "planet_cage_eccentricity" in on:
        amp = np.asarray(oc["cage_amp"])[:, None] * np.sqrt(ts)[None, :]
        e += amp * _cos(_trig(kin, -0.56 * RING / PLANET, offset), oc["cage_phase"])
    nx, ny = N_LOA[:, 0:1], N_LOA[:, 1:2]
    # the carrier's offset from the ring loads the ring meshes
    e += M_LOA[:, 0:1] * d_y[None, :] + M_LOA[:, 1:2] * d_z[None, :]
    k = (st.k0 * np.maximum(ts, 0.1) ** 0.25)[None, :] * kmod
    w = kin.torque / (RATIO * R_BASE)
    kx, ky = k * nx, k * ny
    a11 = (kx * nx).sum(0) + st.k_s
    a12 = (kx * ny).sum(0)
    a22 = (ky * ny).sum(0) + st.k_s
    b1 = kx.sum(0)
    b2 = ky.sum(0)
    cc = k.sum(0)
    r1 = -(kx * e).sum(0) - st.k_s * d_y + f_y
    r2 = -(ky * e).sum(0) - st.k_s * d_z + f_z
    r3 = w - (k * e).sum(0)
    # Schur complement on the wind-up q
    s11, s12, s22 = a11 - b1 * b1 / cc, a12 - b1 * b2 / cc, a22 - b2 * b2 / cc
    q1, q2 = r1 - b1 * r3 / cc, r2 - b2 * r3 / cc
    det = s11 * s22 - s12 * s12
    uy = (s22 * q1 - s12 * q2) / det
    uz = (s11 * q2 - s12 * q1) / det
    q = (r3 - b1 * uy - b2 * uz) / cc
    force = k * (nx * uy + ny * uz + q + e)
    share = np.zeros((NPL, n))
    if "row_load_asymmetry" in on:
        fr = fac["row_load_asymmetry"]
        a0 = st.row_a0 * np.maximum(ts, 0.1) ** (-st.row_a0_exp)
        a1 = st.row_a1 * ((mabs + 100e3) / M_REF) ** 0.5
        share = fr * (a0[None, :] + a1 * _cos((c, s), PHI - 0.5 * math.pi + st.row_phase))
        tilt = -st.tilt_c * 0.11 * force * share  # axial load shift tilts the sun
        uy = uy + (tilt * nx).sum(0)
        uz = uz + (tilt * ny).sum(0)
    bearing = 2.0 * math.cos(ALPHA) * force
    if "gravity" in on:
        bearing += st.m_planet * G * (_T[:, 0:1] * gy[None, :] + _T[:, 1:2] * gz[None, :])
    y = uy + ax
    z = uz + az
    if spurious:  # an under-damped model ringing at even carrier harmonics
        ring = math.hypot(st.gc_g0y, st.gc_g0z + st.gc_gl * pt.load_kn) / 0.5
        for h, a in ((4, 3.0e-6), (6, 1.8e-6)):
            cs = _trig(kin, float(h), offset)
            y = y + a * ring * _cos(cs, 0.3 * h)
            z = z + a * ring * _cos(cs, 0.3 * h - 0.5 * math.pi)
    mb_y, mb_z = _rot(c, s, mom, 12e3)  # rotor moment seen by rotating gauges
    return Response(y, z, force, 0.5 + share, bearing, mb_y + bc_y, mb_z + bc_z)


def rms(dy: np.ndarray, dz: np.ndarray, ac: bool = False) -> float:
    """sqrt(mean(dy² + dz²)/2) in µm; ``ac`` removes each axis's mean first."""
    if ac:
        dy, dz = dy - dy.mean(), dz - dz.mean()
    return float(math.sqrt(0.5 * (np.mean(dy * dy) + np.mean(dz * dz)))) * 1e6


def _noise(n: int, rng: np.random.Generator) -> np.ndarray:
    """AR(1) (ρ = 0.995, 0.5 µm stationary) plus 0.3 µm white, metres."""
    from scipy.signal import lfilter

    rho, sig = 0.995, 0.5e-6
    w = rng.normal(0.0, sig * math.sqrt(1 - rho * rho), n)
    x0 = rng.normal(0.0, sig)
    ar = lfilter([1.0], [1.0, -rho], w, zi=[rho * x0])[0]
    return ar + rng.normal(0.0, 0.3e-6, n)


NOISE_RMS_UM = math.sqrt(0.5**2 + 0.3**2)


def write_run(
    path: Path,
    kin: Kin,
    resp: Response,
    pt: Point,
    *,
    source: str,
    case: str,
    rng: np.random.Generator,
    measured: bool,
    gains: np.ndarray,
    description: str,
) -> None:
    """One run file per run-format.md v1; the rig's side gets noise and gauge errors."""
    import h5py

    n = kin.t.size
    y, z = resp.y, resp.z
    bend_y, bend_z, bearing = resp.bend_y, resp.bend_z, resp.bearing
    if measured:
        y = y + _noise(n, rng)
        z = z + _noise(n, rng)
        bend_y = bend_y + rng.normal(0.0, 1e3, n)
        bend_z = bend_z + rng.normal(0.0, 1e3, n)
    else:  # solver jitter only
        y = y + rng.normal(0.0, 0.02e-6, n)
        z = z + rng.normal(0.0, 0.02e-6, n)
    rows = np.stack([resp.share_up.T, 1.0 - resp.share_up.T], axis=2)  # (N, 3, 2)
    gains = gains if measured else np.ones((NPL, 2, 2))  # the model's gauges are ideal
    tang = (bearing.T[:, :, None] * rows)[:, :, :, None] * 0.5 * gains[None]
    if measured:
        tang = tang + rng.normal(0.0, 400.0, tang.shape)
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as h:
        h.attrs["format"] = "orbitsr-run"
        h.attrs["format_version"] = np.int64(1)
        h.attrs["sample_rate_hz"] = float(FS)
        h.attrs["source"] = source
        h.attrs["test_case"] = (
            f"{case}: {pt.torque_knm:.0f} kN·m, {pt.load_kn:+.0f} kN, {pt.rpm:.1f} rpm"
        )
        h.attrs["non_torque_load_kN"] = float(pt.load_kn)
        h.attrs["description"] = description
        gb = h.create_group("gearbox")
        gb.attrs["ring_teeth"] = np.int64(RING)
        gb.attrs["planet_teeth"] = np.int64(PLANET)
        gb.attrs["sun_teeth"] = np.int64(SUN)
        gb.attrs["n_planets"] = np.int64(NPL)
        gb.attrs["pressure_angle_deg"] = 20.0
        gb.attrs["planet_angles_deg"] = np.degrees(PHI)
        gb.attrs.create("planet_names", ["A", "B", "C"], dtype=h5py.string_dtype())
        sun = h.create_group("sun")
        sun.attrs["frame"] = "carrier"
        for key, val, unit in (
            ("sun/y", y, "m"),
            ("sun/z", z, "m"),
            ("speed/main_shaft", kin.rpm, "rpm"),
            ("time", kin.t, "s"),
            ("loads/torque", kin.torque_written, "N·m"),
            ("loads/bending_y", bend_y, "N·m"),
            ("loads/bending_z", bend_z, "N·m"),
            ("planet_bearing/tangential", tang, "N"),
        ):
            # the 4-D gauge array is float32 (0.02 N resolution at 200 kN): a third of the volume
            dt = np.float32 if key.startswith("planet_bearing") else np.float64
            ds = h.create_dataset(key, data=np.asarray(val, dtype=dt))
            ds.attrs["units"] = unit
        h["loads"].attrs["bending_frame"] = "rotating"


def _case_setup(case: str) -> dict[str, Any]:
    """What differs between rig and model in one case."""
    if case not in CASES:
        raise ValueError(f"case: expected one of {', '.join(CASES)}, got {case!r}")
    cfg: dict[str, Any] = {
        "kind": "control",
        "withheld": None,
        "catalogued": True,
        "mis_sized": None,
        "offset": 0.0,
        "spurious": False,
        "rig_extra": None,
    }
    if case.startswith("missing_"):
        cfg |= {"kind": "missing_effect", "withheld": case.removeprefix("missing_")}
    elif case.startswith("ooc_"):
        name = case.removeprefix("ooc_")
        cfg |= {
            "kind": "out_of_catalogue",
            "withheld": name,
            "catalogued": False,
            "rig_extra": name,
        }
    elif case in PARAM_CASES:
        eff, f = PARAM_CASES[case]
        cfg |= {"kind": "parameter_error", "mis_sized": {"effect": eff, "factor": f}}
    elif case == "offset_angle_5deg":
        cfg |= {"kind": "offset_only", "offset": OFFSET_RAD}
    elif case == "spurious_even_harmonics":
        cfg |= {"kind": "spurious_only", "spurious": True}
    return cfg


DESCRIPTIONS = {
    "carrier_runout": "ring centre 18–28 µm off the carrier axis (housing-fixed), softening "
    "1/(1 + 0.25·T/T_rated), through the ring meshes: 1 carrier order",
    "gravity": "sun+shaft weight on the float, carrier sag on its bearings, planet weight in "
    "the bearing loads: 1 carrier order, load independent",
    "structural_flexibility": "carrier rim ovalisation under rotor moment and torque moving "
    "the pins: 2 carrier orders, phase fixed, ∝ ((|M| + 60 kN·m)/M_ref)^0.6",
    "main_shaft_bending": "rotor moment (weight + non-torque load) offsets the carrier through "
    "clearance then elastic bending (tanh + linear): 1 carrier order, sign and size with load",
    "gear_coupling_misalignment": "dyno gear-coupling friction moment ∝ T·|γ|^0.9 at 2 carrier "
    "orders whose phase turns with the misalignment direction (non-torque load); also in "
    "the bending gauges",
    "sun_spline_coupling": "spline friction force ∝ T^0.7 at twice the absolute sun angle, "
    "elliptical, direction turning with the non-torque load",
    "planet_runout": "11–17 µm planet eccentricities at planet spin relative to the carrier",
    "mesh_variation": "per-planet transmission error and stiffness ripple at 99 carrier orders, "
    "with sidebands from the stiffness products",
    "planet_position_error": "planet C's pin 30–45 µm tangentially out of place: static sun "
    "offset and a constant excess force on C (Kγ_C − 1 ∝ 1/T)",
    "row_load_asymmetry": "upwind rows carry ~30 % more at rated torque, plus a 1p cyclic split "
    "from the rotor moment; the axial load shift tilts the sun at the probes",
    "carrier_bearing_outer_race_defect": "outer-race spall in the carrier bearing: carrier "
    "pulses at BPFO = 17.86 carrier orders (38 rollers, d/D 0.06) and 2, 3 × BPFO, along the "
    "housing-fixed load zone, amplitude ∝ bearing radial load^1.1",
    "drive_pickup_40hz": "electrical pickup from the drive converter in both probe cables at a "
    "fixed 40 Hz, ∝ 0.3 + 0.7·T/T_rated (current), not a sun motion",
    "housing_mode_27hz": "housing/structural mode at 27.3 Hz (ζ 1.5 %) excited broad-band by "
    "the mesh and drive, narrow-band random carrier motion ∝ (T/T_rated)^1.5",
    "probe_target_three_lobe": "3-lobe out-of-roundness of the probe target ground on the sun: "
    "3 × the sun's speed relative to the carrier (14.14 orders), independent of load",
    "planet_cage_eccentricity": "eccentric roller set of each planet bearing turning with the "
    "cage, 0.56 × planet spin, ∝ planet load^0.5, through the force balance",
}


def make_case(
    out_dir: Path, case: str, seed: int, seconds: float = 300.0, points: int = 9
) -> Path:
    """Write ``out_dir/<case>/{measured,simulated}/p*.h5`` and ``truth.json``."""
    cfg = _case_setup(case)
    # one stream per (seed, case); crc32 of the name keeps a case's draws when cases are added
    rng = np.random.default_rng([seed, zlib.crc32(case.encode())])
    rig = draw_rig(rng)
    sim = model_form(rig, rng)
    gains = 1.0 + rng.normal(0.0, 0.005, (NPL, 2, 2))  # rig gauges: one calibration
    cat = frozenset(CATALOGUE)
    rig_on = cat | ({cfg["rig_extra"]} if cfg["rig_extra"] else set())
    rig_base_on = rig_on - ({cfg["withheld"]} if cfg["withheld"] else set())
    sim_on = rig_base_on - set(OUT_OF_CATALOGUE)
    factors = {cfg["mis_sized"]["effect"]: cfg["mis_sized"]["factor"]} if cfg["mis_sized"] else {}
    case_dir = Path(out_dir) / case
    pts = plan(points)
    truth_pts: list[dict[str, Any]] = []
    wh, wh_ac, mf, mf_ac, cause = [], [], [], [], []
    for pt in pts:
        kin = kinematics(pt, seconds, rng)
        mode = _resonator(kin.t.size, rng, 27.3, 0.015) if "housing_mode_27hz" in rig_on else None
        full = respond(rig, pt, kin, rig_on, mode=mode)
        base = full if rig_base_on == rig_on else respond(rig, pt, kin, rig_base_on, mode=mode)
        sim_r = respond(
            sim, pt, kin, sim_on, offset=cfg["offset"], factors=factors, spurious=cfg["spurious"]
        )
        changed = cfg["offset"] or factors or cfg["spurious"]
        sim_b = respond(sim, pt, kin, sim_on) if changed else sim_r
        wh.append(rms(full.y - base.y, full.z - base.z))
        wh_ac.append(rms(full.y - base.y, full.z - base.z, ac=True))
        mf.append(rms(base.y - sim_b.y, base.z - sim_b.z))
        mf_ac.append(rms(base.y - sim_b.y, base.z - sim_b.z, ac=True))
        cause.append(wh[-1] if cfg["withheld"] else rms(sim_r.y - sim_b.y, sim_r.z - sim_b.z))
        desc = f"forcegen {case} seed {seed}"
        write_run(
            case_dir / "measured" / pt.file,
            kin,
            full,
            pt,
            source="measured",
            case=case,
            rng=rng,
            measured=True,
            gains=gains,
            description=desc + ": rig (all physics)",
        )
        write_run(
            case_dir / "simulated" / pt.file,
            kin,
            sim_r,
            pt,
            source="simulated",
            case=case,
            rng=rng,
            measured=False,
            gains=gains,
            description=desc + ": engineer's model",
        )
        truth_pts.append(
            {
                "file": pt.file,
                "torque_kNm": pt.torque_knm,
                "non_torque_load_kN": pt.load_kn,
                "carrier_rpm": pt.rpm,
            }
        )
    ratio = [c / m for c, m in zip(cause, mf, strict=True)]
    truth = {
        "generator": NAME,
        "case": case,
        "kind": cfg["kind"],
        "withheld": cfg["withheld"],
        "catalogued": cfg["catalogued"],
        "mis_sized": cfg["mis_sized"],
        "offset_rad": cfg["offset"],
        "points": truth_pts,
        "withheld_rms_um": wh if cfg["withheld"] else [0.0] * len(pts),
        "model_form_rms_um": mf,
        "noise_rms_um": NOISE_RMS_UM,
        "description": "; ".join(
            x for x in (_kind_text(cfg), DESCRIPTIONS.get(cfg["withheld"] or "", "")) if x
        ),
        "seed": seed,
        "seconds": seconds,
        "sample_rate_hz": FS,
        "withheld_ac_rms_um": wh_ac if cfg["withheld"] else [0.0] * len(pts),
        "model_form_ac_rms_um": mf_ac,
        "cause_rms_um": cause,
        "cause_to_model_form_ratio": ratio,
        "campaign_ratio": _ratio(cause, mf),
        "campaign_ac_ratio": _ratio(wh_ac, mf_ac) if cfg["withheld"] else None,
        "rms_definition": "sqrt(mean(dy^2+dz^2)/2) of noise-free probe readings, mean "
        "included (*_ac_: each axis's mean removed); µm",
        "frames": "probes on the carrier (sun.frame = carrier); planet angles from +Y towards "
        "+Z; carrier turns +Y → +Z; bending gauges rotating; non-torque load + = up",
        "line_orders": {
            "carrier_runout": 1,
            "gravity": 1,
            "main_shaft_bending": 1,
            "structural_flexibility": 2,
            "gear_coupling_misalignment": 2,
            "sun_spline_coupling": 2 * RATIO,
            "planet_runout": RING / PLANET,
            "mesh_variation": RING,
            "planet_position_error": 0,
            "row_load_asymmetry": 1,
        },
    }
    case_dir.mkdir(parents=True, exist_ok=True)
    (case_dir / "truth.json").write_text(json.dumps(truth, indent=1))
    return case_dir


def _ratio(num: list[float], den: list[float]) -> float:
    """Campaign-level ratio: RMS over points of ``num`` over RMS over points of ``den``."""
    return math.sqrt(sum(x * x for x in num) / sum(x * x for x in den))


def _kind_text(cfg: dict[str, Any]) -> str:
    k = cfg["kind"]
    if k == "out_of_catalogue":
        return f"the rig holds {cfg['withheld']}, in no catalogue category; the model lacks it"
    if k == "missing_effect":
        return f"the model lacks {cfg['withheld']} entirely; the rig has it"
    if k == "parameter_error":
        m = cfg["mis_sized"]
        return f"the model's {m['effect']} is {m['factor']} × the rig's"
    if k == "offset_only":
        return f"the model's carrier angle origin is {math.degrees(cfg['offset']):.1f}° ahead"
    if k == "spurious_only":
        return "the model rings at 4p and 6p (under-damped), ∝ coupling misalignment"
    return "ordinary model-form errors only"


def make_suite(
    out_dir: Path, seeds: int = 1, seconds: float = 300.0, points: int = 9
) -> list[Path]:
    """Every case for seeds 0..seeds-1 (``out_dir/<case>``; ``out_dir/seed<k>/<case>`` if >1)."""
    out: list[Path] = []
    for sd in range(seeds):
        root = Path(out_dir) if seeds == 1 else Path(out_dir) / f"seed{sd}"
        out.extend(make_case(root, c, sd, seconds, points) for c in CASES)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="forcegen: force-balance gap-benchmark campaigns")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--seconds", type=float, default=300.0)
    ap.add_argument("--points", type=int, default=9)
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    dirs = make_suite(a.out, a.seeds, a.seconds, a.points)
    dt = time.perf_counter() - t0
    print(f"{len(dirs)} cases written to {a.out} in {dt:.1f} s")
    print(f"{'case':40s} {'kind':17s} cause µm (min–max)  model-form µm  ratio (min pt)")
    for d in dirs:
        tr = json.loads((d / "truth.json").read_text())
        c, m = tr["cause_rms_um"], tr["model_form_rms_um"]
        print(
            f"{tr['case']:40s} {tr['kind']:17s} {min(c):6.2f}–{max(c):6.2f}      "
            f"{min(m):5.2f}–{max(m):5.2f}   {tr['campaign_ratio']:5.1f} "
            f"({min(tr['cause_to_model_form_ratio']):4.1f})"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
