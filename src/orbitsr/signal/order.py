"""Order tracking: resample signals to uniform carrier angle.

A line locked to a shaft moves in Hz when the speed changes; resampled at
equal steps of carrier angle it stays at one order (cycles per revolution).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import signal as sps

from orbitsr.kinematics import Kinematics

__all__ = ["needs_order_tracking", "order_track"]

# the highest order a spectrum is read at (the GRC's mesh is order 99)
HIGHEST_ORDER_OF_INTEREST = 100.0
UPSAMPLE = 8


def needs_order_tracking(kin: Kinematics, duration_s: float, fraction: float = 0.5) -> bool:
    """True if the speed spread smears the highest line by more than ``fraction`` of a bin.

    A bin is 1/T; a line of order q spreads over q·(f_C,max − f_C,min).
    """
    theta = kin.carrier_angle
    if theta.size < 3:
        return False
    speed = np.gradient(theta) * kin.sample_rate_hz / (2 * np.pi)
    spread = float(np.nanmax(speed) - np.nanmin(speed))
    order = min(
        HIGHEST_ORDER_OF_INTEREST, kin.sample_rate_hz / 2 / max(abs(kin.carrier_hz), 1e-12)
    )
    return order * spread * duration_s > fraction


def order_track(
    kin: Kinematics, signals: Sequence[np.ndarray], samples_per_rev: float | None = None
) -> tuple[float, list[np.ndarray]]:
    """Resample ``signals`` at equal carrier-angle steps.

    Parameters
    ----------
    kin : Kinematics
    signals : sequence of arrays on the run's time grid (no NaN)
    samples_per_rev : float, optional
        Default: the run's mean samples per carrier revolution.

    Returns
    -------
    samples_per_rev : float
        The "sample rate" of the result in samples per revolution, so a
        spectrum of it is in orders.
    resampled : list of arrays
    """
    theta = kin.carrier_angle
    revs = (theta[-1] - theta[0]) / (2 * np.pi)
    if samples_per_rev is None:
        samples_per_rev = theta.size / max(revs, 1e-12)
    n = int(np.floor(revs * samples_per_rev))
    grid = theta[0] + np.arange(n) * (2 * np.pi / samples_per_rev)
    # Linear interpolation between samples attenuates lines near Nyquist (a
    # 36 Hz mesh at 100 Hz by ~40 %); band-limited upsampling first keeps them.
    up = UPSAMPLE
    fine_theta = np.interp(np.arange(theta.size * up) / up, np.arange(theta.size), theta)
    out = []
    for s in signals:
        fine = sps.resample_poly(s, up, 1)[: fine_theta.size]
        out.append(np.interp(grid, fine_theta, fine))
    return samples_per_rev, out
