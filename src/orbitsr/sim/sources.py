"""The error sources of the simulator, each an object with its own parameters.

A source adds to an :class:`Excitation`: path errors, mesh-stiffness
variation, forces on the sun, displacements the probes see directly, moments
on the main shaft, and planet-bearing loads. It also states the analytic
(small-error, linear) sun motion it should produce, from which the ground
truth is written. Parameters carry their unit in their name (``_um``,
``_deg``, ``_N``, ``_Nm``, ``_kg``) so case files read plainly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

import numpy as np

from orbitsr.exceptions import OrbitsrError
from orbitsr.kinematics import Kinematics
from orbitsr.run import Gearbox
from orbitsr.sim.stage import StageGeometry, linear_response

__all__ = ["SOURCES", "Component", "Context", "ErrorSource", "Excitation", "Moment"]

G = 9.81
UM = 1e-6


@dataclass(frozen=True)
class Component:
    """One harmonic of the sun motion a source should produce (the truth).

    ``u(t) ⊃ forward · e^{+i 2π f t} + backward · e^{-i 2π f t}`` in the probe
    frame (complex z + i y), f = harmonic × the kinematic source's mean
    frequency; both phasors at t = 0, in m.
    """

    source: str
    component: str
    kinematic: str
    harmonic: int
    forward: complex
    backward: complex


@dataclass(frozen=True)
class Moment:
    """A main-shaft moment ``amplitude · e^{i order θ_C}`` in the carrier frame, N·m."""

    source: str
    order: int
    amplitude: complex


@dataclass
class Context:
    """What a source needs to know about the stage and the run."""

    gearbox: Gearbox
    geometry: StageGeometry
    kin: Kinematics
    path_stiffness: float
    support_stiffness: float
    ring_radial_coupling: float
    non_torque_load_kN: float
    carrier_torque_Nm: float
    static_force: np.ndarray | None = None  # mean sun-mesh force per path, N
    sun_mesh_stiffness: float = math.inf

    @property
    def n_samples(self) -> int:
        return self.kin.n_samples

    @property
    def n_planets(self) -> int:
        return self.gearbox.n_planets

    def per_planet(self, value: float | Sequence[float], what: str) -> np.ndarray:
        """A scalar broadcast to every planet, or a list of one value per planet."""
        arr = np.atleast_1d(np.asarray(value, dtype=float))
        if arr.size == 1:
            return np.full(self.n_planets, float(arr[0]))
        if arr.size != self.n_planets:
            raise OrbitsrError(
                f"{what} has {arr.size} values: expected one, or one per planet ({self.n_planets})"
            )
        return arr

    def response(self, **kwargs: Any) -> tuple[complex, complex]:
        """Forward/backward sun whirl of a harmonic excitation (see ``linear_response``)."""
        return linear_response(
            self.geometry, self.path_stiffness, self.support_stiffness, **kwargs
        )

    def ring_mesh_direction(self) -> np.ndarray:
        """Force direction on the ring, with the radial part scaled by the coupling."""
        a = self.geometry.alpha
        g = self.geometry
        return math.cos(a) * g.tangent + self.ring_radial_coupling * math.sin(a) * g.radial


@dataclass
class Excitation:
    """Everything the sources add, sample by sample."""

    path_error: np.ndarray
    mesh_stiffness_factor: np.ndarray
    sun_force: np.ndarray
    probe: np.ndarray
    bearing_tangential: np.ndarray
    row_excess: np.ndarray
    moments: list[Moment] = field(default_factory=list)

    @classmethod
    def zeros(cls, n: int, n_planets: int) -> Excitation:
        return cls(
            path_error=np.zeros((n, n_planets)),
            mesh_stiffness_factor=np.ones((n, n_planets)),
            sun_force=np.zeros(n, complex),
            probe=np.zeros(n, complex),
            bearing_tangential=np.zeros((n, n_planets)),
            row_excess=np.zeros((n, n_planets)),
        )


@dataclass
class ErrorSource:
    """Base of every error source; ``enabled = false`` switches one off."""

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    enabled: bool = True

    def apply(self, ctx: Context, exc: Excitation) -> None:
        """Add this source's effects to ``exc``."""
        raise NotImplementedError

    def components(self, ctx: Context) -> list[Component]:
        """The sun motion this source should produce through the gear paths."""
        return []

    def parameters(self) -> dict[str, Any]:
        """Parameters as plain values (for the truth)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass
class CarrierRunout(ErrorSource):
    """Eccentricity between the carrier's axis of rotation and the ring gear.

    Seen from the carrier, the ring's centre turns backwards once per carrier
    revolution: ``d(t) = ε_C e^{i(β_C − θ_C)}``, which changes every ring mesh.
    """

    name: ClassVar[str] = "carrier_runout"
    description: ClassVar[str] = "carrier axis eccentric to the ring (1p)"
    eccentricity_um: float = 0.0
    angle_deg: float = 0.0

    def _d0(self) -> complex:
        return complex(self.eccentricity_um * UM * np.exp(1j * math.radians(self.angle_deg)))

    def apply(self, ctx: Context, exc: Excitation) -> None:
        d = self._d0() * np.exp(-1j * ctx.kin.angle("carrier"))
        m = ctx.ring_mesh_direction()
        exc.path_error -= np.real(np.conj(m)[None, :] * d[:, None])

    def components(self, ctx: Context) -> list[Component]:
        # E_i = -Re(conj(m_i) D e^{-iφ}) = Re(-m_i conj(D) e^{iφ}), φ = θ_C
        p = -ctx.ring_mesh_direction() * np.conj(self._d0())
        fwd, bwd = ctx.response(error_phasors=p)
        return [Component(self.name, "carrier_1p", "carrier", 1, fwd, bwd)]


@dataclass
class PlanetRunout(ErrorSource):
    """Planet gear eccentric to its bearing, turning with the planet.

    ``angle_deg`` is the eccentricity's direction at t = 0 from the planet's
    own radial direction, so identical planets assembled alike have the same
    angle. A planet's radial shift moves load between its two meshes only; its
    tangential shift compresses both: ``E_i = 2 cos α · (tangential part)``.
    """

    name: ClassVar[str] = "planet_runout"
    description: ClassVar[str] = "planet gear runout (planet spin in the carrier)"
    eccentricity_um: float | list[float] = 0.0
    angle_deg: float | list[float] = 0.0

    def _e0(self, ctx: Context) -> np.ndarray:
        eps = ctx.per_planet(self.eccentricity_um, "planet_runout.eccentricity_um") * UM
        beta = np.radians(ctx.per_planet(self.angle_deg, "planet_runout.angle_deg"))
        return eps * np.exp(1j * (beta + ctx.geometry.psi))

    def apply(self, ctx: Context, exc: Excitation) -> None:
        spin = ctx.kin.angle("planet_rel_carrier")  # decreasing: planets turn backwards
        ecc = self._e0(ctx)[None, :] * np.exp(1j * spin)[:, None]
        t = ctx.geometry.tangent
        exc.path_error += 2 * math.cos(ctx.geometry.alpha) * np.real(np.conj(t)[None, :] * ecc)

    def components(self, ctx: Context) -> list[Component]:
        # ecc = e0 e^{-iφ}, φ = (R/P) θ_C: E_i = Re(2 cos α t_i conj(e0) e^{iφ})
        p = 2 * math.cos(ctx.geometry.alpha) * ctx.geometry.tangent * np.conj(self._e0(ctx))
        fwd, bwd = ctx.response(error_phasors=p)
        return [Component(self.name, "planet_runout", "planet_rel_carrier", 1, fwd, bwd)]


@dataclass
class SunRunout(ErrorSource):
    """The probed sun surface eccentric to the sun gear's pitch centre.

    The floating sun puts its pitch centre where the meshes balance, so the
    probes see the eccentricity turn with the sun relative to the carrier.
    """

    name: ClassVar[str] = "sun_runout"
    description: ClassVar[str] = "sun runout (sun relative to the carrier, 1x)"
    eccentricity_um: float = 0.0
    angle_deg: float = 0.0

    def _e0(self) -> complex:
        return complex(self.eccentricity_um * UM * np.exp(1j * math.radians(self.angle_deg)))

    def apply(self, ctx: Context, exc: Excitation) -> None:
        exc.probe += self._e0() * np.exp(1j * ctx.kin.angle("sun_rel_carrier"))

    def components(self, ctx: Context) -> list[Component]:
        return [Component(self.name, "sun_runout", "sun_rel_carrier", 1, self._e0(), 0j)]


@dataclass
class PlanetPositionError(ErrorSource):
    """Tangential pinhole position error per planet (constant)."""

    name: ClassVar[str] = "planet_position_error"
    description: ClassVar[str] = "planet pinhole tangential position error (load share)"
    tangential_um: float | list[float] = 0.0

    def path_errors(self, ctx: Context) -> np.ndarray:
        """``E_i = 2 cos α δ_i``: a tangential shift compresses both meshes."""
        delta = ctx.per_planet(self.tangential_um, "planet_position_error.tangential_um") * UM
        return 2 * math.cos(ctx.geometry.alpha) * delta

    def apply(self, ctx: Context, exc: Excitation) -> None:
        exc.path_error += self.path_errors(ctx)[None, :]


@dataclass
class MeshVariation(ErrorSource):
    """Transmission error and stiffness variation at the tooth-mesh frequency.

    Planet ``i`` meshes with a phase lag of ``S ψ_i`` (mod 2π) on the sun: zero
    for every planet of an in-phase stage such as the GRC's, where only the
    differences between planets' transmission errors move the sun.
    """

    name: ClassVar[str] = "mesh_variation"
    description: ClassVar[str] = "tooth-mesh transmission error and stiffness variation"
    transmission_error_um: float | list[float] = 0.0
    phase_deg: float | list[float] = 0.0
    stiffness_variation: float = 0.0

    def _phase_lag(self, ctx: Context) -> np.ndarray:
        return np.mod(ctx.gearbox.sun_teeth * ctx.geometry.psi, 2 * np.pi)

    def _p(self, ctx: Context) -> np.ndarray:
        te = ctx.per_planet(self.transmission_error_um, "mesh_variation.transmission_error_um")
        phase = np.radians(ctx.per_planet(self.phase_deg, "mesh_variation.phase_deg"))
        return te * UM * np.exp(1j * (phase - self._phase_lag(ctx)))

    def apply(self, ctx: Context, exc: Excitation) -> None:
        theta = ctx.kin.angle("mesh")
        exc.path_error += np.real(self._p(ctx)[None, :] * np.exp(1j * theta)[:, None])
        if self.stiffness_variation:
            lag = self._phase_lag(ctx)
            exc.mesh_stiffness_factor *= 1.0 + self.stiffness_variation * np.cos(
                theta[:, None] - lag[None, :]
            )

    def components(self, ctx: Context) -> list[Component]:
        p = self._p(ctx)
        if self.stiffness_variation and ctx.static_force is not None:
            # Stiffness variation on unequal static loads acts as an error:
            # dk_p/k_p = (k_p/k_s) dk_s/k_s, times the static compression F_i/k_p.
            frac = self.stiffness_variation * ctx.path_stiffness / ctx.sun_mesh_stiffness
            lag = self._phase_lag(ctx)
            p = p + frac * ctx.static_force / ctx.path_stiffness * np.exp(-1j * lag)
        fwd, bwd = ctx.response(error_phasors=p)
        return [Component(self.name, "mesh", "mesh", 1, fwd, bwd)]


@dataclass
class GearCouplingMisalignment(ErrorSource):
    """The dynamometer gear coupling's residual moment on the main shaft.

    Tooth-to-tooth friction differences leave a moment turning at twice the
    shaft speed in the shaft's frame, with weaker even harmonics. Its size
    follows the coupling misalignment, which the non-torque load changes:
    ``M_2p(F) = M_2p(0) · |1 + a F + b F²|`` (F in kN; the defaults of a, b
    reproduce the 2p column of the paper's Table 2).
    """

    name: ClassVar[str] = "gear_coupling_misalignment"
    description: ClassVar[str] = "main-shaft gear coupling 2p residual moment (and 4p, 6p)"
    moment_2p_Nm: float = 0.0
    phase_deg: float = 0.0
    load_linear_per_kN: float = 6.05e-3
    load_quadratic_per_kN2: float = 6.6e-5
    harmonic_ratios: dict[str, float] = field(default_factory=lambda: {"4": 0.08, "6": 0.04})
    harmonic_phases_deg: dict[str, float] = field(default_factory=lambda: {"4": 40.0, "6": -70.0})

    def scale(self, load_kN: float) -> float:
        return abs(
            1.0 + self.load_linear_per_kN * load_kN + self.load_quadratic_per_kN2 * load_kN**2
        )

    def apply(self, ctx: Context, exc: Excitation) -> None:
        m2 = self.moment_2p_Nm * self.scale(ctx.non_torque_load_kN)
        exc.moments.append(Moment(self.name, 2, m2 * np.exp(1j * math.radians(self.phase_deg))))
        for order, ratio in self.harmonic_ratios.items():
            phase = math.radians(self.harmonic_phases_deg.get(order, 0.0))
            exc.moments.append(Moment(self.name, int(order), m2 * ratio * np.exp(1j * phase)))


@dataclass
class SunSplineCoupling(ErrorSource):
    """The sun spline coupling's reaction: a force on the sun turning at 2ω_S."""

    name: ClassVar[str] = "sun_spline_coupling"
    description: ClassVar[str] = "sun spline coupling 2p reaction (2x sun speed)"
    force_N: float = 0.0
    phase_deg: float = 0.0

    def _c(self) -> complex:
        return complex(self.force_N * np.exp(1j * math.radians(self.phase_deg)))

    def apply(self, ctx: Context, exc: Excitation) -> None:
        exc.sun_force += self._c() * np.exp(1j * ctx.kin.angle("sun", 2))

    def components(self, ctx: Context) -> list[Component]:
        fwd, bwd = ctx.response(force_forward=self._c())
        return [Component(self.name, "sun_2p", "sun", 2, fwd, bwd)]


@dataclass
class Gravity(ErrorSource):
    """Weight of the sun (on the meshes) and of each planet (on its bearing).

    Gravity is fixed in space, so the carrier sees it turn backwards at 1p:
    a 1p sun motion and a 1p cycle of every planet's load share.
    """

    name: ClassVar[str] = "gravity"
    description: ClassVar[str] = "weight of sun and planets (1p in the carrier)"
    sun_mass_kg: float = 0.0
    planet_mass_kg: float = 0.0

    def apply(self, ctx: Context, exc: Excitation) -> None:
        down = -np.exp(-1j * ctx.kin.angle("carrier"))  # -Z, seen from the carrier
        exc.sun_force += self.sun_mass_kg * G * down
        t = ctx.geometry.tangent
        # the bearing pushes the planet forward; weight along +t relieves it
        exc.bearing_tangential -= (
            self.planet_mass_kg * G * np.real(np.conj(t)[None, :] * down[:, None])
        )

    def components(self, ctx: Context) -> list[Component]:
        fwd, bwd = ctx.response(force_backward=-self.sun_mass_kg * G)
        return [Component(self.name, "carrier_1p", "carrier", 1, fwd, bwd)]


@dataclass
class MainShaftBending(ErrorSource):
    """Rotor-weight and non-torque bending of the main shaft (fixed in space).

    The moment vector lies along +Y for a downward load upwind of the main
    bearing; the non-torque load F (kN, upward positive) at lever arm L
    subtracts from the rotor weight's moment. Seen from the carrier it turns
    backwards at 1p. It reaches the sun only through structural compliance
    (the flexible fidelity) and tilts the planet rows.
    """

    name: ClassVar[str] = "main_shaft_bending"
    description: ClassVar[str] = "rotor weight and non-torque bending moment (1p)"
    rotor_moment_Nm: float = 0.0
    lever_arm_m: float = 0.0

    def apply(self, ctx: Context, exc: Excitation) -> None:
        fixed = 1j * (self.rotor_moment_Nm - 1e3 * ctx.non_torque_load_kN * self.lever_arm_m)
        exc.moments.append(Moment(self.name, -1, complex(fixed)))


@dataclass
class RowLoadAsymmetry(ErrorSource):
    """Upwind planet-bearing rows carry more than the downwind ones.

    ``upwind_excess`` is (upwind − downwind) / (upwind + downwind): 0.13 makes
    the upwind row carry 30 % more, as measured on the GRC dynamometer.
    """

    name: ClassVar[str] = "row_load_asymmetry"
    description: ClassVar[str] = "constant upwind/downwind bearing-row load split"
    upwind_excess: float = 0.0

    def apply(self, ctx: Context, exc: Excitation) -> None:
        exc.row_excess += self.upwind_excess


SOURCES: dict[str, type[ErrorSource]] = {
    cls.name: cls
    for cls in (
        CarrierRunout,
        PlanetRunout,
        SunRunout,
        PlanetPositionError,
        MeshVariation,
        GearCouplingMisalignment,
        SunSplineCoupling,
        Gravity,
        MainShaftBending,
        RowLoadAsymmetry,
    )
}
