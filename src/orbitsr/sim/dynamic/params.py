"""What only the dynamic model needs: the ``[CASE.dynamic]`` table, and the gear geometry.

Every value carries its unit in its name, as in the rest of ``cases.toml``.
Defaults are estimates for the GRC planetary stage (``docs/simulator.md``,
"Dynamic model", says where each comes from). Importing this module does not
import numba.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from orbitsr.exceptions import CaseError

__all__ = ["DynamicSpec", "GearGeometry", "contact_ratio", "ring_sun_mesh_phase"]


@dataclass
class DynamicSpec:
    """Masses, contacts, damping, couplings and the time step of the dynamic model.

    Attributes
    ----------
    sun_mass_kg, planet_mass_kg, carrier_mass_kg, ring_mass_kg : float
        Masses (the weights gravity puts on the sun and planets come from the
        case's ``[sources.gravity]`` when it is on; these are the inertias).
    sun_inertia_kgm2, planet_inertia_kgm2, carrier_inertia_kgm2, ring_inertia_kgm2 : float
        Polar moments of inertia.
    carrier_support_N_per_m : float
        Radial stiffness of the carrier bearings.
    shaft_tilt_Nm_per_rad : float
        Tilt stiffness of the main shaft and carrier at the carrier (the
        main-shaft moment over the carrier's slope). Calibrated: it makes
        grc-rated's sun move 0.155 µm per kN·m of fixed-space moment (the
        quasi-static model's ``compliance_um_per_kNm``), docs/simulator.md.
    carrier_tilt_inertia_kgm2 : float
        Transverse moment of inertia of carrier and main shaft about the tilt
        centre.
    carrier_tilt_lever_m : float
        Axial distance from the tilt centre to the gear plane: a slope φ
        shifts the planets' pins by L φ.
    ring_mount_N_per_m, ring_torsion_Nm_per_rad : float
        The ring on the housing: radial and torsional stiffness.
    drive_torsion_Nm_per_rad : float
        Main-shaft torsion between the (prescribed-speed) rotor and the carrier.
    planet_bearing_clearance_um : float
        Radial clearance of each planet bearing (contact on closure).
    backlash_um : float
        Backlash along the line of action of every mesh (contact lost across it).
    mesh_damping_ratio, support_damping_ratio, bearing_damping_ratio : float
        Viscous damping as a fraction of critical for each element with the
        masses it joins.
    ring_stiffness_variation : float or None
        First-harmonic amplitude of the ring meshes' stiffness variation (None:
        the sun meshes' value, ``[sources.mesh_variation].stiffness_variation``).
    sun_face_width_mm, ring_face_width_mm : float
        Contact face width of the sun-planet and planet-ring meshes (GRC: sun
        220 mm, planet 227.5 mm). The helical mesh is sliced across it: the
        face overlap ε_β = b sin β / (π m_n) (0.914 and 0.945) spreads the
        slices' contact cycles, so the stiffness cycle is continuous and its
        first harmonic is ``stiffness_variation`` × sinc(ε_β) (0.093, 0.058).
    ring_sun_mesh_phase : float or None
        Phase of each planet's ring-mesh contact cycle ahead of its sun-mesh
        cycle, in mesh cycles. None (the default): from the geometry, for
        standard tooth thicknesses (:func:`ring_sun_mesh_phase`; 0.228 for the
        GRC). Give a number where the gears' tooth thicknesses are known to
        differ.
    coupling_teeth, coupling_pitch_radius_m : float
        The dynamometer gear coupling.
    coupling_friction, coupling_friction_spread : float
        Mean tooth friction coefficient, and the standard deviation of each
        tooth's coefficient about it (relative).
    coupling_load_spread : float
        Standard deviation of each tooth's share of the torque (relative;
        spacing errors).
    coupling_misalignment_mrad : list of 2 floats
        Misalignment (z, y components, fixed in space) at no non-torque load.
    coupling_misalignment_mrad_per_kN : list of 2 floats
        Its change per kN of non-torque load (upward positive).
    coupling_load_modulation_per_mrad : float
        How much the tooth load varies around the coupling per mrad of
        misalignment (the contact pattern; teeth unload past 1).
    coupling_lever_m : float
        Distance from the coupling to the main bearing: its shear force's arm.
    coupling_slip_velocity_mm_s : float
        Sliding speed below which tooth friction is not yet fully developed.
    coupling_seed : int
        Seed of the tooth-to-tooth scatter: the same coupling in every case.
    spline_teeth, spline_pitch_radius_m, spline_friction, spline_friction_spread,
    spline_load_spread, spline_load_modulation_per_mrad, spline_length_m : float
        The same for the sun's spline coupling; its lever is the sun shaft.
    spline_misalignment_mrad : list of 2 floats
        Tilt of the sun's spline seat (fixed in space).
    steps_per_mesh : float
        Internal steps per tooth-mesh period (at least 20).
    warmup_s : float
        Time integrated before t = 0 and discarded (the start-up transient).
    truth_revolutions : float
        Length of the stretch on which the per-mechanism truth is found by
        switching mechanisms off, in carrier revolutions.
    newton_tol_m : float
        Newton stops when no coordinate changes by more than this.
    newton_max_iter : int
        Newton iterations a step may take before it counts as not converged.
    max_step_halvings : int
        A step whose Newton does not converge is redone in 2, 4, …,
        2**max_step_halvings sub-steps; past that the run stops with a
        :class:`~orbitsr.exceptions.SimulationError`.
    """

    sun_mass_kg: float = 120.0
    planet_mass_kg: float = 170.0
    carrier_mass_kg: float = 1500.0
    ring_mass_kg: float = 900.0
    sun_inertia_kgm2: float = 0.7
    planet_inertia_kgm2: float = 3.3
    carrier_inertia_kgm2: float = 90.0
    ring_inertia_kgm2: float = 250.0
    carrier_support_N_per_m: float = 5.0e9
    ring_mount_N_per_m: float = 5.0e9
    shaft_tilt_Nm_per_rad: float = 1.0e9
    carrier_tilt_inertia_kgm2: float = 60.0
    carrier_tilt_lever_m: float = 0.5
    ring_torsion_Nm_per_rad: float = 5.0e8
    drive_torsion_Nm_per_rad: float = 1.0e8
    planet_bearing_clearance_um: float = 60.0
    backlash_um: float = 300.0
    mesh_damping_ratio: float = 0.05
    support_damping_ratio: float = 0.02
    bearing_damping_ratio: float = 0.02
    ring_stiffness_variation: float | None = None
    ring_sun_mesh_phase: float | None = None
    sun_face_width_mm: float = 220.0
    ring_face_width_mm: float = 227.5
    coupling_teeth: int = 60
    coupling_pitch_radius_m: float = 0.25
    coupling_friction: float = 0.1
    coupling_friction_spread: float = 0.2
    coupling_load_spread: float = 0.05
    coupling_misalignment_mrad: list[float] | None = None
    coupling_misalignment_mrad_per_kN: list[float] | None = None
    coupling_load_modulation_per_mrad: float = 0.5
    coupling_lever_m: float = 1.0
    coupling_slip_velocity_mm_s: float = 0.02
    coupling_seed: int = 1
    spline_teeth: int = 30
    spline_pitch_radius_m: float = 0.08
    spline_friction: float = 0.1
    spline_friction_spread: float = 0.2
    spline_load_spread: float = 0.05
    spline_load_modulation_per_mrad: float = 0.5
    spline_length_m: float = 0.6
    spline_misalignment_mrad: list[float] | None = None
    steps_per_mesh: float = 20.0
    warmup_s: float = 1.0
    truth_revolutions: float = 4.0
    newton_tol_m: float = 1e-11
    newton_max_iter: int = 30
    max_step_halvings: int = 8

    def __post_init__(self) -> None:
        for name in (
            "coupling_misalignment_mrad",
            "coupling_misalignment_mrad_per_kN",
            "spline_misalignment_mrad",
        ):
            value = getattr(self, name)
            if value is None:
                setattr(self, name, [0.0, 0.0])
            elif len(value) != 2:
                raise CaseError(
                    f"[dynamic] {name} = {value!r}: expected two numbers (z, y), "
                    f"got {len(value)}; write e.g. {name} = [0.4, 0.1]"
                )
        if self.steps_per_mesh < 20:
            raise CaseError(
                f"[dynamic] steps_per_mesh = {self.steps_per_mesh}: expected at least 20 "
                "steps per tooth-mesh period (fewer would not resolve the mesh stiffness "
                "cycle); raise it"
            )
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and (value < 0 or not math.isfinite(value)):
                raise CaseError(
                    f"[dynamic] {f.name} = {value}: expected a finite value >= 0; fix the case"
                )

    def parameters(self) -> dict[str, Any]:
        """Plain values for the truth."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def contact_ratio(
    z1: int, z2: int, module_t: float, alpha: float, internal: bool = False
) -> float:
    """Transverse contact ratio of a standard (unshifted, full-depth) gear pair.

    ``z2`` is the ring for ``internal``. Tip radii are pitch radius ± one
    normal module (here the transverse module, to first order in the helix).
    """
    r1, r2 = module_t * z1 / 2, module_t * z2 / 2
    rb1, rb2 = r1 * math.cos(alpha), r2 * math.cos(alpha)
    pitch = math.pi * module_t * math.cos(alpha)
    a1 = math.sqrt((r1 + module_t) ** 2 - rb1**2)
    if internal:
        a2 = math.sqrt((r2 - module_t) ** 2 - rb2**2)
        return (a1 - a2 + (r2 - r1) * math.sin(alpha)) / pitch
    a2 = math.sqrt((r2 + module_t) ** 2 - rb2**2)
    return (a1 + a2 - (r1 + r2) * math.sin(alpha)) / pitch


