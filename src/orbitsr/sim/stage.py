"""The quasi-static floating-sun planetary stage, solved at every sample.

Each planet is one load path between the sun and the fixed ring: the sun mesh,
the planet (free to turn and to float radially) and the ring mesh, carried by
the planet bearing on the carrier. Radial planet motion and planet rotation
move load between the two meshes but not the sum of their compressions, so a
path is one spring of stiffness ``k_p`` along the sun mesh's line of action
whose free length is changed by the path error ``E_i`` (the sum of the errors
of both meshes and twice the tangential position error times cos α). The sun
floats on a support (the spline coupling, and a stop past the float
clearance). ``docs/simulator.md`` derives every relation used here.

Coordinates: the probe (carrier) frame, complex ``z + i y``; planet ``i`` at
angle ψ_i from +Z towards +Y; tangential unit ``t_i = i e^{iψ_i}``; the force of
planet ``i`` on the sun acts along ``n_i = t_i e^{iα}``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from orbitsr.run import Gearbox

__all__ = ["StageGeometry", "StageStiffness", "linear_response", "solve_stage"]


@dataclass(frozen=True)
class StageStiffness:
    """Stiffnesses of the stage (N/m) and the float of the sun.

    Attributes
    ----------
    sun_mesh, ring_mesh : float
        Mesh stiffness along the line of action.
    bearing : float
        Tangential stiffness of a planet bearing.
    support : float
        Radial stiffness holding the sun (the spline coupling); small = a
        floating sun, large = a sun held in place.
    float_clearance : float
        Radial travel of the sun before it meets a stop, m (inf = no stop).
    stop : float
        Stiffness of the stop beyond the clearance.
    """

    sun_mesh: float = 3.0e9
    ring_mesh: float = 3.5e9
    bearing: float = 2.5e9
    support: float = 1.0e6
    float_clearance: float = math.inf
    stop: float = 2.0e10

    def path(self, alpha: float) -> float:
        """Stiffness ``k_p`` of one load path: the meshes and the bearing in series.

        The bearing enters through (2 cos α)²: the planet's tangential
        deflection changes both mesh compressions by cos α, and the bearing
        carries the tangential components of both mesh forces.
        """
        c = 2.0 * math.cos(alpha)
        return 1.0 / (1.0 / self.sun_mesh + 1.0 / self.ring_mesh + c * c / self.bearing)


@dataclass(frozen=True)
class StageGeometry:
    """Directions of the load paths in the probe frame."""

    psi: np.ndarray  # planet angles ψ_i, rad
    alpha: float  # pressure angle, rad
    sun_base_radius: float  # m

    @classmethod
    def of(cls, gearbox: Gearbox, normal_module_m: float, helix_deg: float) -> StageGeometry:
        """Geometry of ``gearbox`` with the given normal module and helix angle."""
        pitch_radius = (
            normal_module_m * gearbox.sun_teeth / (2.0 * math.cos(math.radians(helix_deg)))
        )
        return cls(
            psi=gearbox.planet_angles_rad,
            alpha=gearbox.pressure_angle_rad,
            sun_base_radius=pitch_radius * math.cos(gearbox.pressure_angle_rad),
        )

    @property
    def tangent(self) -> np.ndarray:
        """Tangential unit vectors t_i (complex)."""
        return 1j * np.exp(1j * self.psi)

    @property
    def radial(self) -> np.ndarray:
        """Radial unit vectors r_i (complex)."""
        return np.exp(1j * self.psi)

    @property
    def line_of_action(self) -> np.ndarray:
        """Direction n_i of each planet's force on the sun (complex)."""
        return self.tangent * np.exp(1j * self.alpha)


