"""The stage as matrices and contact tables: bodies, meshes, bearings, supports.

Degrees of freedom (carrier frame, complex z + i y as two reals, then the
rotation in rad): carrier, ring, sun, planet 1 ... n, three each. Every
deflection below is linear in them; ``docs/simulator.md`` ("Dynamic model")
derives the signs.

- Sun mesh i, along n_i = t_i e^{iα} (the planet's force on the sun):
  δ = n_i·(u_i − u_s) − r_bp θ_i − r_bs θ_s + e_si(t).
- Ring mesh i, along m_i = t_i e^{−iα} (the planet's force on the ring):
  δ = m_i·(u_i − u_r − a(t)) + r_bp θ_i − r_br θ_r + e_ri(t), with a(t) the
  ring centre's offset (carrier runout and the structure's deflection).
- Bearing i: d = u_i − u_c − i θ_c R e^{iψ_i} − δ_i t_i (δ_i the pinhole error).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from orbitsr.sim.dynamic.params import DynamicSpec, GearGeometry

__all__ = ["MECHANISMS", "Stage", "assemble", "natural_frequencies"]

G = 9.81
UM = 1e-6

#: Mechanisms that can be switched off one at a time (named as the case's sources).
MECHANISMS = (
    "carrier_runout",
    "planet_runout",
    "sun_runout",
    "planet_position_error",
    "mesh_variation",
    "gear_coupling_misalignment",
    "sun_spline_coupling",
    "gravity",
    "main_shaft_bending",
    "row_load_asymmetry",
)

CARRIER, RING, SUN = 0, 1, 2


def dof(body: int, k: int) -> int:
    """Index of coordinate ``k`` (0 z, 1 y, 2 rotation) of ``body``."""
    return 3 * body + k


@dataclass
class Stage:
    """Everything the time-step loop needs, and what the outputs are made from."""

    n_planets: int
    psi: np.ndarray
    alpha: float
    geometry: GearGeometry
    mass: np.ndarray
    k_lin: np.ndarray
    k_cent: np.ndarray
    c_lin: np.ndarray
    g_unit: np.ndarray
    grav: np.ndarray
    torque: np.ndarray
    cent: np.ndarray
    spin: np.ndarray
    w: np.ndarray
    kmean: np.ndarray
    cmesh: np.ndarray
    backlash: np.ndarray
    te_amp: np.ndarray
    te_phase: np.ndarray
    run_re: np.ndarray
    run_im: np.ndarray
    run_ratio: float
    anc_re: np.ndarray
    anc_im: np.ndarray
    mesh_ratio: float
    phase0: np.ndarray
    duty: np.ndarray
    k_hi: np.ndarray
    k_lo: np.ndarray
    bear: np.ndarray
    kb: np.ndarray
    cb: np.ndarray
    clear_b: np.ndarray
    pin: np.ndarray
    k_stop: float
    clear_s: float
    drive_torsion: float
    carrier_torque: float
    tilt: int = 0  # index of the carrier-tilt coordinates (z, y)
    tilt_lever: float = 0.0  # m, tilt centre to the gear plane
    tilt_stiffness: float = 1.0  # N·m/rad
    overlap: np.ndarray = field(default_factory=lambda: np.zeros(0))  # face overlap ε_β per mesh
    info: dict[str, float] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return self.mass.size

    def packed(self) -> tuple:
        """The contact tables in the order ``kernel._forces`` unpacks them."""
        return (
            self.w,
            self.kmean,
            self.cmesh,
            self.backlash,
            self.te_amp,
            self.te_phase,
            self.run_re,
            self.run_im,
            float(self.run_ratio),
            self.anc_re,
            self.anc_im,
            float(self.mesh_ratio),
            self.phase0,
            self.duty,
            self.k_hi,
            self.k_lo,
            self.bear,
            self.kb,
            self.cb,
            self.clear_b,
            self.pin,
            dof(SUN, 0),
            float(self.k_stop),
            float(self.clear_s),
            self.overlap,
        )


def _rect(v: float, ratio: float) -> tuple[float, float, float]:
    """Double-contact fraction and the stiffness factors of a rectangular mesh cycle.

    The fraction of a mesh cycle with two tooth pairs in contact is the
    contact ratio's fractional part; the jump h is set so that the cycle's first
    harmonic is ``v`` (the quasi-static model's cosine amplitude).
    """
    d = ratio - math.floor(ratio)
    if v == 0.0 or d <= 0.0:
        return 0.5, 1.0, 1.0
    h = v * math.pi / (2.0 * math.sin(math.pi * d))
    return d, 1.0 + h * (1.0 - d), 1.0 - h * d


def assemble(
    *,
    teeth: tuple[int, int, int],
    psi: np.ndarray,
    alpha: float,
    module_n: float,
    helix_deg: float,
    stiff: dict[str, float],
    spec: DynamicSpec,
    torque_Nm: float,
    weights: tuple[float, float],
    te: tuple[np.ndarray, np.ndarray],
    stiffness_variation: float,
    planet_runout: np.ndarray,
    pinhole: np.ndarray,
    gravity_on: bool,
    tilt_lever_m: float = 0.0,
) -> Stage:
    """Build the stage.

    Parameters
    ----------
    teeth : (ring, planet, sun)
    stiff : dict
        ``sun_mesh``, ``ring_mesh``, ``bearing``, ``support`` (N/m),
        ``float_clearance`` (m, inf = no stop), ``stop`` (N/m).
    weights : (sun, planet) masses gravity pulls on, kg.
    te : (amplitude m, phase rad) of each planet's transmission error.
    planet_runout : complex (n,)
        Each planet gear's eccentricity at t = 0, carrier frame, m.
    pinhole : (n,)
        Tangential pin position errors, m.
    tilt_lever_m : float
        Axial distance from the main shaft's tilt centre to the gear plane (0:
        the tilt does not reach the planets, a rigid structure).
    """
    ring_t, planet_t, sun_t = teeth
    npl = psi.size
    geo = GearGeometry.of(ring_t, planet_t, sun_t, alpha, module_n, helix_deg)
    nb = 3 + npl
    tilt = 3 * nb
    n = tilt + 2
    radial = np.exp(1j * psi)
    tangent = 1j * radial
    nvec = tangent * np.exp(1j * alpha)
    mvec = tangent * np.exp(-1j * alpha)
    masses = [spec.carrier_mass_kg, spec.ring_mass_kg, spec.sun_mass_kg] + [
        spec.planet_mass_kg
    ] * npl
    inertias = [
        spec.carrier_inertia_kgm2,
        spec.ring_inertia_kgm2,
        spec.sun_inertia_kgm2,
    ] + [spec.planet_inertia_kgm2] * npl
    mass = np.empty(n)
    k_cent = np.zeros((n, n))
    g_unit = np.zeros((n, n))
    grav = np.zeros(n)
    for b in range(nb):
        m = masses[b]
        mass[dof(b, 0)] = mass[dof(b, 1)] = m
        mass[dof(b, 2)] = inertias[b]
        # rotating frame: m (a + 2iΩv − Ω² u) = F
        k_cent[dof(b, 0), dof(b, 0)] = k_cent[dof(b, 1), dof(b, 1)] = -m
        g_unit[dof(b, 0), dof(b, 1)] = -2.0 * m
        g_unit[dof(b, 1), dof(b, 0)] = 2.0 * m
    # the carrier's tilt, in the same rotating frame (its speed terms are
    # 1e-5 of its stiffness; kept so the frame is treated alike)
    for k in (0, 1):
        mass[tilt + k] = spec.carrier_tilt_inertia_kgm2
        k_cent[tilt + k, tilt + k] = -spec.carrier_tilt_inertia_kgm2
    g_unit[tilt, tilt + 1] = -2.0 * spec.carrier_tilt_inertia_kgm2
    g_unit[tilt + 1, tilt] = 2.0 * spec.carrier_tilt_inertia_kgm2
    if gravity_on:
        weight = [spec.carrier_mass_kg, spec.ring_mass_kg, weights[0]] + [weights[1]] * npl
        for b in range(nb):
            grav[dof(b, 0)] = weight[b] * G
    cent = np.zeros(n)
    radius = geo.centre_distance
    for i in range(npl):
        b = 3 + i
        cent[dof(b, 0)] = spec.planet_mass_kg * radius * radial[i].real
        cent[dof(b, 1)] = spec.planet_mass_kg * radius * radial[i].imag

    k_lin = np.zeros((n, n))
    c_lin = np.zeros((n, n))
    zeta = spec.support_damping_ratio

    def spring(i: int, k: float) -> None:
        k_lin[i, i] += k
        c_lin[i, i] += 2.0 * zeta * math.sqrt(k * mass[i])

    for k in (0, 1):
        spring(dof(CARRIER, k), spec.carrier_support_N_per_m)
        spring(dof(RING, k), spec.ring_mount_N_per_m)
        spring(dof(SUN, k), stiff["support"])
    for k in (0, 1):
        spring(tilt + k, spec.shaft_tilt_Nm_per_rad)
    spring(dof(CARRIER, 2), spec.drive_torsion_Nm_per_rad)
    spring(dof(RING, 2), spec.ring_torsion_Nm_per_rad)

    ratio = 1.0 + ring_t / sun_t
    # each rotation's inertia times its nominal speed over the carrier's
    spin = np.zeros(n)
    spin[dof(CARRIER, 2)] = spec.carrier_inertia_kgm2
    spin[dof(SUN, 2)] = spec.sun_inertia_kgm2 * ratio
    for i in range(npl):
        spin[dof(3 + i, 2)] = spec.planet_inertia_kgm2 * (1.0 - ring_t / planet_t)
    torque = np.zeros(n)
    torque[dof(CARRIER, 2)] = torque_Nm
    torque[dof(SUN, 2)] = -torque_Nm / ratio

    # meshes: sun meshes 0..n-1, ring meshes n..2n-1
    w = np.zeros((2 * npl, n))
    rbs, rbp, rbr = geo.sun_base, geo.planet_base, geo.ring_base
    for i in range(npl):
        p = 3 + i
        nv, mv = nvec[i], mvec[i]
        w[i, dof(p, 0)], w[i, dof(p, 1)] = nv.real, nv.imag
        w[i, dof(SUN, 0)], w[i, dof(SUN, 1)] = -nv.real, -nv.imag
        w[i, dof(p, 2)] = -rbp
        w[i, dof(SUN, 2)] = -rbs
        j = npl + i
        w[j, dof(p, 0)], w[j, dof(p, 1)] = mv.real, mv.imag
        w[j, dof(RING, 0)], w[j, dof(RING, 1)] = -mv.real, -mv.imag
        w[j, dof(p, 2)] = rbp
        w[j, dof(RING, 2)] = -rbr
    kmean = np.r_[np.full(npl, stiff["sun_mesh"]), np.full(npl, stiff["ring_mesh"])]
    m_sun = spec.sun_inertia_kgm2 / rbs**2
    m_pl = spec.planet_inertia_kgm2 / rbp**2
    m_eq = np.r_[np.full(npl, 1.0 / (1.0 / m_sun + 1.0 / m_pl)), np.full(npl, m_pl)]
    cmesh = 2.0 * spec.mesh_damping_ratio * np.sqrt(kmean * m_eq)
    backlash = np.full(2 * npl, spec.backlash_um * UM)
    te_amp = np.r_[te[0], np.zeros(npl)]
    te_phase = np.r_[np.mod(te[1] - sun_t * psi, 2 * np.pi), np.zeros(npl)]
    run = np.r_[np.conj(nvec) * planet_runout, np.conj(mvec) * planet_runout]
    anc = np.r_[np.zeros(npl, complex), -mvec]
    d_s, hi_s, lo_s = _rect(stiffness_variation, geo.sun_contact_ratio)
    v_r = (
        stiffness_variation
        if spec.ring_stiffness_variation is None
        else (spec.ring_stiffness_variation)
    )
    d_r, hi_r, lo_r = _rect(v_r, geo.ring_contact_ratio)
    ring_sun = geo.ring_sun_phase if spec.ring_sun_mesh_phase is None else spec.ring_sun_mesh_phase
    phase0 = np.r_[
        np.mod(-sun_t * psi / (2 * np.pi), 1.0),
        np.mod(ring_t * psi / (2 * np.pi) + ring_sun, 1.0),
    ]
    duty = np.r_[np.full(npl, d_s), np.full(npl, d_r)]
    k_hi = np.r_[np.full(npl, hi_s), np.full(npl, hi_r)]
    k_lo = np.r_[np.full(npl, lo_s), np.full(npl, lo_r)]
    # face overlap ε_β = b sin β / (π m_n) of each mesh: its slices' cycles spread over it
    sin_b = math.sin(math.radians(helix_deg))
    overlap = np.r_[
        np.full(npl, spec.sun_face_width_mm * 1e-3 * sin_b / (math.pi * module_n)),
        np.full(npl, spec.ring_face_width_mm * 1e-3 * sin_b / (math.pi * module_n)),
    ]

    bear = np.zeros((npl, 2, n))
    pin = np.zeros((npl, 2))
    for i in range(npl):
        p = 3 + i
        bear[i, 0, dof(p, 0)] = bear[i, 1, dof(p, 1)] = 1.0
        bear[i, 0, dof(CARRIER, 0)] = bear[i, 1, dof(CARRIER, 1)] = -1.0
        bear[i, 0, tilt] = bear[i, 1, tilt + 1] = -tilt_lever_m
        bear[i, 0, dof(CARRIER, 2)] = radius * math.sin(psi[i])
        bear[i, 1, dof(CARRIER, 2)] = -radius * math.cos(psi[i])
        pin[i] = (pinhole[i] * tangent[i].real, pinhole[i] * tangent[i].imag)
    kb = np.full(npl, stiff["bearing"])
    cb = 2.0 * spec.bearing_damping_ratio * np.sqrt(kb * spec.planet_mass_kg)
    clear_b = np.full(npl, spec.planet_bearing_clearance_um * UM)
    fc = stiff["float_clearance"]
    k_stop, clear_s = (stiff["stop"], fc) if math.isfinite(fc) else (0.0, 0.0)
    return Stage(
        n_planets=npl,
        psi=psi,
        alpha=alpha,
        geometry=geo,
        mass=mass,
        k_lin=k_lin,
        k_cent=k_cent,
        c_lin=c_lin,
        g_unit=g_unit,
        grav=grav,
        torque=torque,
        cent=cent,
        spin=spin,
        w=w,
        kmean=kmean,
        cmesh=cmesh,
        backlash=backlash,
        te_amp=te_amp,
        te_phase=te_phase,
        run_re=run.real.copy(),
        run_im=run.imag.copy(),
        run_ratio=-ring_t / planet_t,
        anc_re=anc.real.copy(),
        anc_im=anc.imag.copy(),
        mesh_ratio=float(ring_t),
        phase0=phase0,
        duty=duty,
        k_hi=k_hi,
        k_lo=k_lo,
        bear=bear,
        kb=kb,
        cb=cb,
        clear_b=clear_b,
        pin=pin,
        k_stop=k_stop,
        clear_s=clear_s,
        drive_torsion=spec.drive_torsion_Nm_per_rad,
        carrier_torque=torque_Nm,
        overlap=overlap,
        tilt=tilt,
        tilt_lever=tilt_lever_m,
        tilt_stiffness=spec.shaft_tilt_Nm_per_rad,
        info={
            "sun_face_overlap": float(overlap[0]),
            "ring_face_overlap": float(overlap[-1]),
            "sun_contact_ratio": geo.sun_contact_ratio,
            "ring_contact_ratio": geo.ring_contact_ratio,
            "ring_sun_mesh_phase": ring_sun,
            "sun_mesh_damping_N_s_per_m": float(cmesh[0]),
            "ring_mesh_damping_N_s_per_m": float(cmesh[-1]),
        },
    )


def natural_frequencies(stage: Stage) -> np.ndarray:
    """Natural frequencies of the stage on its mean stiffness, Hz (ascending).

    Every contact closed at its mean stiffness (meshes, bearings), no speed
    terms: the modes Lin & Parker (1999) describe, and the highest of them is
    what a step resolving every retained mode would have to follow.
    """
    k = stage.k_lin + stage.w.T @ (stage.kmean[:, None] * stage.w)
    for i in range(stage.bear.shape[0]):
        k = k + stage.kb[i] * stage.bear[i].T @ stage.bear[i]
    root = 1.0 / np.sqrt(stage.mass)
    ev = np.linalg.eigvalsh(root[:, None] * k * root[None, :])
    return np.sqrt(np.clip(ev, 0.0, None)) / (2.0 * math.pi)