def ring_sun_mesh_phase(planet: int, ring: int, module_t: float, alpha: float) -> float:
    """How far (mesh cycles, in [0, 1)) a planet's ring-mesh contact cycle leads its
    sun-mesh cycle, for standard (unshifted, half-pitch-thick, full-depth) teeth.

    A cycle starts when a tooth pair enters contact (then two pairs mesh for the
    contact ratio's fractional part). The sun and ring pitch points sit at
    opposite ends of the planet's diameter, and the two meshes load opposite
    flanks of its teeth (both push the planet forwards): with a half-pitch tooth
    the loaded flanks pass the two pitch points together for an odd planet tooth
    count, half a cycle apart for an even one, i.e. (Z_P − 1)/2 pitches. Each
    mesh enters contact its approach length before its pitch point: at the sun
    mesh (the sun drives) where the planet's tip cuts the line of action,
    a_s = √(r_aP² − r_bP²) − r_P sin α; at the ring mesh (the planet drives,
    seen from the carrier) where the ring's tip does,
    a_r = r_R sin α − √(r_aR² − r_bR²). So the ring's cycle leads by
    (a_r − a_s)/p_b + (Z_P − 1)/2, mod 1 (p_b the base pitch).
    """
    c, s = math.cos(alpha), math.sin(alpha)
    rp, rr = module_t * planet / 2, module_t * ring / 2
    a_s = math.sqrt((rp + module_t) ** 2 - (rp * c) ** 2) - rp * s
    a_r = rr * s - math.sqrt((rr - module_t) ** 2 - (rr * c) ** 2)
    pitch = math.pi * module_t * c
    return ((a_r - a_s) / pitch + (planet - 1) / 2) % 1.0


@dataclass(frozen=True)
class GearGeometry:
    """Base radii, centre distance and contact ratios of the stage."""

    sun_base: float
    planet_base: float
    ring_base: float
    centre_distance: float
    sun_contact_ratio: float
    ring_contact_ratio: float
    ring_sun_phase: float  # standard teeth: see ring_sun_mesh_phase

    @classmethod
    def of(
        cls, ring: int, planet: int, sun: int, alpha: float, module_n: float, helix_deg: float
    ) -> GearGeometry:
        mt = module_n / math.cos(math.radians(helix_deg))
        c = math.cos(alpha)
        return cls(
            sun_base=mt * sun / 2 * c,
            planet_base=mt * planet / 2 * c,
            ring_base=mt * ring / 2 * c,
            centre_distance=mt * (sun + planet) / 2,
            sun_contact_ratio=contact_ratio(sun, planet, mt, alpha),
            ring_contact_ratio=contact_ratio(planet, ring, mt, alpha, internal=True),
            ring_sun_phase=ring_sun_mesh_phase(planet, ring, mt, alpha),
        )
