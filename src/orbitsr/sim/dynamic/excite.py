"""Time grids and the slow excitations: speed and the spline's force.

The loop steps at ``dt`` (at least 20 steps per tooth-mesh period, an integer
number per output sample). The main-shaft moments and the spline's reaction
vary below 30 Hz, so they are made on a grid four times the output rate and
interpolated to the steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from orbitsr.sim.dynamic.coupling import Coupling, reaction

__all__ = ["Grid", "carrier_angle", "spline_force"]

FINE = 4  # the moment grid's rate over the output rate


@dataclass(frozen=True)
class Grid:
    """Step and output grids of one run."""

    dt: float
    every: int  # steps per output sample
    n_warm: int  # output samples before t = 0
    n_out: int  # output samples from t = 0

    @classmethod
    def of(cls, fs: float, mesh_hz: float, steps_per_mesh: float, warmup_s: float, n: int) -> Grid:
        every = max(1, math.ceil(steps_per_mesh * abs(mesh_hz) / fs))
        return cls(dt=1.0 / (fs * every), every=every, n_warm=math.ceil(warmup_s * fs), n_out=n)

    @property
    def n_steps(self) -> int:
        return (self.n_warm + self.n_out - 1) * self.every

    def step_times(self) -> np.ndarray:
        return (np.arange(self.n_steps + 1) - self.n_warm * self.every) * self.dt


def carrier_angle(
    t: np.ndarray, w0: float, variation: float, period: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Carrier angle, speed and acceleration, ω = ω0 (1 + v sin 2πt/T), angle 0 at t = 0."""
    if variation == 0.0:
        return w0 * t, np.full(t.shape, w0), np.zeros(t.shape)
    k = 2 * np.pi / period
    theta = w0 * (t - variation / k * (np.cos(k * t) - 1.0))
    return theta, w0 * (1.0 + variation * np.sin(k * t)), w0 * variation * k * np.cos(k * t)


def spline_force(
    c: Coupling,
    theta_sun: np.ndarray,
    omega_sun: np.ndarray,
    theta_c: np.ndarray,
    torque_Nm: float,
    misalignment_mrad: complex,
    length_m: float,
) -> np.ndarray:
    """The spline's reaction on the sun, carrier frame, N.

    The spline's moment (sun-shaft frame) turned into the fixed frame and then
    the carrier's; at the sun gear it is a lateral force ``−i M / L`` over the
    sun shaft's length.
    """
    m_shaft = reaction(c, theta_sun, omega_sun, torque_Nm, misalignment_mrad)
    m_carrier = m_shaft * np.exp(1j * (theta_sun - theta_c))
    return -1j * m_carrier / length_m
