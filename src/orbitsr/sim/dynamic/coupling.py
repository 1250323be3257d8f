"""Reaction of a misaligned gear (or spline) coupling, tooth by tooth.

A coupling of N teeth at pitch radius r carries torque T, tooth k at angle
a_k = 2πk/N in the shaft's frame. Its axis is tilted against the mating
part's by a misalignment γ fixed in space (complex, z + i y, mrad). Tooth k
then slides axially, x_k = r|γ| sin b_k with b_k = θ + a_k − arg γ the tooth's
angle from the tilt, θ the shaft's angle: twice a revolution the sliding
reverses. Two reactions follow.

- **Friction.** Each tooth's axial friction f_k = −μ_k W_k tanh(ẋ_k / v_s)
  acts at radius r, a moment r f_k along i e^{i a_k} (shaft frame). With every
  μ_k equal the moments add to one fixed in space (a backward 1p in the shaft
  frame); the tooth-to-tooth scatter of μ_k leaves a residual. The sliding
  direction flips between b and b + π, so the residual has only odd orders in
  the shaft frame (1, 3, 5 ...): even orders 0, 2, 4, 6 in the fixed frame.
- **Contact pattern.** The tilt loads the teeth unevenly, the same at b and
  b + π: W_k ∝ (1 + η_k) max(0, 1 + w cos 2b_k), w = (modulation per mrad)·|γ|,
  η_k the tooth's spacing scatter. Unequal tooth loads along the tangents
  i e^{i a_k} add to a shear force on the shaft (even orders 2, 4, 6 in the
  shaft frame, 4 and 6 from the clipping once teeth unload), a moment over
  the lever to the main bearing.

Coulomb friction does not grow with |γ| (only its direction follows γ); the
contact pattern does. ``docs/simulator.md`` shows what each gives at the probes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Coupling", "reaction"]


@dataclass(frozen=True)
class Coupling:
    """One coupling: geometry, friction and its teeth's scatter."""

    teeth: int
    pitch_radius_m: float
    friction: float
    friction_spread: float
    load_spread: float
    load_modulation_per_mrad: float
    lever_m: float
    slip_velocity_m_s: float
    seed: int

    def scatter(self) -> tuple[np.ndarray, np.ndarray]:
        """Each tooth's friction coefficient and load factor (fixed by ``seed``)."""
        rng = np.random.default_rng(self.seed)
        mu = self.friction * (1.0 + self.friction_spread * rng.standard_normal(self.teeth))
        eta = self.load_spread * rng.standard_normal(self.teeth)
        return np.clip(mu, 0.0, None), eta


def reaction(
    c: Coupling,
    theta: np.ndarray,
    omega: np.ndarray | float,
    torque_Nm: float,
    misalignment_mrad: complex,
    *,
    friction: bool = True,
    pattern: bool = True,
    chunk: int = 4096,
) -> np.ndarray:
    """Moment of the coupling on its shaft, in the shaft's rotating frame, N·m.

    Parameters
    ----------
    c : Coupling
    theta : array (N,)
        The shaft's angle, rad.
    omega : array (N,) or float
        Its speed, rad/s.
    torque_Nm : float
    misalignment_mrad : complex
        Fixed in space, z + i y.
    friction, pattern : bool
        Switch each reaction (for the truth).

    Returns
    -------
    complex array (N,)
        ``M_z + i M_y`` in the shaft frame.
    """
    gamma = misalignment_mrad * 1e-3
    mag = abs(gamma)
    out = np.zeros(theta.shape, complex)
    if mag == 0.0 or torque_Nm == 0.0:
        return out
    mu, eta = c.scatter()
    a = 2 * np.pi * np.arange(c.teeth) / c.teeth
    lever = 1j * np.exp(1j * a)
    w = c.load_modulation_per_mrad * mag * 1e3
    w_mean = 1.0 / c.teeth
    omega_arr = np.broadcast_to(np.asarray(omega, float), theta.shape)
    for lo in range(0, theta.size, chunk):
        th = theta[lo : lo + chunk, None]
        b = th + a[None, :] - np.angle(gamma)
        shape = np.clip(1.0 + w * np.cos(2 * b), 0.0, None)
        load = (1.0 + eta)[None, :] * shape
        # tooth loads share the torque: sum_k W_k r = T
        load *= torque_Nm / c.pitch_radius_m / load.sum(axis=1, keepdims=True)
        m = np.zeros(th.shape[0], complex)
        if friction:
            slide = c.pitch_radius_m * mag * omega_arr[lo : lo + chunk, None] * np.cos(b)
            f = -mu[None, :] * load * np.tanh(slide / c.slip_velocity_m_s)
            m += c.pitch_radius_m * (f * lever[None, :]).sum(axis=1)
        if pattern:
            shear = ((load - torque_Nm / c.pitch_radius_m * w_mean) * lever[None, :]).sum(axis=1)
            m += -1j * c.lever_m * shear
        out[lo : lo + chunk] = m
    return out
