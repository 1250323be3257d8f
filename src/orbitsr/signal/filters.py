"""Zero-phase band filters around each kinematic line (the paper's Fig. 9, top)."""

from __future__ import annotations

import numpy as np
from scipy import signal as sps

from orbitsr.exceptions import OrbitsrError

__all__ = ["band_filter"]


def band_filter(
    x: np.ndarray, rate: float, center: float, halfwidth: float, order: int = 4
) -> np.ndarray:
    """Zero-phase Butterworth band-pass of ``x`` around ``center`` (± ``halfwidth``).

    Forward-backward filtering (``sosfiltfilt``) keeps the component's phase, so
    a filtered line can be laid over the model's term directly. ``rate`` and the
    frequencies share a unit (Hz, or orders for order-tracked signals).
    """
    nyquist = rate / 2
    low, high = center - halfwidth, center + halfwidth
    if low <= 0 or high >= nyquist:
        raise OrbitsrError(
            f"band {low:.4g} to {high:.4g} does not fit between 0 and Nyquist ({nyquist:g}): "
            "narrow the half-width"
        )
    sos = sps.butter(order, [low / nyquist, high / nyquist], btype="bandpass", output="sos")
    return sps.sosfiltfilt(sos, x)