def _assemble(
    n: np.ndarray, k: np.ndarray, e: np.ndarray, f: np.ndarray, total: np.ndarray, kc: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The 3x3 system per sample for x = (u_z, u_y, s)."""
    a = np.stack([n.real, n.imag], axis=-1)  # (n_planets, 2)
    m = np.empty((*k.shape[:-1], 3, 3))
    m[..., :2, :2] = np.einsum("...i,ij,ik->...jk", k, a, a)
    m[..., 0, 0] += kc
    m[..., 1, 1] += kc
    ka = np.einsum("...i,ij->...j", k, a)
    m[..., :2, 2] = -ka
    m[..., 2, :2] = -ka
    m[..., 2, 2] = k.sum(axis=-1)
    rhs = np.empty((*k.shape[:-1], 3))
    rhs[..., :2] = np.einsum("...i,ij->...j", k * e, a)
    rhs[..., 0] += f.real
    rhs[..., 1] += f.imag
    rhs[..., 2] = total - (k * e).sum(axis=-1)
    return m, rhs


def solve_stage(
    geometry: StageGeometry,
    path_stiffness: np.ndarray,
    path_error: np.ndarray,
    sun_force: np.ndarray,
    total_force: np.ndarray,
    stiffness: StageStiffness,
    *,
    max_iter: int = 50,
) -> tuple[np.ndarray, np.ndarray]:
    """Sun position and path forces at every sample.

    Parameters
    ----------
    geometry : StageGeometry
    path_stiffness : array (N, n_planets)
        ``k_p`` of each path at each sample (varies with mesh stiffness).
    path_error : array (N, n_planets)
        Path error ``E_i``, m (positive = a longer path, more compression).
    sun_force : complex array (N,)
        External force on the sun (gravity, spline reaction), N.
    total_force : array (N,)
        Sum of the sun-mesh forces the torque requires, ``T_sun / r_b``, N.
    stiffness : StageStiffness
        For the support and the stop.

    Returns
    -------
    u : complex array (N,)
        Sun centre in the probe frame, m.
    force : array (N, n_planets)
        Sun-mesh force of each path, N.

    Notes
    -----
    With the stop engaged the support is nonlinear; it is solved by Newton's
    method from the stop-free solution (the stop force is convex, so the
    iteration converges monotonically), until the sun moves by under 0.1 pm.
    """
    n = geometry.line_of_action
    kc = np.full(path_error.shape[0], stiffness.support)
    m, rhs = _assemble(n, path_stiffness, path_error, sun_force, total_force, kc)
    x = np.linalg.solve(m, rhs[..., None])[..., 0]
    c, k_stop = stiffness.float_clearance, stiffness.stop
    for _ in range(max_iter if math.isfinite(c) else 0):
        # Newton on m x - rhs + g(u) = 0, g the stop's radial force past the clearance
        uv = x[:, :2]
        r = np.hypot(uv[:, 0], uv[:, 1])
        over = r > c
        if not over.any():
            break
        safe = np.where(over, r, 1.0)
        residual = np.einsum("nij,nj->ni", m, x) - rhs
        residual[:, :2] += np.where(over, k_stop * (r - c) / safe, 0.0)[:, None] * uv
        jac = m.copy()
        unit = uv / safe[:, None]
        outer = unit[:, :, None] * unit[:, None, :]
        ratio = np.where(over, c / safe, 0.0)[:, None, None]
        jac[:, :2, :2] += np.where(
            over[:, None, None], k_stop * ((1.0 - ratio) * np.eye(2) + ratio * outer), 0.0
        )
        step = np.linalg.solve(jac, residual[..., None])[..., 0]
        x = x - step
        if np.abs(step[:, :2]).max() < 1e-13:
            break
    u = x[:, 0] + 1j * x[:, 1]
    proj = np.real(np.conj(n)[None, :] * u[:, None])
    force = path_stiffness * (path_error + x[:, 2:3] - proj)
    return u, force


def linear_response(
    geometry: StageGeometry,
    path_stiffness: float,
    support: float,
    error_phasors: np.ndarray | None = None,
    force_forward: complex = 0.0,
    force_backward: complex = 0.0,
) -> tuple[complex, complex]:
    """Forward and backward whirl of the sun for a harmonic excitation.

    The excitation varies with a phase φ(t) that grows with time: path errors
    ``E_i = Re(P_i e^{iφ})`` and a sun force ``f = C_f e^{iφ} + C_b e^{-iφ}``.
    The small-error, constant-stiffness solution is ``u = F e^{iφ} + B e^{-iφ}``.

    Returns
    -------
    (F, B) : complex
        Forward and backward whirl phasors, m.
    """
    npl = geometry.psi.size
    k = np.full((2, npl), path_stiffness)
    p = np.zeros(npl, complex) if error_phasors is None else np.asarray(error_phasors, complex)
    # the excitation at phase 0 and at phase pi/2
    errors = np.stack([p.real, -p.imag])
    forces = np.array([force_forward + force_backward, 1j * (force_forward - force_backward)])
    # the mean force only turns the sun; it is not part of the harmonic response
    zero = np.zeros(2)
    m, rhs = _assemble(geometry.line_of_action, k, errors, forces, zero, np.full(2, support))
    x = np.linalg.solve(m, rhs[..., None])[..., 0]
    uc, us = x[0, 0] + 1j * x[0, 1], x[1, 0] + 1j * x[1, 1]
    return complex((uc - 1j * us) / 2), complex((uc + 1j * us) / 2)
